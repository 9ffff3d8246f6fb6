"""The docstring examples of every module of the installed package, run as
doctests on the modules ``import viscobond`` loads (pytest's --doctest-modules
would import the folders a second time under their top-level names)."""

import doctest
import importlib
import pkgutil

import pytest

import viscobond  # noqa: F401  (the package the sub-packages belong to)

SUBPACKAGES = ("engine", "components", "systems", "studies")


def modules():
    """Every module of viscobond's sub-packages, by dotted name."""
    names = []
    for sub in SUBPACKAGES:
        package = importlib.import_module(f"viscobond.{sub}")
        names.append(package.__name__)
        names += [m.name for m in pkgutil.walk_packages(package.__path__, f"{package.__name__}.")]
    return sorted(names)


def test_every_subpackage_is_walked():
    names = modules()
    assert {"viscobond.engine.scene", "viscobond.systems.kernels.bond_step",
            "viscobond.studies.packings"} <= set(names)


@pytest.mark.parametrize("name", modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report = []
    for test in finder.find(module, name):
        runner.run(test, out=report.append)
    results = runner.summarize(verbose=False)
    assert results.failed == 0, "".join(report)
