"""Fixtures of the study tests: the axis labels of the figures the studies save."""

import os
import re

import pytest
from matplotlib.figure import Figure

UNITS = re.compile(r"\S \[[^\[\]]+\]$")


class SavedPlots(dict):
    """File name -> [(xlabel, ylabel, labelled sibling on the shared x axis)]
    of every axes of each figure saved while the fixture is active."""

    def assert_units(self, name):
        """Every axes of figure ``name`` has a y label, and an x label unless
        an axes it shares its x axis with has one, of the form "quantity
        [unit]"."""
        assert self.get(name), f"{name} was not saved"
        for xlabel, ylabel, shared in self[name]:
            assert UNITS.search(ylabel), (name, ylabel)
            assert UNITS.search(xlabel) or (not xlabel and shared), (name, xlabel)


@pytest.fixture(scope="module")
def saved_plots():
    """Records the axis labels of every figure saved (``Figure.savefig``)
    while the tests of a module run."""
    plots = SavedPlots()
    savefig = Figure.savefig

    def recording(fig, fname, *args, **kwargs):
        plots[os.path.basename(str(fname))] = [
            (ax.get_xlabel(), ax.get_ylabel(),
             any(other.get_xlabel() for other in ax.get_shared_x_axes().get_siblings(ax)
                 if other is not ax))
            for ax in fig.axes]
        return savefig(fig, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", recording)
        yield plots
