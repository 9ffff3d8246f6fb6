"""Compiled stretches of steps (engine/stretch.py, engine/scheduler.py): the
compiled loop against the per-step reference path (``compiled=False``), bit
for bit, on the chain, a parallel block, the impact scene, and a scene with
a Recorder, a Python system and a checkpoint in the middle; a user's system
with its own compiled step; errors from inside a stretch."""

from pathlib import Path

import numba
import numpy as np
import pytest
import xarray as xr

import viscobond as vb
from viscobond.engine import stretch
from viscobond.studies import peers


def chain(recorders=(), extra=(), law=None):
    """The README's chain: five spheres, clamped at one end, an end load."""
    particles = vb.Particles()
    particles.add(position=np.c_[np.arange(5) * 2e-3, np.zeros((5, 2))], radius=1e-3,
                  density=2500.0)
    particles.fixed_translation[0] = particles.fixed_rotation[0] = True
    bonds = vb.Bonds.from_gap(particles, tolerance=1e-6, radius_ratio=0.5, young=1e8,
                              poisson=0.3, viscosity=1e3)
    scene = vb.Scene(particles, bonds)
    scene.pipeline = vb.default_pipeline(
        scene, law=law or vb.Maxwell(relaxation="exponential"), damping=0.3,
        loads=[vb.PointLoad([4], force=(0, 1e-3, 0)), *extra], recorders=list(recorders))
    return scene


def state(scene):
    """Every stored column of every table, and the clock."""
    out = {"clock": scene.clock.state()}
    for name, table in scene.tables.items():
        for column in table.stored:
            out[f"{name}.{column}"] = np.array(table._data[column], copy=True)
    return out


def assert_same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if key == "clock":
            assert a[key] == b[key]
        else:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def both(make, steps, dt, **run):
    """(compiled scene, reference scene, their results) after ``steps``."""
    out = []
    for compiled in (True, False):
        scene = make()
        result = scene.run(steps=steps, dt=dt, compiled=compiled, progress=False, **run)
        out.append((scene, result))
    return out


def test_the_chain_runs_in_stretches_bit_for_bit():
    (fast, rec_fast), (slow, rec_slow) = both(
        lambda: chain([vb.Recorder(vb.every(7), "position", "force_tangential")]), 1000, 1e-7)
    assert_same(state(fast), state(slow))
    xr.testing.assert_identical(rec_fast, rec_slow)
    # the Recorder, before the integrator, samples the states 0, 7, .. 994
    sampled = len(range(0, 1000, 7))
    assert rec_fast.sizes["time"] == sampled
    assert fast.run_counts["python_steps"] == sampled
    assert fast.run_counts["compiled_steps"] == 1000 - sampled
    assert slow.run_counts == {"stretches": 0, "compiled_steps": 0, "python_steps": 1000}


def test_one_stretch_without_events():
    scene = chain()
    scene.run(steps=5000, dt=1e-7, guard=None, progress=False)
    assert scene.run_counts == {"stretches": 1, "compiled_steps": 5000, "python_steps": 0}


@pytest.mark.parametrize("threads", [1, 2])
def test_a_parallel_block_runs_in_stretches_bit_for_bit(threads):
    """The 16^3 block (11,520 bonds: the parallel fused pass and leapfrog)."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("one core")
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        (fast, _), (slow, _) = both(
            lambda: peers.viscobond_scene(16, law=vb.Maxwell("exponential")), 40, 2e-7, guard=10)
    finally:
        numba.set_num_threads(previous)
    assert fast.run_counts["stretches"] == 1  # the guard's check runs inside the loop
    assert_same(state(fast), state(slow))


class Kick(vb.System):
    """A Python system (no compiled step) on a trigger: a tap on the tip."""

    requires = ("particles",)
    accumulates = ("particles.force",)

    def run(self, view):
        view.particles.force[4, 2] += 1e-4


def test_recorder_python_system_and_checkpoint_in_the_middle(tmp_path):
    made = []

    def make():
        made.append(tmp_path / f"run{len(made)}.nc")
        return chain([vb.Recorder(vb.every(9), "position", "velocity")],
                     extra=[Kick(vb.every(13) | vb.at_steps(50))])

    out = []
    for compiled in (True, False):
        scene = make()
        path = tmp_path / f"ckpt-{compiled}.nc"
        ds = scene.run(steps=400, dt=1e-7, compiled=compiled, progress=False,
                       checkpoint=path, checkpoint_every=120, guard=vb.Guard(every=50))
        out.append((scene, ds, path))
    (fast, ds_fast, path_fast), (slow, ds_slow, path_slow) = out
    assert_same(state(fast), state(slow))
    xr.testing.assert_identical(ds_fast, ds_slow)
    assert fast.run_counts["stretches"] > 10 and fast.run_counts["python_steps"] > 40
    # the checkpoints hold the same state; a restart from one goes on bit for bit
    a, b = vb.Scene.load(path_fast), vb.Scene.load(path_slow)
    assert_same(state(a), state(b))
    a.run(steps=77, compiled=True, progress=False)
    b.run(steps=77, compiled=False, progress=False)
    assert_same(state(a), state(b))


@numba.njit(cache=True)
def drag_step(step, time, dt, last_dt, force, velocity, c):
    for p in range(force.shape[0]):
        for d in range(3):
            force[p, d] -= c * velocity[p, d]
    return -1


class LinearDrag(vb.System):
    """A user's system with a compiled step: F -= c v."""

    requires = ("particles",)
    reads = ("particles.velocity",)
    accumulates = ("particles.force",)

    def __init__(self, c):
        super().__init__()
        self.c = float(c)

    def step_kernel(self, view):
        return drag_step, (view.particles.force, view.particles.velocity, self.c)


def test_a_users_compiled_system_joins_the_stretch():
    (fast, _), (slow, _) = both(lambda: chain(extra=[LinearDrag(1e-3)]), 3000, 1e-7, guard=None)
    assert fast.run_counts == {"stretches": 1, "compiled_steps": 3000, "python_steps": 0}
    assert_same(state(fast), state(slow))
    # and it acts: the tip moves less than without the drag
    free = chain()
    free.run(steps=3000, dt=1e-7, guard=None, progress=False)
    assert 0 < fast.particles.position[4, 1] < free.particles.position[4, 1]


def test_a_python_system_on_every_step_leaves_every_step_to_python():
    scene = chain(extra=[Kick()])
    scene.run(steps=50, dt=1e-7, progress=False)
    assert scene.run_counts["stretches"] == 0 and scene.run_counts["python_steps"] == 50


def impact():
    """The benchmark's impact: 876 bonded spheres at 5 m/s onto the wall z = 0
    (studies/peers/impact_scene.npz; the benchmark's material)."""
    with np.load(Path(peers.__file__).with_name("impact_scene.npz")) as g:
        particles = vb.Particles()
        particles.add(position=g["position"], radius=g["radius"], density=2600.0,
                      velocity=np.tile([0.0, 0.0, -5.0], (len(g["radius"]), 1)))
        bonds = vb.Bonds.from_pairs(particles, np.c_[g["bond_i"], g["bond_j"]],
                                    radius=g["bond_radius"], young=5e8, poisson=0.25,
                                    viscosity=5e5, sigma_max=3e6, tau_max=3e6)
    walls = vb.Walls()
    walls.add(point=[0.0, 0.0, 0.0], normal=[0.0, 0.0, 1.0])
    scene = vb.Scene(particles, bonds, walls=walls)
    scene.pipeline = vb.default_pipeline(
        scene, law=vb.Maxwell(relaxation="exponential"), breakage=True,
        contact=vb.HertzMindlin(young=5e8, poisson=0.25, restitution=0.5, friction=0.5))
    return scene


def test_the_impact_scene_bit_for_bit():
    """Contacts, breakage and neighbour-list rebuilds: the NeighbourSearch's
    compiled check hands the steps that rebuild a list to its Python run(),
    the rest of such a step runs from Python, and the steps between run in
    stretches: the same bits as every step from Python, contacts and their
    springs included. Bonds breaking cost no Python step (their pairs are
    listed, masked while the bond held)."""
    (fast, _), (slow, _) = both(impact, 700, 3.32e-7)
    assert_same(state(fast), state(slow))
    assert len(fast.contacts) and len(fast.tables["wall_contacts"])
    for name, a in fast.contacts._data.items():
        np.testing.assert_array_equal(a, slow.contacts._data[name], err_msg=name)
    assert not fast.bonds.intact.all()
    counts = fast.run_counts
    assert counts["stretches"] > 0 and 0 < counts["python_steps"] < counts["compiled_steps"]
    assert counts["python_steps"] == fast.contacts.build["count"]  # the builds, no more
    assert slow.run_counts["stretches"] == 0


def test_a_non_finite_state_in_a_stretch_raises_as_the_per_step_path():
    """Explicit relaxation at dt > 2 tau (insisted on) diverges: the same
    error, at the same step, naming the same bond, from both paths."""
    errors = []
    for compiled in (True, False):
        scene = chain(law=vb.Maxwell(relaxation="explicit"))
        scene.bonds.viscosity = np.full(4, 1e-3)  # tau = 2.6e-11 s << dt
        with pytest.raises(vb.NonFiniteError) as err:
            scene.run(steps=2000, dt=1e-7, compiled=compiled, insist=True, guard=None,
                      progress=False)
        errors.append((str(err.value), err.value.step, scene.clock.state()))
    assert errors[0] == errors[1]


def test_compositions_are_generated_once_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("VISCOBOND_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(stretch, "_LOADED", {})
    scene = chain()
    scene.run(steps=10, dt=1e-7, progress=False)
    files = sorted((tmp_path / "stretches").glob("stretch_*.py"))
    assert len(files) == 1
    text = files[0].read_text()
    # the loop calls the bond pass generated for the Maxwell kernel (loaded before, elsewhere)
    assert "@numba.njit(cache=True)" in text and "_viscobond_bondpass_" in text
    again = chain()
    again.run(steps=10, dt=1e-7, progress=False)
    assert sorted((tmp_path / "stretches").glob("stretch_*.py")) == files


def test_a_changed_kernel_file_is_a_new_composition(tmp_path, monkeypatch):
    """numba's cache of the loop does not see its kernels change: the
    fingerprint in the generated file's name does."""
    import importlib

    module = tmp_path / "my_kernels.py"
    module.write_text("import numba\n\n@numba.njit(cache=True)\n"
                      "def k(step, time, dt, last_dt):\n    return -1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    kernels = importlib.import_module("my_kernels")
    before = stretch.fingerprint([kernels.k])
    assert stretch.fingerprint([kernels.k]) == before
    module.write_text(module.read_text().replace("return -1", "return -1  # edited"))
    assert stretch.fingerprint([kernels.k]) != before


def test_a_composition_compiled_in_one_process_loads_in_the_next(tmp_path):
    """The second process loads the loop from numba's cache (it calls the
    parallel kernels' dispatchers, Leapfrog's: loading it before the threading
    layer is up crashed) and steps it to the same bits as the first. Free
    spheres under gravity: the bond pass, generated into the cache folder
    too, would compile afresh for this folder (a minute of the suite)."""
    import os
    import subprocess
    import sys

    script = tmp_path / "run.py"
    script.write_text(
        "import numpy as np\nimport viscobond as vb\n"
        "p = vb.Particles()\n"
        "p.add(position=np.arange(4)[:, None] * [2e-3, 0, 0], radius=1e-3, density=2500.0)\n"
        "p.velocity[2] = (0, 1e-3, 0)\n"
        "s = vb.Scene(p)\n"
        "s.pipeline = vb.default_pipeline(s, gravity=(0.0, 0.0, -9.81))\n"
        "s.run(steps=50, dt=1e-7, progress=False)\n"
        "print(s.run_counts['stretches'], repr(float(s.particles.position[2, 1])))\n")
    env = {**os.environ, "VISCOBOND_CACHE_DIR": str(tmp_path / "cache")}
    out = [subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600) for _ in range(2)]
    for done in out:
        assert done.returncode == 0, done.stderr[-2000:]
    assert out[0].stdout == out[1].stdout and out[0].stdout.split()[0] == "1"
    assert len(list((tmp_path / "cache" / "stretches").glob("stretch_*.py"))) == 1


@numba.njit(cache=True)
def poison_step(step, time, dt, last_dt, velocity, at):
    if step == at:
        velocity[0, 2] = np.nan
    return -1


class Poison(vb.System):
    """The only system of its scene (no integrator: no kernel checks the
    velocities): sets a NaN velocity on the step from ``at``; only the guard
    sees it."""

    requires = ("particles",)
    writes = ("particles.velocity",)

    def __init__(self, at):
        super().__init__()
        self.at = at

    def step_kernel(self, view):
        return poison_step, (view.particles.velocity, self.at)


def test_the_guard_inside_the_loop_raises_as_the_per_step_path():
    errors = []
    for compiled in (True, False):
        particles = vb.Particles()
        particles.add(position=[[0.0, 0.0, 0.0], [3e-3, 0.0, 0.0]], radius=1e-3,
                      density=2500.0)
        scene = vb.Scene(particles)
        scene.pipeline = [Poison(299)]
        with pytest.raises(vb.NonFiniteError) as err:
            scene.run(steps=1000, dt=1e-7, compiled=compiled, progress=False)
        errors.append((str(err.value), err.value.step, err.value.row, scene.clock.state()))
        if compiled:
            assert scene.run_counts["stretches"] == 1
    assert errors[0] == errors[1]
    assert errors[0][1] == 300 and "the check at step 200 passed" in errors[0][0]
