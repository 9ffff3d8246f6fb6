"""``import viscobond as vb``: the public names, and a user's own modules named
like the package's folders (systems.py, engine.py beside the script) that must
neither shadow the package nor be shadowed by it."""

import subprocess
import sys
import textwrap

import viscobond as vb
from viscobond.components import Bonds, Particles, Walls
from viscobond.engine import Scene, critical_timestep, default_pipeline, every
from viscobond.studies import analysis, packings
from viscobond.studies.sweep import sweep
from viscobond.systems import BondForce, Leapfrog, Recorder
from viscobond.systems.bond_laws import Burgers, Elastic, KelvinVoigt, Maxwell
from viscobond.systems.contact_laws import HertzMindlin

PUBLIC = {"Scene": Scene, "Particles": Particles, "Bonds": Bonds, "Walls": Walls,
          "default_pipeline": default_pipeline, "every": every,
          "critical_timestep": critical_timestep, "BondForce": BondForce, "Leapfrog": Leapfrog,
          "Recorder": Recorder, "Maxwell": Maxwell, "Burgers": Burgers, "Elastic": Elastic,
          "KelvinVoigt": KelvinVoigt, "HertzMindlin": HertzMindlin, "packings": packings,
          "analysis": analysis, "sweep": sweep}


def test_the_namespace_holds_the_package_objects():
    for name, obj in PUBLIC.items():
        assert getattr(vb, name) is obj, name
    assert set(vb.__all__) <= set(dir(vb))
    for name in vb.__all__:
        assert getattr(vb, name) is not None


def test_an_unknown_name_is_an_attribute_error():
    try:
        vb.Maxwel
    except AttributeError as err:
        assert "Maxwel" in str(err)
    else:
        raise AssertionError("vb.Maxwel did not raise")


def test_no_top_level_folder_names_are_installed(tmp_path):
    """Outside the repository only ``viscobond`` imports: ``engine`` and
    ``systems`` are sub-packages, not installed top-level names."""
    code = ("import importlib.util as u, viscobond.engine as e; "
            "print(u.find_spec('engine'), u.find_spec('systems'), e.__name__)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["None", "None", "viscobond.engine"]


def test_a_users_systems_py_beside_the_script_shadows_nothing(tmp_path):
    """The user's systems.py and engine.py sit beside the script (sys.path[0]):
    the package still imports and runs, and the script's own ``import systems``
    gets the user's module."""
    (tmp_path / "systems.py").write_text("MINE = 'the user systems module'\n"
                                         "raise_if_package = None\n")
    (tmp_path / "engine.py").write_text("raise ImportError('the user engine.py was imported')\n")
    (tmp_path / "script.py").write_text(textwrap.dedent("""
        import numpy as np
        import viscobond as vb
        import systems

        particles = vb.Particles()
        particles.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
        bonds = vb.Bonds.from_gap(particles, tolerance=1e-6, radius_ratio=0.5, young=1e8,
                                  poisson=0.3, viscosity=1e3)
        scene = vb.Scene(particles, bonds)
        scene.pipeline = vb.default_pipeline(scene, law=vb.Maxwell())
        scene.run(steps=3, dt=1e-8, progress=False)
        print(systems.MINE, "|", type(scene.pipeline[0]).__module__)
    """))
    out = subprocess.run([sys.executable, "script.py"], cwd=tmp_path, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    mine, module = out.stdout.strip().split(" | ")
    assert mine == "the user systems module"
    assert module.startswith("viscobond.systems.")
