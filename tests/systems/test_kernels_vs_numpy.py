"""The numba kernels against their plain-numpy twins (tests/reference.py) on random scenes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from viscobond.components import Bonds, Particles
from viscobond.engine import default_pipeline
from viscobond.systems.kernels.bond_kinematics import bond_kinematics
from viscobond.systems.kernels.bond_breakage import breakage
from viscobond.systems.kernels.bond_force import apply_bond_loads
from viscobond.systems.kernels.bond_kinematics import NO_CELL
from viscobond.systems.kernels.bond_laws.maxwell import EXPLICIT, EXPONENTIAL, maxwell


def random_bonded(seed, n=12):
    """Random polydisperse spheres on a jittered line and their bonds, with
    random velocities, spins, previous normals and pre-loaded states."""
    rng = np.random.default_rng(seed)
    p = Particles()
    r = rng.uniform(0.5e-3, 1.5e-3, n)
    x = np.cumsum(np.c_[2 * r.max() * np.ones(n), rng.normal(0, 3e-4, (n, 2))], axis=0)
    p.add(position=x, radius=r, density=2500.0, velocity=rng.normal(0, 0.1, (n, 3)),
          angular_velocity=rng.normal(0, 50, (n, 3)))
    pairs = np.array([(k, k + 1) for k in range(n - 1)] + [(k, k + 2) for k in range(n - 2)])
    b = Bonds.from_pairs(p, pairs, radius_ratio=rng.uniform(0.2, 1.0, len(pairs)),
                         young=rng.uniform(1e7, 1e9, len(pairs)),
                         poisson=rng.uniform(0.1, 0.45, len(pairs)),
                         viscosity=rng.uniform(1e2, 1e4, len(pairs)), length="centre")
    m = b.normal + rng.normal(0, 0.05, b.normal.shape)
    b.normal = m / np.linalg.norm(m, axis=1, keepdims=True)
    for name, scale in (("force_normal", 1e-2), ("force_tangential", 1e-2),
                        ("moment_normal", 1e-6), ("moment_tangential", 1e-6)):
        setattr(b, name, rng.normal(0, scale, (len(b), 3)))
    return p, b, rng


def run_kinematics(p, b, dt):
    n_prev = b.normal.copy()
    bond_kinematics(p.position, p.velocity, p.angular_velocity, p.radius, b.i, b.j, b.radius,
                    b.intact, b.normal, b.length, b.frame_rotation, b.increment_normal,
                    b.increment_tangential, b.increment_twist, b.increment_bend, dt)
    return n_prev


def close(a, b, tol=1e-12):
    scale = np.max(np.abs(b))
    assert np.max(np.abs(a - b)) <= tol * scale, (np.max(np.abs(a - b)), scale)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dt=st.floats(1e-7, 1e-4))
def test_kinematics_matches_numpy(seed, dt):
    p, b, _ = random_bonded(seed)
    n_prev = run_kinematics(p, b, dt)
    n, L, T, dd_n, dd_t, dphi_n, dphi_t = ref.kinematics(p.position, p.velocity,
                                                          p.angular_velocity, p.radius, b.i,
                                                          b.j, b.radius, n_prev, dt)
    for got, want in ((b.normal, n), (b.length, L), (b.frame_rotation, T),
                      (b.increment_normal, dd_n), (b.increment_tangential, dd_t),
                      (b.increment_twist, dphi_n), (b.increment_bend, dphi_t)):
        close(got, want)
    # T is a rotation to round-off and takes the previous normal onto the new one
    eye = np.einsum("bki,bkj->bij", b.frame_rotation, b.frame_rotation)
    assert np.abs(eye - np.eye(3)).max() < 1e-14
    assert np.all(np.abs(np.linalg.det(b.frame_rotation) - 1) < 1e-14)
    close(np.einsum("bij,bj->bi", b.frame_rotation, n_prev), b.normal, 1e-14)


@pytest.mark.parametrize("exponential", [False, True])
@pytest.mark.parametrize("relax_moments", [False, True])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dt=st.floats(1e-7, 1e-4))
def test_maxwell_and_loads_match_numpy(seed, dt, exponential, relax_moments):
    p, b, _ = random_bonded(seed)
    run_kinematics(p, b, dt)
    state = (b.force_normal.copy(), b.force_tangential.copy(), b.moment_normal.copy(),
             b.moment_tangential.copy())
    incs = (b.increment_normal, b.increment_tangential, b.increment_twist, b.increment_bend)
    want = ref.maxwell(state, b.frame_rotation, b.normal, incs, b.radius, b.young, b.poisson,
                       b.viscosity, b.length_init, dt, exponential, relax_moments)
    bad = maxwell(b.radius, b.young, b.poisson, b.viscosity, b.length_init, b.intact, b.normal,
                  b.frame_rotation, *incs, b.force_normal, b.force_tangential,
                  b.moment_normal, b.moment_tangential, dt,
                  EXPONENTIAL if exponential else EXPLICIT, relax_moments)
    assert bad == -1
    got = (b.force_normal, b.force_tangential, b.moment_normal, b.moment_tangential)
    for g, w in zip(got, want):
        close(g, w)
    force, torque = np.zeros((len(p), 3)), np.zeros((len(p), 3))
    apply_bond_loads(p.position, b.i, b.j, b.intact, *got, force, torque, 1.0,
                     np.zeros(0, dtype=bool), *NO_CELL)
    f_ref, t_ref = ref.bond_loads(p.position, b.i, b.j, got, len(p))
    close(force, f_ref)
    close(torque, t_ref)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_breakage_matches_numpy(seed):
    p, b, rng = random_bonded(seed)
    run_kinematics(p, b, 1e-6)
    state = (b.force_normal, b.force_tangential, b.moment_normal, b.moment_tangential)
    sigma, tau = ref.stresses(state, b.normal, b.radius)
    b.sigma_max = np.abs(sigma) * rng.uniform(0.5, 1.5, len(b)) + 1.0
    b.tau_max = tau * rng.uniform(0.5, 1.5, len(b)) + 1.0
    broke = np.zeros(len(b), dtype=bool)
    count = breakage(b.radius, b.sigma_max, b.tau_max, b.intact, b.broken_time, b.normal,
                     *state, 0.25, broke)
    want = (sigma >= b.sigma_max) | (tau >= b.tau_max)
    assert count == want.sum() and np.array_equal(broke, want)
    assert np.array_equal(b.intact, ~want)
    assert np.all(b.broken_time[want] == 0.25) and np.all(np.isnan(b.broken_time[~want]))


def test_default_pipeline_runs_on_the_random_scene():
    from viscobond.engine import Scene

    p, b, _ = random_bonded(1)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene)
    scene.run(steps=10, dt=1e-7)
    assert np.all(np.isfinite(b.force_normal))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), c=st.floats(0, 0.99))
def test_local_damping_matches_numpy(seed, c):
    from viscobond.systems.kernels.damping import local_damping

    p, _, rng = random_bonded(seed)
    force, torque = rng.normal(0, 1, (len(p), 3)), rng.normal(0, 1e-3, (len(p), 3))
    want = (ref.local_damping(force, p.velocity, p.mass, c, 1e-5),
            ref.local_damping(torque, p.angular_velocity, p.inertia, c, 1e-5))
    local_damping(force, torque, p.velocity, p.angular_velocity, p.mass, p.inertia, c, 1e-5)
    close(force, want[0], 1e-15)
    close(torque, want[1], 1e-15)
