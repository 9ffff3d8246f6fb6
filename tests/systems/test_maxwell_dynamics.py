"""Dynamics of Maxwell-bonded spheres: invariants and convergence (SPEC.md, REFERENCE.md).

Every run records with a Recorder placed after the forces and before Leapfrog
(default_pipeline's place), so sample k holds the positions x_k and the bond
state of the same state k, at t_k = k dt exactly, with the half-step velocities
v_{k-1/2} that carried the particles from x_{k-1} to x_k (v(0) at step 0).
Energies and momenta come from studies.analysis, shared with the studies.
"""

import numpy as np

import linearised
import pytest
from scipy.linalg import expm

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, default_pipeline, every
from viscobond.studies.analysis import (
    angular_momentum,
    bond_stiffness,
    energies,
    linear_momentum,
    stored_energy,
)
from viscobond.systems import PointLoad, Recorder
from viscobond.systems.bond_laws import Maxwell
from viscobond.testing import bonded_cube, excite

STATE = ("position", "velocity", "angular_velocity", "force_normal", "force_tangential",
         "moment_normal", "moment_tangential")
def run(p, b, law, dt, steps, loads=(), trigger=None, columns=STATE):
    scene = Scene(p, b)
    recorder = Recorder(every(1) if trigger is None else trigger, *columns)
    scene.pipeline = default_pipeline(scene, law=law, loads=loads, recorders=[recorder])
    return scene.run(steps=steps, dt=dt, progress=False)


def frequencies(p, b):
    """Angular frequencies [rad/s] of the scene linearised about its unloaded
    initial state (tests/linearised.py), ascending (6 rigid-body zeros first
    for a free cluster)."""
    return np.sqrt(np.clip(linearised.modes(p, b, keep_fixed=True)[0], 0, None))


def critical_step(p, b):
    """Leapfrog's stability limit 2 / w_max [s] in the elastic limit. For the
    cube: w_max ~ 5e5 rad/s from a rotational (lever + bending) mode, so
    dt_crit ~ 4 us; the lowest deformation mode is ~6 times slower."""
    return 2.0 / frequencies(p, b)[-1]


def elastic_energy_run(seed, spin, fraction, steps):
    """Elastic cube excited by :func:`excite`, run for ``steps`` of
    ``fraction`` of the critical step; returns the total energy (kinetic from
    both synchronised conventions, plus stored) relative to the initial one."""
    p, b, rng = bonded_cube(seed)
    excite(p, rng, spin)
    ds = run(p, b, Maxwell(), fraction * critical_step(p, b), steps)
    return {kinetic: energies(ds, p, b, kinetic=kinetic) for kinetic in
            ("synchronised", "mean", "half_step")}


# -- the critical step used below ------------------------------------------------
def test_critical_step_of_the_cube_is_sharp():
    p, b, rng = bonded_cube(3)
    dt_crit = critical_step(p, b)
    w = frequencies(p, b)
    assert np.all(w[:6] < 1e-6 * w[-1]) and w[6] > 0.1 * w[-1]  # 6 rigid-body modes only
    for fraction, stable in ((0.97, True), (1.03, False)):
        p, b, rng = bonded_cube(3)
        excite(p, rng)
        try:
            ds = run(p, b, Maxwell(), fraction * dt_crit, 2000, columns=("velocity",))
            blown = np.abs(ds.velocity.values).max() > 100 * np.abs(p.velocity).max()
        except NonFiniteError:
            blown = True
        assert blown != stable, (fraction, dt_crit)


# -- 1. momentum -------------------------------------------------------------------
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_momentum_of_a_free_cluster_is_conserved(relaxation):
    """No external load: the bond loads cancel pairwise and their torques about
    any point balance (F_n is along the current r_c, the shear lever is
    (r_c / 2) x F_t on both particles), so leapfrog keeps sum m v and
    L_k = sum m x_k x v_{k-1/2} + I w_{k-1/2} to round-off while the cluster
    tumbles (~0.7 rad), vibrates and relaxes (tau_n = 1e-4 s: w tau = 8 ... 50
    over the deformation modes; the run lasts 12 tau_n)."""
    p, b, rng = bonded_cube(2)
    b.viscosity = b.young * 1e-4
    excite(p, rng, spin=600.0)
    p.velocity = p.velocity + [0.1, -0.05, 0.02]  # and drift off (linear momentum)
    ds = run(p, b, Maxwell(relaxation), 0.3 * critical_step(p, b), 1000)
    P, L = linear_momentum(ds, p).values, angular_momentum(ds, p).values
    drift_P = np.abs(P - P[0]).max() / np.linalg.norm(P[0])
    drift_L = np.abs(L - L[0]).max() / np.linalg.norm(L[0])
    assert drift_P <= 1e-12 and drift_L <= 1e-12, (drift_P, drift_L)
    # not vacuous: the bonds carried load and turned with the cluster
    stored = stored_energy(ds, b).values
    assert stored.max() > 0.01 * energies(ds, p, b).kinetic.values[0]
    rc = ds.position.values[:, b.j] - ds.position.values[:, b.i]
    n = rc / np.linalg.norm(rc, axis=-1, keepdims=True)
    assert np.arccos(np.clip(np.sum(n[0] * n[-1], axis=-1), -1, 1)).min() > 0.3


# -- 2. order of convergence ------------------------------------------------------
def pulled_pair(direction, r1, r2):
    """Particle 0 clamped at the origin, particle 1 free at 1.05 (r1 + r2)
    along ``direction``, one bond (R_b = 0.6 min(r1, r2))."""
    n = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    p = Particles()
    p.add(position=[0.0, 0, 0], radius=r1, density=2500.0, prescribed_velocity=[0.0, 0, 0],
          prescribed_angular_velocity=[0.0, 0, 0])
    p.add(position=1.05 * (r1 + r2) * n, radius=r2, density=2500.0)
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.6, young=1e8, poisson=0.3)
    return p, b, n


def maxwell_creep(m, k_a, tau, P, interval, count):
    """Exact (x, u, F) at t = 0, interval, ..., (count - 1) interval of
    x' = u, u' = (P - F) / m, F' = k_a u - F / tau from rest: powers of the
    matrix exponential of the system augmented with b = (0, P / m, 0)."""
    A = np.array([[0, 1, 0, 0], [0, 0, -1 / m, P / m], [0, k_a, -1 / tau, 0], [0, 0, 0, 0]])
    step = expm(A * interval)
    y = [np.array([0, 0, 0, 1.0])]
    for _ in range(count - 1):
        y.append(step @ y[-1])
    return np.array(y)[:, :3]


@pytest.mark.parametrize("geometry, w0_tau", [(((1, 0, 0), 1e-3, 1e-3), 1.0),
                                              (((1, -2, 0.7), 0.8e-3, 1.3e-3), 2.0)],
                         ids=["axial", "oblique-unequal"])
@pytest.mark.parametrize("relaxation, order", [("explicit", 1.0), ("exponential", 2.0),
                                               ("trapezoidal", 2.0)])
def test_order_of_convergence_under_a_constant_pull(geometry, w0_tau, relaxation, order):
    """Constant pull P along the bond from rest, w0 = sqrt(k_a / m), end time
    12 / w0 (2 periods, then creep), w0 dt = 0.05 ... 0.003125 (5 levels).

    Asymptotic regime: the explicit update's error is ~ z = dt / tau (first
    order) plus ~ (w0 dt)^2 from leapfrog; their ratio is ~ w0 dt w0 tau <= 0.1
    at the coarsest level, so the slope is 1 within a few hundredths. The
    exponential one has only the (w0 dt)^2 terms (next ones ~ (w0 dt)^4), and
    its finest error (~1e-7) is far above round-off. The trapezoidal update
    adds a relaxation error of the same order, ~ z^2 = (w0 dt / w0 tau)^2
    (its a and g match e^-z and (1 - e^-z) / z to O(z^3) and O(z^2)).
    """
    levels = 5
    errors, steps_ = [], []
    for level in range(levels):
        p, b, n = pulled_pair(*geometry)
        k_a, m = bond_stiffness(b)["k_a"][0], p.mass[1]
        w0 = np.sqrt(k_a / m)
        tau = w0_tau / w0
        b.viscosity = tau * b.young  # tau_n = eta / E
        P = 1e-3 * k_a * b.length_init[0]
        dt = 0.05 / w0 / 2**level
        ds = run(p, b, Maxwell(relaxation), dt, 240 * 2**level + 1,
                 loads=[PointLoad([1], force=P * n)], trigger=every(2**level),
                 columns=("position", "force_normal"))
        rc = ds.position.values[:, 1] - ds.position.values[:, 0]
        x = np.linalg.norm(rc, axis=1) - np.linalg.norm(rc[0])  # elongation at t_k = k dt
        F = ds.force_normal.values[:, 0] @ n                     # tension positive
        ref = maxwell_creep(m, k_a, tau, P, 0.05 / w0, 241)
        np.testing.assert_allclose(ds.time.values, np.arange(241) * 0.05 / w0, rtol=1e-12)
        errors.append([np.abs(x - ref[:, 0]).max() / np.abs(ref[:, 0]).max(),
                       np.abs(F - ref[:, 2]).max() / np.abs(ref[:, 2]).max()])
        steps_.append(dt)
    log_dt, log_err = np.log(steps_), np.log(errors)
    slopes = np.polyfit(log_dt, log_err, 1)[0]
    local = np.diff(log_err, axis=0) / np.diff(log_dt)[:, None]
    assert np.all(np.abs(slopes - order) <= 0.1), (slopes, errors)
    assert np.all(np.abs(local - order) <= 0.1), (local, errors)


# -- 3. energy, elastic limit -----------------------------------------------------------
@pytest.mark.parametrize("spin", [0.0, 600.0], ids=["vibrating", "tumbling"])
def test_elastic_energy_stays_in_a_second_order_band(spin):
    """Elastic cube, random velocities and spins: kinetic (from synchronised
    velocities, either convention) + stored energy stays in a band that is
    O(dt^2) (halving dt divides it by 4) with no drift (the means of the first
    and last tenth of the run differ by a small part of the band). 1e4 steps
    at 0.2 dt_crit, 2e4 at 0.1 dt_crit, the same end time (~90 periods of the
    slowest deformation mode, ~600 of the fastest). "tumbling" also spins the cube rigidly at
    600 rad/s (3.6 rad in all): the energy must not care (objectivity).

    The half-step kinetic energy (v_{k-1/2} alone) is half a step off the
    stored energy: its band is only O(dt), which shows the test can tell.
    """
    coarse, fine = (elastic_energy_run(5, spin, fraction, steps)
                    for fraction, steps in ((0.2, 10_000), (0.1, 20_000)))
    bands = {}
    for kinetic in ("synchronised", "mean", "half_step"):
        bands[kinetic] = []
        for e in (coarse[kinetic], fine[kinetic]):
            E = e.total.values / e.total.values[0]
            tenth = len(E) // 10
            band = E.max() - E.min()
            drift = E[-tenth:].mean() - E[:tenth].mean()
            bands[kinetic].append(band)
            if kinetic != "half_step":
                assert abs(drift) < 0.2 * band, (kinetic, drift, band)
    for kinetic in ("synchronised", "mean"):
        assert 3.5 < bands[kinetic][0] / bands[kinetic][1] < 4.5, bands
    assert bands["half_step"][0] / bands["half_step"][1] < 2.5, bands


# -- 4. energy with viscosity ---------------------------------------------------------
@pytest.mark.parametrize("direction", [(1.0, 0, 0), (0, 1.0, 0)], ids=["normal", "shear"])
def test_dissipated_power_is_that_of_the_law(direction):
    """One bond stretched (normal) or sheared (tangential) at a constant
    prescribed velocity v with rotations held, exponential relaxation (exact
    for constant velocity). The work put in, int (F_n + F_t) . v dt, must equal
    stored + dissipated energy with the dissipated power
    (|F_n|^2 + |F_t|^2) L_init / (eta A): the dashpot of the shear branch is
    k_s tau_t = eta A / L_init only if tau_t = eta / G. Displacements stay
    reach 1e-3 of the bond length, so the geometry is fixed to 1e-6."""
    p = Particles()
    p.add(position=[[0.0, 0, 0], [2.1e-3, 0, 0]], radius=[1e-3, 1.1e-3], density=2500.0,
          prescribed_velocity=[[0.0, 0, 0], direction], prescribed_angular_velocity=0.0)
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    tau_t = 2e-5
    b.viscosity = tau_t * b.young / (2 * (1 + 0.3))
    v = np.asarray(direction) * 1e-3 * b.length_init[0] / (5 * tau_t)
    p.velocity = np.stack([np.zeros(3), v])
    dt = tau_t / 200
    ds = run(p, b, Maxwell("exponential"), dt, 1000, columns=STATE)
    e = energies(ds, p, b, kinetic="half_step")
    power_in = (ds.force_normal.values[:, 0] + ds.force_tangential.values[:, 0]) @ v
    work = np.concatenate([[0], np.cumsum(0.5 * (power_in[1:] + power_in[:-1]) * dt)])
    balance = e.stored.values + e.dissipated.values
    assert e.dissipated.values[-1] > 0.5 * work[-1]  # well into the viscous regime
    # trapezoidal quadratures of smooth signals: error ~ (dt / tau)^2 / 12 <= 1.4e-5
    assert np.abs(balance - work).max() <= 2e-5 * work[-1]


@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_viscous_energy_balance_of_a_free_cluster(relaxation):
    """Kinetic + stored + dissipated energy of the vibrating cube with Maxwell
    bonds stays within 2e-3 of the initial energy at dt = 0.05 dt_crit, over
    5 tau_n, by which time most of it has gone through the dashpots.

    tau_n = 5 / w_min (w_min the slowest deformation mode, ~9e4 rad/s): every
    mode oscillates several times per relaxation time; the explicit update's
    stability limit (dt w)^2 + 2 dt / tau < 4 is then far from dt = 0.05
    dt_crit. The exponential update's balance error is O(dt^2) (halving dt
    divides it by 4); the explicit one's has an O(dt / tau) part too: the
    factor 1 - z relaxes the state of the step before, so the discrete
    dissipation lags the stored energy by about z U / 2.
    """
    errors = []
    for fraction in (0.05, 0.025):
        p, b, rng = bonded_cube(4)
        w = frequencies(p, b)
        tau = 5 / w[6]
        b.viscosity = b.young * tau * rng.uniform(0.7, 1.3, len(b))
        excite(p, rng)
        dt = fraction * 2 / w[-1]
        e = energies(run(p, b, Maxwell(relaxation), dt, int(5 * tau / dt)), p, b)
        E0 = e.total.values[0]
        errors.append(np.abs(e.total.values - E0).max() / E0)
        assert e.dissipated.values[-1] > 0.8 * E0
    assert errors[0] <= 2e-3, errors
    ratio = errors[0] / errors[1]
    assert (3.5 < ratio < 4.5) if relaxation == "exponential" else ratio > 1.8, errors
