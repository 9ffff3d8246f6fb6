import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, System, every
from viscobond.systems import Gravity, Leapfrog, Recorder


def small_scene(path=None):
    p = Particles()
    p.add(position=[[0, 0, 0], [2e-3, 0, 0], [4e-3, 1e-4, 0]], radius=1e-3, density=2500.0,
          velocity=[[0, 0, 1], [0, 0, 2], [0, 1, 0]])
    bonds = Bonds.from_pairs(p, [(0, 1), (1, 2)], radius_ratio=0.5, young=1e8, poisson=0.3,
                             sigma_max=[1e6, np.inf])
    scene = Scene(p, bonds, seed=42)
    scene.pipeline = [Gravity(), Recorder(every(3), "position", "velocity", "intact",
                                          "force_normal", "broken_time", "bonds.radius",
                                          path=path), Leapfrog()]
    return scene


def test_dataset_has_dims_units_and_metadata():
    ds = small_scene().run(steps=10, dt=1e-4)
    assert ds.position.dims == ("time", "particle", "xyz")
    assert ds.force_normal.dims == ("time", "bond", "xyz")
    assert ds.intact.dims == ("time", "bond") and ds.intact.dtype == bool
    assert ds.broken_time.dims == ("bond",)
    assert ds.sizes == {"time": 4, "particle": 3, "xyz": 3, "bond": 2}
    assert ds.position.attrs == {"units": "m", "long_name": "centre position"}
    assert ds.velocity.attrs["units"] == "m s-1"
    assert ds.time.attrs["units"] == "s"
    np.testing.assert_allclose(ds.time, [0, 3e-4, 6e-4, 9e-4], rtol=1e-15)
    assert ds.attrs["dt"] == 1e-4 and ds.attrs["seed"] == 42
    assert "Leapfrog()" in ds.attrs["plan"] and "viscobond_version" in ds.attrs


def test_netcdf_round_trip_is_identical(tmp_path):
    path = tmp_path / "run.nc"
    scene = small_scene(path)
    scene.run(steps=10, dt=1e-4)
    ds = scene.run(steps=5, dt=1e-4)  # a second run appends
    assert ds.sizes["time"] == 5
    with xr.open_dataset(path) as disk:
        xr.testing.assert_identical(disk.load(), ds)


def test_ambiguous_or_unknown_names():
    with pytest.raises(ValueError, match="in both particles and bonds; write particles.radius"):
        Recorder(every(1), "radius")
    with pytest.raises(ValueError, match="'colour' is in neither particles nor bonds"):
        Recorder(every(1), "colour")


def test_non_finite_run_stops_with_the_particle_and_keeps_the_records(tmp_path):
    class Blowup(System):
        requires = ("particles",)
        accumulates = ("particles.force",)

        def run(self, view):
            if view.step == 7:
                view.particles.force[2, 1] = np.inf

    scene = small_scene(tmp_path / "bad.nc")
    scene.pipeline.insert(0, Blowup())
    with pytest.raises(NonFiniteError, match=r"Leapfrog: particle 2 went non-finite.*step 7, "
                                             r"t = 0.0007 s") as err:
        scene.run(steps=20, dt=1e-4)
    assert err.value.dataset.step.values.tolist() == [0, 3, 6]
    with xr.open_dataset(tmp_path / "bad.nc") as disk:
        assert disk.step.values.tolist() == [0, 3, 6]


KILLED = textwrap.dedent("""
    import sys, time
    from viscobond.engine import Scene, System, every
    from viscobond.components import Particles
    from viscobond.systems import Leapfrog, Recorder

    class Slow(System):
        def run(self, view):
            print(view.step, flush=True)
            time.sleep(0.002)

    p = Particles()
    p.add(position=[[0, 0, 0]], radius=1.0, density=1.0, velocity=[1, 0, 0])
    scene = Scene(p)
    scene.pipeline = [Recorder(every(10), "position", path=sys.argv[1]), Leapfrog(), Slow()]
    scene.run(steps=10**6, dt=0.5, progress=False)
""")


def test_killed_run_leaves_every_flushed_sample(tmp_path):
    script = tmp_path / "killed.py"
    script.write_text(KILLED)
    path = tmp_path / "killed.nc"
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE,
                            text=True, cwd=os.getcwd())
    last = -1
    deadline = time.time() + 120
    while last < 205 and time.time() < deadline:
        last = int(proc.stdout.readline())
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert last >= 205
    # the Slow system printed step `last` after the recorder sampled state `last - 1`
    with xr.open_dataset(path) as disk:
        steps = disk.step.values
        assert steps[0] == 0 and np.all(np.diff(steps) == 10)
        assert steps[-1] >= (last - 1) // 10 * 10
        np.testing.assert_allclose(disk.position[:, 0, 0], 0.5 * steps, rtol=1e-15)
