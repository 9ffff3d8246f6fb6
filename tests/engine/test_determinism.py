"""Determinism: the same scene and seed give the same state, bit for bit, run
after run, serially and in parallel; one and two numba threads agree to 1e-12.
The scene is large enough for the parallel kernels (the fused bond pass from
systems.bond_step.PARALLEL_MIN bonds, the leapfrog from
systems.leapfrog.PARALLEL_MIN particles). Two threads run in this process when
numba has them (NUMBA_NUM_THREADS >= 2), else in a subprocess that has."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, default_pipeline
from viscobond.systems import bond_step, leapfrog
from viscobond.systems.bond_laws import Maxwell

ROOT = Path(__file__).resolve().parents[2]
N, STEPS, DT = 16, 60, 2e-7


def block(seed=3):
    """A jittered N^3 block with random velocities and spins and random
    strengths: bonds break in the first steps."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(N)] * 3, indexing="ij"), -1).reshape(-1, 3) * 2e-3
    p = Particles()
    p.add(position=g + rng.uniform(-2e-5, 2e-5, g.shape), radius=1e-3, density=2500.0,
          velocity=rng.normal(0, 0.05, g.shape), angular_velocity=rng.normal(0, 50.0, g.shape))
    b = Bonds.from_gap(p, 1e-4, radius_ratio=0.5, young=1e8, poisson=0.3, viscosity=200.0)
    b.sigma_max = rng.uniform(2e4, 2e6, len(b))
    scene = Scene(p, b, seed=seed)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"), gravity=(0, 0, -9.81))
    return scene


def state(threads, seed=3):
    """Every stored column after STEPS steps at ``threads`` numba threads."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        return _in_subprocess(threads, seed)
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        scene = block(seed)
        assert len(scene.bonds) >= bond_step.PARALLEL_MIN
        assert len(scene.particles) >= leapfrog.PARALLEL_MIN
        scene.run(steps=STEPS, dt=DT, progress=False)
        assert numba.get_num_threads() == threads
    finally:
        numba.set_num_threads(before)
    return {f"{name}.{c}": t._data[c].copy() for name, t in scene.tables.items()
            for c in t.stored}


SUBPROCESS = textwrap.dedent("""
    import importlib.util, sys
    import numpy as np
    spec = importlib.util.spec_from_file_location("determinism", sys.argv[1])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    np.savez(sys.argv[4], **module.state(int(sys.argv[2]), int(sys.argv[3])))
""")


def _in_subprocess(threads, seed):
    out = Path(os.environ.get("TMPDIR", "/tmp")) / f"determinism-{os.getpid()}-{threads}.npz"
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    try:
        subprocess.run([sys.executable, "-c", SUBPROCESS, __file__, str(threads), str(seed),
                        str(out)], env=env, check=True, timeout=600)
        with np.load(out) as data:
            return dict(data)
    finally:
        out.unlink(missing_ok=True)


def test_same_scene_and_seed_give_the_same_bits_run_after_run():
    for threads in (1, 2):
        first, second = state(threads), state(threads)
        assert first.keys() == second.keys()
        broken = np.count_nonzero(~first["bonds.intact"])
        assert 0 < broken < len(first["bonds.intact"])
        for name in first:
            np.testing.assert_array_equal(first[name], second[name],
                                          err_msg=f"{name}, {threads} threads")


def test_one_and_two_threads_agree():
    one, two = state(1), state(2)
    assert one.keys() == two.keys()
    np.testing.assert_array_equal(one["bonds.intact"], two["bonds.intact"])
    for name in one:
        a, b = one[name], two[name]
        assert a.dtype == b.dtype and a.shape == b.shape
        if a.dtype.kind == "f":
            np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)
            scale = np.nanmax(np.abs(a), initial=0.0)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
