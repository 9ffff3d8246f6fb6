"""The Burgers bond (systems/bond_laws/burgers.py) against closed forms, its numpy twin,
an 80-digit reference of its step and its limits.

Closed forms, per direction, from rest (Findley, Lai and Onaran 1976, ch. 5, with
E1 = k_M, eta1 = c_M of the Maxwell arm and E2 = k_K, eta2 = c_K of the Kelvin
arm, all stiffnesses and dashpots of the bond, modulus times A / L_init):

    relaxation modulus  R(t) = sum_i C_i e^{-r_i t},
        C_1 = (q1 - q2 r1) / D,  C_2 = -(q1 - q2 r2) / D,  r_1,2 = (p1 -+ D) / (2 p2)
        p1 = c_M / k_M + c_M / k_K + c_K / k_K,  p2 = c_M c_K / (k_M k_K),
        q1 = c_M,  q2 = c_M c_K / k_K,  D = sqrt(p1^2 - 4 p2)
    Kelvin deformation after a unit step strain (x_K' = (F - k_K x_K) / c_K):
        X(t) = (1 / c_K) sum_i C_i (e^{-r_i t} - e^{-beta t}) / (beta - r_i),
        beta = k_K / c_K
    creep under a constant force P:
        x(t) = P / k_M + P t / c_M + P / k_K (1 - e^{-beta t}),
        x_K(t) = P / k_K (1 - e^{-beta t})

Responses to a ramp at velocity v (the integrals of R and X) and to a displacement
x0 applied at constant rate over one step h and then held (their differences,
written without cancellation) follow in ``Arms``. The engine applies motion as
constant velocities over each step, which is exactly what the exponential update
integrates, so its ramp and step-hold answers are these closed forms to round-off
at any dt; the explicit update is first order and is held to 1e-3 at a resolved dt
(dt r_2 = 5e-4, r_2 the fast rate), its long runs sampled every 10th step.

The moments with ``relax_moments=True`` follow the same closed forms with the
bending constants k_M = E I / L_init, k_K = E_K I / L_init, c_M = eta I / L_init,
c_K = eta_K I / L_init (and torsion's with G, G_K and J = 2 I), for the
element's moment m = -M (the moment on particle i restores) driven by the
relative rotation of the spheres (w_i - w_j) dt, and the Kelvin arm's rotation
theta_K for x_K: a held bend relaxes with R(t), a constant moment creeps with
the compliance 1 / k_M + t / c_M + (1 - e^{-beta t}) / k_K.

Step bookkeeping, prescribed motion and the two geometries are those of
test_maxwell_analytic.py, whose drivers (Pair, Schedule, RigidSpin) are used here.
"""

import importlib.util
import math
import pathlib
import pickle
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

import reference as ref
from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, critical_timestep, default_pipeline, every
from viscobond.systems import BondForce, BondKinematics, Leapfrog, Recorder
from viscobond.systems.bond_laws import Burgers, Maxwell
from viscobond.systems.kernels.bond_laws.burgers import burgers, step_matrix
from viscobond.systems.kernels.bond_laws.maxwell import EXPLICIT, EXPONENTIAL
from viscobond.testing import blows_up


def _sibling(name):
    """A test module beside this one, for its helpers (pytest's importlib mode
    keeps test modules off sys.path)."""
    path = pathlib.Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"_burgers_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


mx = _sibling("test_maxwell_analytic")
kv = _sibling("test_kernels_vs_numpy")
pair = mx.pair  # the fixture: both geometries

YOUNG, ETA = mx.YOUNG, mx.ETA   # Maxwell arm: E / eta = 1000 /s
KELVIN_YOUNG = 4.0e8            # Pa
KELVIN_ETA = 4.0e5              # Pa s: E_K / eta_K = 1000 /s, E / eta_K = 500 /s
# normal rates r = 500 and 2000 /s. The explicit update at dt r_2 = 5e-4, the
# exponential one at dt r_2 = 0.04 (it is exact at any dt); both over 5 ms.
# (dt, steps, tolerance, recorded every n-th step)
RUNS = {"explicit": (2.5e-7, 20000, 1e-3, 10), "exponential": (2.0e-5, 250, 1e-12, 1)}
STATE = (*mx.STATE, "kelvin_normal", "kelvin_tangential")
#: with relax_moments: the Kelvin arm's rotations too
STATE_M = (*STATE, "kelvin_twist", "kelvin_bend")
EPS = np.finfo(float).eps
rel = mx.rel


class Arms:
    """One direction of a pair's Burgers bond: constants and closed forms."""

    def __init__(self, pair, direction, viscosity=ETA, kelvin_young=KELVIN_YOUNG,
                 kelvin_viscosity=KELVIN_ETA, section=None):
        """``direction`` "normal" (E, E_K) or "shear" (G, G_K); ``section`` the
        area A (default: the forces), or I (bending) or J (torsion)."""
        shear = 1.0 if direction == "normal" else pair.G / YOUNG
        scale = (pair.A if section is None else section) / pair.L
        k_M, k_K = YOUNG * shear * scale, kelvin_young * shear * scale
        c_M, c_K = viscosity * scale, kelvin_viscosity * scale
        self.k_M, self.k_K, self.c_M, self.c_K = k_M, k_K, c_M, c_K
        p1 = c_M / k_M + c_M / k_K + c_K / k_K
        p2 = c_M * c_K / (k_M * k_K)
        q1, q2 = c_M, c_M * c_K / k_K
        D = math.sqrt(p1**2 - 4 * p2)
        self.r = np.array([(p1 - D) / (2 * p2), (p1 + D) / (2 * p2)])
        self.C = np.array([(q1 - q2 * self.r[0]) / D, -(q1 - q2 * self.r[1]) / D])
        self.beta = k_K / c_K
        # the closed form's own checks: R(0) = k_M (only the spring responds at
        # once), R'(0) = -k_M (k_M / c_M + k_M / c_K) (both dashpots start to flow)
        assert abs(self.C.sum() / k_M - 1) <= 1e-14
        assert abs((self.C * self.r).sum() / (k_M * (k_M / c_M + k_M / c_K)) - 1) <= 1e-13
        # the rates of the 2 x 2 system in y = (F, k_M x_K), for the free responses
        a, b, c = k_M / c_M, self.beta, k_M / c_K
        self.matrix = np.array([[-(a + c), b], [c, -b]])

    def _terms(self, t):
        return self.r[:, None], self.C[:, None], np.asarray(t, dtype=float)[None]

    def ramp(self, v, t):
        """(F, x_K) at t after a ramp at velocity v from rest."""
        r, C, t = self._terms(t)
        b = self.beta
        F = v * np.sum(C * -np.expm1(-r * t) / r, axis=0)
        x = v / self.c_K * np.sum(C / (b - r) * (-np.expm1(-r * t) / r
                                                 + np.expm1(-b * t) / b), axis=0)
        return F, x

    def step(self, x0, h, t):
        """(F, x_K) at t >= h after the displacement x0 at constant rate over [0, h]."""
        r, C, t = self._terms(t)
        b = self.beta
        F = x0 * np.sum(C * np.exp(-r * (t - h)) * -np.expm1(-r * h) / (r * h), axis=0)
        x = x0 / (h * self.c_K) * np.sum(
            C / (b - r) * (np.exp(-r * (t - h)) * -np.expm1(-r * h) / r
                           + np.exp(-b * (t - h)) * np.expm1(-b * h) / b), axis=0)
        return F, x

    def creep(self, P, t):
        """(x, x_K) at t under the force P applied at t = 0."""
        kelvin = P / self.k_K * -np.expm1(-self.beta * np.asarray(t))
        return P / self.k_M + P * t / self.c_M + kelvin, kelvin

    def free(self, relaxation, dt, steps):
        """E^k for k = 0..steps: the free response of y = (F, k_M x_K)."""
        if relaxation == "exponential":
            return np.array([expm(self.matrix * dt * k) for k in range(steps + 1)])
        one = np.eye(2) + dt * self.matrix
        return np.array([np.linalg.matrix_power(one, k) for k in range(steps + 1)])


#: the moments' elements: (Arms direction, section attribute of Pair, moment column, Kelvin
#: rotation column, unit vector attribute of the rotation)
MOMENTS = {"bend": ("normal", "I", "moment_tangential", "kelvin_bend", "t2"),
           "twist": ("shear", "J", "moment_normal", "kelvin_twist", "n")}


def moment_arms(pair, which, **kwargs):
    """The Arms of the bending ("bend") or torsional ("twist") element."""
    direction, section = MOMENTS[which][:2]
    return Arms(pair, direction, section=getattr(pair, section), **kwargs)


def burgers_scene(pair, viscosity=ETA, kelvin_young=KELVIN_YOUNG, kelvin_viscosity=KELVIN_ETA,
                  **kwargs):
    scene = pair.scene(viscosity=viscosity, **kwargs)
    scene.bonds.kelvin_young = [kelvin_young]
    scene.bonds.kelvin_viscosity = [kelvin_viscosity]
    return scene


def along(ds, name, direction):
    """The component of a recorded vector of bond 0 along a fixed unit vector."""
    return ds[name].values[:, 0] @ direction


def run(scene, law, driver, dt, steps, stride=1):
    """Steps 0..steps, recorded every stride-th (the Recorder is most of a step's cost):
    the law's state and the normal."""
    state = [c.split(".")[1] for c in law.state]
    scene.pipeline = [BondKinematics(), BondForce(law), Recorder(every(stride), *state, "normal"),
                      driver]
    return scene.run(steps=steps + 1, dt=dt)


# -- 1. relaxation: ramp from rest, step then hold -----------------------------------
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_axial_ramp_from_rest(pair, relaxation):
    """j pulled along n at constant v from rest (the engine's own prescribed
    motion): F and x_K follow v int R and v int X. Exponential: to round-off at
    a coarse dt; explicit: within 1e-3 of the largest F at dt r_2 = 5e-4. Along
    n only: no shear, no moments."""
    dt, steps, tol, stride = RUNS[relaxation]
    v = 2e-3
    arms = Arms(pair, "normal")
    scene = burgers_scene(pair, velocity=[[0, 0, 0], v * pair.n])
    ds = run(scene, Burgers(relaxation), Leapfrog(), dt, steps, stride)
    t = ds.time.values
    F, x = along(ds, "force_normal", pair.n), along(ds, "kelvin_normal", pair.n)
    assert F[0] == 0.0 and x[0] == 0.0
    want_F, want_x = arms.ramp(v, t)
    errs = (rel(F, want_F), rel(x, want_x))
    if relaxation == "exponential":  # pointwise, not only against the largest value
        errs += (np.max(np.abs(F[1:] / want_F[1:] - 1)), np.max(np.abs(x[1:] / want_x[1:] - 1)))
    print(f"Burgers ramp {relaxation}: F, x_K errors " + ", ".join(f"{e:.2e}" for e in errs))
    assert max(errs) <= tol
    # the Kelvin arm took a real share (so x_K is tested), and the force is no Maxwell one
    assert x[-1] * arms.k_K > 0.2 * F[-1]
    assert rel(F, pair.k_a * v * ETA / YOUNG * -np.expm1(-t * YOUNG / ETA)) > 0.1
    # along the bond's normal, which the positions' rounding turns from pair.n:
    # each drift rounds j's coordinates by eps/2 |x|, so the normal turns by at most
    # turn = sqrt(3) steps eps/2 max|x| / d, plus its own rounding (3.7e-12 over
    # 20000 steps; 1.3e-12 seen). The tangential increments are then at most
    # turn |v dt|, and the response to them is at most turn times that of the
    # normal ramp: the shear springs are the normal ones times s = G / E, the
    # dashpots the same, so the shear responses are the normal ones at time s t
    # (F) or at time s t over s (x_K), both ramps rising and their kernels >= 0.
    n = ds.normal.values[:, 0]
    scale_F, scale_x = np.abs(F).max(), np.abs(x).max()
    turn = (math.sqrt(3) * steps * EPS / 2 * (np.abs(pair.x).max() + v * t[-1]) / pair.d
            + 4 * EPS)
    assert np.abs(ds.force_normal.values[:, 0] - F[:, None] * n).max() <= 1e-12 * scale_F
    assert np.abs(ds.kelvin_normal.values[:, 0] - x[:, None] * n).max() <= 1e-12 * scale_x
    assert np.abs(ds.force_tangential.values).max() <= turn * scale_F
    assert np.abs(ds.kelvin_tangential.values).max() <= turn * YOUNG / pair.G * scale_x
    assert not np.any(ds.moment_normal.values) and not np.any(ds.moment_tangential.values)


@pytest.mark.parametrize("direction", ["normal", "shear"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_step_then_hold(pair, relaxation, direction):
    """j displaced by x0 over the first step (along n, or along t1 with the
    rotations held), then held: the two-exponential relaxation of F and the
    Kelvin arm's deformation rising and then relaxing with it, normal with
    E, E_K, shear with G, G_K. Exponential: to round-off at a coarse dt (the
    shear offset, 1e-7 d, turns the normal by 1e-7: the t1 components lose
    1e-15); explicit: within 1e-3 at dt r_2 = 5e-4."""
    dt, steps, tol, stride = RUNS[relaxation]
    if direction == "normal":
        x0, u, name, other = 1e-6, pair.n, "normal", "tangential"
    else:
        x0, u, name, other = 1e-7 * pair.d, pair.t1, "tangential", "normal"
    arms = Arms(pair, direction)
    scene = burgers_scene(pair)
    ds = run(scene, Burgers(relaxation), mx.step_then_hold(np.array([[0, 0, 0], x0 / dt * u])),
             dt, steps, stride)
    t = ds.time.values
    F, x = along(ds, f"force_{name}", u), along(ds, f"kelvin_{name}", u)
    assert F[0] == 0.0 and x[0] == 0.0
    want_F, want_x = arms.step(x0, dt, t[1:])
    errs = (rel(F[1:], want_F), rel(x[1:], want_x))
    if relaxation == "exponential":
        errs += (np.max(np.abs(F[1:] / want_F - 1)), np.max(np.abs(x[1:] / want_x - 1)))
    print(f"Burgers step-hold {direction} {relaxation}: F, x_K errors "
          + ", ".join(f"{e:.2e}" for e in errs))
    assert max(errs) <= tol
    assert F[-1] < 0.2 * F[1]  # it really relaxed
    assert x.max() * arms.k_K > 0.1 * F[1] and x.argmax() not in (1, len(x) - 1)  # rose, fell
    # each vector stays on its direction
    for vec, part in ((f"force_{name}", F), (f"kelvin_{name}", x)):
        assert np.all(np.linalg.norm(ds[vec].values[1:, 0], axis=1) <= (1 + 1e-12) * part[1:])
    if direction == "normal":
        assert np.abs(ds[f"force_{other}"].values).max() <= 1e-12 * F.max()
        assert np.abs(ds[f"kelvin_{other}"].values).max() <= 1e-12 * x.max()


# -- 2. creep --------------------------------------------------------------------
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_creep_under_constant_force(pair, relaxation):
    """Creep by displacement control: the bond is loaded to F = P at t = 0 (the
    spring's instantaneous response, x_K = 0), then j follows the closed-form
    creep curve x(t) - P / k_M along n, as the chord of each step (what a
    particle moving along the curve gives the kinematics). The force must stay
    P and the Kelvin arm follow P / k_K (1 - e^{-beta t}), within 1e-3 at a
    resolved dt for both updates (the chords are exact at the step ends only, so
    neither is exact here). Control: the same motion with a rigid Kelvin arm
    (Maxwell) gets a force far from P."""
    dt, steps, stride = 1.0e-6, 5000, 10
    P = 0.5
    arms = Arms(pair, "normal")
    t = np.arange(steps + 2) * dt
    x, kelvin = arms.creep(P, t)
    chord = P * dt / arms.c_M + np.diff(kelvin)  # x(t + dt) - x(t) without cancellation
    rest = np.zeros((2, 3))

    def motion(k):
        return np.array([[0, 0, 0], chord[k] / dt * pair.n]), rest

    results = {}
    for kelvin_young in (KELVIN_YOUNG, np.inf):
        scene = burgers_scene(pair, kelvin_young=kelvin_young)
        scene.bonds.force_normal = [P * pair.n]
        results[kelvin_young] = run(scene, Burgers(relaxation), mx.Schedule(motion), dt, steps,
                                    stride)
    ds = results[KELVIN_YOUNG]
    F, xk = along(ds, "force_normal", pair.n), along(ds, "kelvin_normal", pair.n)
    err_F = np.max(np.abs(F / P - 1))
    err_x = np.max(np.abs(xk - kelvin[:steps + 1:stride])) / (P / arms.k_K)
    print(f"Burgers creep {relaxation}: F / P - 1 {err_F:.2e}, x_K {err_x:.2e}")
    assert err_F <= 1e-3 and err_x <= 1e-3
    assert xk[-1] > 0.99 * P / arms.k_K  # the Kelvin arm crept fully (5 retardation times)
    maxwell = along(results[np.inf], "force_normal", pair.n)
    assert np.max(np.abs(maxwell / P - 1)) > 0.1


# -- 2b. the moments with relax_moments: relaxation and creep ------------------------
@pytest.mark.parametrize("which", ["bend", "twist"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_held_rotation_relaxes_the_moment(pair, relaxation, which):
    """relax_moments: the spheres turned against each other by theta0 over the
    first step (opposite spins w_i = -w_j about t2, or about n: the bond's
    midpoint and frame stay put, nothing else deforms), then held. The
    element's moment m = -M follows the step response of R(t) with the
    bending constants (E I, E_K I, eta I, eta_K I over L_init) or the
    torsional ones (G J, G_K J, eta J, eta_K J), and theta_K rises and
    relaxes with it. Exponential: to round-off at a coarse dt, pointwise;
    explicit: within 1e-3 at dt r_2 = 5e-4. No force appears; without
    relax_moments the same motion holds the moment at -k theta0."""
    dt, steps, tol, stride = RUNS[relaxation]
    _, _, moment, kelvin, axis = MOMENTS[which]
    other = "moment_normal" if which == "bend" else "moment_tangential"
    u = getattr(pair, axis)
    theta0 = 2e-3
    arms = moment_arms(pair, which)
    w = theta0 / (2 * dt) * u  # w_i - w_j = 2 w: theta0 over the step
    motion = lambda: mx.step_then_hold(np.zeros((2, 3)), np.array([w, -w]))
    ds = run(burgers_scene(pair), Burgers(relaxation, relax_moments=True), motion(), dt, steps,
             stride)
    t = ds.time.values
    m, th = -along(ds, moment, u), along(ds, kelvin, u)
    assert m[0] == 0.0 and th[0] == 0.0
    want_m, want_th = arms.step(theta0, dt, t[1:])
    errs = (rel(m[1:], want_m), rel(th[1:], want_th))
    if relaxation == "exponential":  # pointwise, not only against the largest value
        errs += (np.max(np.abs(m[1:] / want_m - 1)), np.max(np.abs(th[1:] / want_th - 1)))
    print(f"Burgers held {which} {relaxation}: m, theta_K errors "
          + ", ".join(f"{e:.2e}" for e in errs))
    assert max(errs) <= tol
    assert m[-1] < 0.2 * m[1]  # it really relaxed
    assert th.max() * arms.k_K > 0.1 * m[1] and th.argmax() not in (1, len(th) - 1)  # rose, fell
    for vec, part in ((moment, m), (kelvin, th)):  # each vector stays on its direction
        assert np.all(np.linalg.norm(ds[vec].values[1:, 0], axis=1) <= (1 + 1e-12) * part[1:])
    for name in ("force_normal", "force_tangential", "kelvin_normal", "kelvin_tangential"):
        assert not np.any(ds[name].values), name
    assert np.abs(ds[other].values).max() <= 1e-12 * m.max()
    if relaxation == "exponential":  # control: the default keeps the moment elastic
        held = run(burgers_scene(pair), Burgers(relaxation), motion(), dt, steps)
        assert rel(-along(held, moment, u)[1:], arms.k_M * theta0) <= 1e-12


@pytest.mark.parametrize("which", ["bend", "twist"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_creep_under_constant_moment(pair, relaxation, which):
    """Creep by rotation control, as test_creep_under_constant_force: the bond
    pre-loaded with the moment M = -m0 u (the spring's instantaneous
    response, theta_K = 0), then the spheres turned against each other
    along the closed-form creep curve phi(t) - m0 / k_M = m0 t / c_M +
    m0 / k_K (1 - e^{-beta t}) (the chord of each step): the moment stays
    m0 and the Kelvin arm's rotation follows m0 / k_K (1 - e^{-beta t}),
    within 1e-3 at a resolved dt for both updates, bending (E, E_K on I) and
    torsion (G, G_K on J). Control: a rigid Kelvin arm (Maxwell) under the
    same motion gets a moment far from m0."""
    dt, steps, stride = 1.0e-6, 5000, 10
    _, _, moment, kelvin, axis = MOMENTS[which]
    u = getattr(pair, axis)
    arms = moment_arms(pair, which)
    m0 = 1e-3 * arms.k_M  # an elastic rotation of 1e-3 rad
    t = np.arange(steps + 2) * dt
    _, creep = arms.creep(m0, t)
    chord = m0 * dt / arms.c_M + np.diff(creep)
    rest = np.zeros((2, 3))

    def motion(k):
        w = chord[k] / (2 * dt) * u
        return rest, np.array([w, -w])

    results = {}
    for kelvin_young in (KELVIN_YOUNG, np.inf):
        scene = burgers_scene(pair, kelvin_young=kelvin_young)
        setattr(scene.bonds, moment, [-m0 * u])
        results[kelvin_young] = run(scene, Burgers(relaxation, relax_moments=True),
                                    mx.Schedule(motion), dt, steps, stride)
    ds = results[KELVIN_YOUNG]
    m, th = -along(ds, moment, u), along(ds, kelvin, u)
    err_m = np.max(np.abs(m / m0 - 1))
    err_th = np.max(np.abs(th - creep[:steps + 1:stride])) / (m0 / arms.k_K)
    print(f"Burgers {which} creep {relaxation}: m / m0 - 1 {err_m:.2e}, theta_K {err_th:.2e}")
    assert err_m <= 1e-3 and err_th <= 1e-3
    # the Kelvin arm crept most of the way (5 retardation times bending, 1.9 torsion)
    assert th[-1] > 0.99 * creep[steps] and creep[steps] > 0.8 * m0 / arms.k_K
    maxwell = -along(results[np.inf], moment, u)
    assert np.max(np.abs(maxwell / m0 - 1)) > 0.1


# -- 3. Maxwell limit --------------------------------------------------------------
MAXWELL_CASES = {"E_K inf": (np.inf, KELVIN_ETA), "E_K, eta_K inf": (np.inf, np.inf),
                 "eta_K inf": (KELVIN_YOUNG, np.inf)}


@pytest.mark.parametrize("relax_moments", [False, True], ids=["elastic-moments",
                                                           "relax-moments"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_rigid_kelvin_arm_is_maxwell(pair, relaxation, relax_moments):
    """A general prescribed motion (stretch, shear, bending, torsion, spin: the
    frame turns) on a Burgers bond with a rigid Kelvin arm gives the states of
    Maxwell with the same ``relax_moments`` bit for bit; the Kelvin deformation
    (and, relaxing the moments, its rotations) stays zero (or, pre-set where
    the arm is a spring locked by eta_K = inf, keeps its magnitude, turned with
    the frame along n and off it). Continuity: a nearly rigid Kelvin arm
    (finite, through the general formula: eta_K = 1e25 eta_K, and, exponential
    only since forward Euler is unstable there, E_K = 1e25 E_K) is Maxwell to
    1e-13."""
    dt, steps = 2e-5, 200
    vel = np.array([[1e-3, 0, -2e-3], 2e-3 * pair.n + 1e-3 * pair.t1 + [0.5e-3, 0, 0]])
    ang = np.array([3.0 * pair.t2 + 5.0 * pair.n, -2.0 * pair.t1 + 40.0 * pair.n])

    def motion(**kelvin):
        scene = burgers_scene(pair, velocity=vel, angular_velocity=ang, **kelvin)
        return scene, Leapfrog()

    scene, driver = motion()
    want = run(scene, Maxwell(relaxation, relax_moments=relax_moments), driver, dt, steps)
    scale = {name: np.abs(want[name].values).max() for name in mx.STATE}
    assert min(scale.values()) > 0
    # the moments really differ between the two Maxwell variants
    other = run(motion()[0], Maxwell(relaxation, relax_moments=not relax_moments), Leapfrog(),
                dt, steps)
    assert rel(other.moment_tangential.values, want.moment_tangential.values) > 1e-3
    cases = dict(MAXWELL_CASES)
    cases["eta_K 1e25"] = (KELVIN_YOUNG, 1e25 * KELVIN_ETA)
    if relaxation == "exponential":
        cases["E_K 1e25"] = (1e25 * KELVIN_YOUNG, KELVIN_ETA)
    for case, (ky, ke) in cases.items():
        scene, driver = motion(kelvin_young=ky, kelvin_viscosity=ke)
        preset = case == "eta_K inf"
        if preset:
            scene.bonds.kelvin_normal = [2e-7 * pair.n]
            scene.bonds.kelvin_tangential = [1e-7 * pair.t2]
            if relax_moments:
                scene.bonds.kelvin_twist = [3e-4 * pair.n]
                scene.bonds.kelvin_bend = [-2e-4 * pair.t1]
        got = run(scene, Burgers(relaxation, relax_moments=relax_moments), driver, dt, steps)
        errs = {name: rel(got[name].values, want[name].values) for name in mx.STATE}
        print(f"Burgers {case} vs Maxwell {relaxation}: "
              + ", ".join(f"{k} {v:.1e}" for k, v in errs.items()))
        if case in MAXWELL_CASES:
            for name in mx.STATE:
                assert np.array_equal(got[name].values, want[name].values), (case, name)
        else:
            assert max(errs.values()) <= 1e-13, case
        pairs = [("kelvin_normal", "kelvin_tangential", 2e-7, 1e-7)]
        if relax_moments:
            pairs.append(("kelvin_twist", "kelvin_bend", 3e-4, 2e-4))
        else:
            assert "kelvin_twist" not in scene.bonds.stored  # no memory for what is not used
        for along_n, across_n, size_n, size_t in pairs:
            xn, xt = got[along_n].values[:, 0], got[across_n].values[:, 0]
            if preset:
                n = got.normal.values[:, 0]
                assert np.abs(np.linalg.norm(xn, axis=1) / size_n - 1).max() <= 1e-12
                assert np.abs(np.linalg.norm(xt, axis=1) / size_t - 1).max() <= 1e-12
                assert np.abs(np.einsum("ki,ki->k", xn, n) / size_n - 1).max() <= 1e-12
                assert np.abs(np.einsum("ki,ki->k", xt, n)).max() <= 1e-12 * size_t
            elif case in MAXWELL_CASES:
                assert not np.any(xn) and not np.any(xt)
        # (the nearly rigid arms: x_K ~ F / k_K, 1e-25 of a Maxwell spring's stretch)


# -- 4. objectivity and rest ----------------------------------------------------
@pytest.mark.parametrize("relax_moments", [False, True], ids=["elastic-moments",
                                                           "relax-moments"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_preloaded_pair_spun_rigidly_through_a_full_turn(pair, relaxation, relax_moments):
    """A pre-loaded pair (F_n, F_t, the Kelvin deformations x_n, x_t, the
    moments and, relaxing them, the Kelvin rotations; x_t not parallel to F_t,
    theta_bend not parallel to M_t) translated and spun rigidly through one
    full turn about an oblique axis (RigidSpin: increments of round-off). Each
    direction then follows its free response y_k = E^k y_0 in the turning frame,
    y = (F, k_M x_K) (the moments: (m, k_M theta_K), m = -M, with the bending
    and torsional constants): exp(A t_k) (exponential), (I + A dt)^k
    (explicit), each tangential component on its own. So the magnitudes of
    the force and Kelvin vectors (and of the relaxing moments) follow it to
    1e-10, elastic moments keep theirs, the normal ones (and the twists)
    stay along n (with their signs), the tangential ones off it, and after
    the turn every vector is the reference vector of the unturned pair."""
    steps, dt = 720, mx.DT
    rate = 2 * math.pi / (steps * dt)
    slow = 7.0  # relaxation times about 7 ms and longer: the state is still there after 14 ms
    scene = burgers_scene(pair, viscosity=slow * ETA, kelvin_viscosity=slow * KELVIN_ETA)
    u1, u2 = mx.unit(0.6 * pair.t1 - 0.8 * pair.t2), mx.unit(0.3 * pair.t1 + pair.t2)
    start = {"force_normal": 0.5 * pair.n, "force_tangential": 0.2 * u1,
             "kelvin_normal": 3e-7 * pair.n, "kelvin_tangential": -1e-6 * u2,
             "moment_normal": -1e-4 * pair.n, "moment_tangential": 2e-4 * u2}
    if relax_moments:  # (k_M theta_K of the order of the moments)
        start.update(kelvin_twist=1e-3 * pair.n, kelvin_bend=-1e-3 * u1)
    for name, value in start.items():
        setattr(scene.bonds, name, value[None])
    spin = mx.RigidSpin(pair.x, centre=(1e-3, -2e-3, 0.5e-3), axis=(0.4, 0.7, -0.59),
                        rate=rate, drift=(0.01, 0.0, -0.02))
    ds = run(scene, Burgers(relaxation, relax_moments=relax_moments), spin, dt, steps)
    want = {}
    slow_arms = dict(viscosity=slow * ETA, kelvin_viscosity=slow * KELVIN_ETA)
    for direction, name in (("normal", "normal"), ("shear", "tangential")):
        arms = Arms(pair, direction, **slow_arms)
        E = arms.free(relaxation, dt, steps)
        F0, w0 = start[f"force_{name}"], arms.k_M * start[f"kelvin_{name}"]
        want[f"force_{name}"] = E[:, 0, :1] * F0 + E[:, 0, 1:] * w0
        want[f"kelvin_{name}"] = (E[:, 1, :1] * F0 + E[:, 1, 1:] * w0) / arms.k_M
    for which, (_, _, name, kelvin, _) in MOMENTS.items():
        if not relax_moments:
            want[name] = np.broadcast_to(start[name], (steps + 1, 3))
            continue
        arms = moment_arms(pair, which, **slow_arms)
        E = arms.free(relaxation, dt, steps)
        m0, w0 = -start[name], arms.k_M * start[kelvin]
        want[name] = -(E[:, 0, :1] * m0 + E[:, 0, 1:] * w0)
        want[kelvin] = (E[:, 1, :1] * m0 + E[:, 1, 1:] * w0) / arms.k_M
    n = ds.normal.values[:, 0]
    errs, ends = {}, {}
    for name, value in want.items():
        vec = ds[name].values[:, 0]
        mag, mag_want = np.linalg.norm(vec, axis=1), np.linalg.norm(value, axis=1)
        errs[name] = np.max(np.abs(mag / mag_want - 1))
        ends[name] = np.linalg.norm(vec[-1] - value[-1]) / mag_want[-1]
        part = np.einsum("ki,ki->k", vec, n)
        if name.endswith("normal") or name == "kelvin_twist":
            assert np.max(np.abs(np.abs(part) / mag - 1)) <= 1e-12, name
            assert np.all(np.sign(part) == np.sign(start[name] @ pair.n)), name
        else:
            assert np.max(np.abs(part) / mag) <= 1e-12, name
    print(f"Burgers rigid spin {relaxation}: magnitudes "
          + ", ".join(f"{k} {v:.1e}" for k, v in errs.items())
          + "; after the turn " + ", ".join(f"{v:.1e}" for v in ends.values()))
    assert max(errs.values()) <= 1e-10 and max(ends.values()) <= 1e-10
    # the state really evolved, and the tangential pair really mixed
    assert np.linalg.norm(want["force_normal"][-1]) < 0.5 * 0.5
    turn = want["force_tangential"][-1] / np.linalg.norm(want["force_tangential"][-1])
    assert turn @ u1 < 0.99
    if relax_moments:
        assert np.linalg.norm(want["moment_normal"][-1]) < 0.5 * 1e-4
        turn = want["moment_tangential"][-1] / np.linalg.norm(want["moment_tangential"][-1])
        assert turn @ u2 < 0.99


@pytest.mark.parametrize("relax_moments", [False, True], ids=["elastic-moments",
                                                           "relax-moments"])
@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
def test_zero_force_at_rest(relaxation, relax_moments):
    """Free bonded spheres at rest (oblique, unequal, Leapfrog with inertia):
    no force, moment or Kelvin deformation (or rotation) ever appears and
    nothing moves."""
    p = Particles()
    x = np.array([[1e-4, 2e-4, -3e-4], [1e-4, 2e-4, -3e-4]])
    x[1] += 2.15e-3 * mx.unit((0.3, -0.5, 0.8))
    p.add(position=x, radius=[0.8e-3, 1.3e-3], density=2500.0)
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.6, young=YOUNG, poisson=0.22,
                         viscosity=ETA, kelvin_young=KELVIN_YOUNG, kelvin_viscosity=KELVIN_ETA)
    scene = Scene(p, b)
    state = STATE_M if relax_moments else STATE
    scene.pipeline = [BondKinematics(), BondForce(Burgers(relaxation, relax_moments)),
                      mx.record(*state, "position", "force", "torque"), Leapfrog()]
    ds = scene.run(steps=50, dt=1e-6)
    for name in (*state, "force", "torque"):
        assert not np.any(ds[name].values), name
    assert np.array_equal(ds.position.values, np.broadcast_to(x, ds.position.shape))


def test_relaxing_moments_survive_a_checkpoint(pair, tmp_path):
    """The Kelvin rotations are lazy bond columns like the Kelvin
    deformations: stored once Burgers(relax_moments=True) runs, saved and
    loaded with the scene, and the loaded scene continues with the same
    bits as the one that never stopped."""
    vel = np.array([[0, 0, 0], 2e-3 * pair.n + 1e-3 * pair.t1])
    ang = np.array([3.0 * pair.t2 + 5.0 * pair.n, -2.0 * pair.t1 + 40.0 * pair.n])
    scene = burgers_scene(pair, velocity=vel, angular_velocity=ang)
    scene.pipeline = [BondKinematics(), BondForce(Burgers("exponential", relax_moments=True)),
                      Leapfrog()]
    scene.run(steps=20, dt=2e-5, progress=False)
    assert {"kelvin_twist", "kelvin_bend"} <= set(scene.bonds.stored)
    assert np.abs(scene.bonds.kelvin_bend).max() > 0 and np.abs(scene.bonds.kelvin_twist).max() > 0
    scene.save(tmp_path / "state.nc")
    loaded = Scene.load(tmp_path / "state.nc")
    assert repr(loaded.pipeline[1]) == repr(scene.pipeline[1])
    for name in STATE_M:
        assert np.array_equal(getattr(loaded.bonds, name), getattr(scene.bonds, name)), name
    for s in (scene, loaded):
        s.run(steps=20, dt=2e-5, progress=False)
    for name in STATE_M:
        assert np.array_equal(getattr(loaded.bonds, name), getattr(scene.bonds, name)), name


# -- 5. the kernel: its twin, and its step to round-off ---------------------------------
def moments_twin(moments, rotations, T, n, increments, radius, young, poisson, viscosity,
                 kelvin_young, kelvin_viscosity, length_init, dt, exponential=False):
    """Burgers' moments with ``relax_moments``, in numpy, from its docstring:
    moments = (M_n, M_t), rotations = (theta_twist, theta_bend) (the Kelvin
    arm's), (nb, 3) each, turned with T and projected along / off n. Per
    element (torsion: G, G_K on J = 2 I; bending: E, E_K on I = pi R^4 / 4),
    y = (m, k_M theta_K, k_M dphi) with m = -M, k_M = k S / L_init obeys
    y' = M y / dt with M = [[-(a + c), b, 1], [c, -b, 0], [0, 0, 0]],
    a = dt k / eta, b = dt k_K / eta_K, c = dt k / eta_K (a rigid Kelvin arm:
    b = c = 0): y <- expm(M) y or (I + M) y, as tests/reference.burgers does
    for the forces. Returns ((M_n, M_t), (theta_twist, theta_bend))."""
    rotate = lambda s: np.einsum("bij,bj->bi", T, s)
    along_n = lambda u: n * np.sum(n * u, axis=1, keepdims=True)
    M_n, M_t = (rotate(s) for s in moments)
    x_w, x_b = (rotate(s) for s in rotations)
    M_n, x_w = along_n(M_n), along_n(x_w)
    M_t, x_b = M_t - along_n(M_t), x_b - along_n(x_b)
    I = np.pi * radius**4 / 4
    shear = 1 / (2 * (1 + poisson))
    rigid = np.isinf(kelvin_young) | np.isinf(kelvin_viscosity)

    def element(M, x, dphi, k, k_K, section):
        k_M = (k * section / length_init)[:, None]
        A = np.zeros((len(M), 3, 3))
        with np.errstate(invalid="ignore"):
            b = np.where(rigid, 0.0, dt * k_K / kelvin_viscosity)
            c = np.where(rigid, 0.0, dt * k / kelvin_viscosity)
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2] = -(dt * k / viscosity + c), b, 1.0
        A[:, 1, 0], A[:, 1, 1] = c, -b
        step = expm(A) if exponential else np.eye(3) + A
        y = np.einsum("bij,bjd->bid", step, np.stack([-M, k_M * x, k_M * dphi], axis=1))
        return -y[:, 0], y[:, 1] / k_M

    M_n, x_w = element(M_n, x_w, increments[2], young * shear, kelvin_young * shear, 2 * I)
    M_t, x_b = element(M_t, x_b, increments[3], young, kelvin_young, I)
    return (M_n, M_t), (x_w, x_b)


@pytest.mark.parametrize("relax_moments", [False, True], ids=["elastic-moments",
                                                           "relax-moments"])
@pytest.mark.parametrize("exponential", [False, True])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dt=st.floats(1e-7, 1e-4))
def test_kernel_matches_numpy(seed, dt, exponential, relax_moments):
    """Random polydisperse oblique bonds with random motion and pre-loaded
    states (test_kernels_vs_numpy's scene) plus random Kelvin arms, a quarter
    with kelvin_young = inf, a quarter with kelvin_viscosity = inf, and random
    Kelvin deformations (and rotations; zero where E_K = inf): every state
    equals reference.burgers (scipy's expm of the augmented 3 x 3 step) and,
    relaxing the moments, :func:`moments_twin` to 1e-12."""
    p, b, rng = kv.random_bonded(seed)
    nb = len(b)
    ky = rng.uniform(1e7, 1e9, nb)
    ke = rng.uniform(1e2, 1e4, nb)
    kind = rng.integers(0, 4, nb)
    ky[kind == 0] = np.inf
    ke[kind == 1] = np.inf
    b.kelvin_young, b.kelvin_viscosity = ky, ke
    for name in ("kelvin_normal", "kelvin_tangential"):
        setattr(b, name, rng.normal(0, 1e-7, (nb, 3)) * (kind != 0)[:, None])
    for name in ("kelvin_twist", "kelvin_bend"):  # radians: of the order of M / k_M
        setattr(b, name, rng.normal(0, 1e-3, (nb, 3)) * (kind != 0)[:, None])
    kv.run_kinematics(p, b, dt)
    state = tuple(getattr(b, name).copy() for name in mx.STATE)
    kelvin = (b.kelvin_normal.copy(), b.kelvin_tangential.copy())
    rotations = (b.kelvin_twist.copy(), b.kelvin_bend.copy())
    incs = (b.increment_normal, b.increment_tangential, b.increment_twist, b.increment_bend)
    want, want_k = ref.burgers(state, kelvin, b.frame_rotation, b.normal, incs, b.radius, b.young,
                               b.poisson, b.viscosity, ky, ke, b.length_init, dt, exponential)
    want_r = rotations
    if relax_moments:
        moments, want_r = moments_twin(state[2:], rotations, b.frame_rotation, b.normal, incs,
                                       b.radius, b.young, b.poisson, b.viscosity, ky, ke,
                                       b.length_init, dt, exponential)
        want = (*want[:2], *moments)
    bad = burgers(b.radius, b.young, b.poisson, b.viscosity, b.kelvin_young, b.kelvin_viscosity,
                  b.length_init, b.intact, b.normal, b.frame_rotation, *incs, b.force_normal,
                  b.force_tangential, b.moment_normal, b.moment_tangential, b.kelvin_normal,
                  b.kelvin_tangential, b.kelvin_twist, b.kelvin_bend, dt,
                  EXPONENTIAL if exponential else EXPLICIT, relax_moments)
    assert bad == -1
    got = (b.force_normal, b.force_tangential, b.moment_normal, b.moment_tangential,
           b.kelvin_normal, b.kelvin_tangential, b.kelvin_twist, b.kelvin_bend)
    for g, w in zip(got[:6], (*want, *want_k)):
        kv.close(g, w)
    for g, w in zip(got[6:], want_r):
        if relax_moments:
            kv.close(g, w)
        else:  # not used: left as they were
            assert np.array_equal(g, w)


def exact_step(a, b, c):
    """The exponential step of y = (F, k_M x_K) with h A = [[-(a + c), b], [c, -b]]
    in 80 digits: (e^{hA} entries, (1/h) int_0^h e^{As} ds (1, 0)), by
    Sylvester's formula with the eigenvalues from the quadratic formula (its
    cancellation near equal eigenvalues costs 20 of the 80 digits here), and the
    slow scaled eigenvalue x1."""
    with localcontext() as ctx:
        ctx.prec = 80
        a, b, c = Decimal(a), Decimal(b), Decimal(c)
        M = ((-(a + c), b), (c, -b))
        root = ((a + b + c) ** 2 - 4 * a * b).sqrt()
        x1, x2 = (-(a + b + c) + root) / 2, (-(a + b + c) - root) / 2

        def f(fun):
            return [[sum(fun(xi) * (M[r][k] - (xj if r == k else 0)) / (xi - xj)
                         for xi, xj in ((x1, x2), (x2, x1))) for k in range(2)]
                    for r in range(2)]

        E = f(Decimal.exp)
        G = f(lambda x: (x.exp() - 1) / x if x else Decimal(1))
        return [E[0][0], E[0][1], E[1][0], E[1][1], G[0][0], G[1][0]], float(x1)


# (a, b, c) = dt (k / eta, k_K / eta_K, k / eta_K)
STEPS = {"resolved": (1e-3, 1e-3, 5e-4), "coarse": (1.0, 1.0, 0.5), "stiff": (20.0, 50.0, 30.0),
         "equal eigenvalues, 1e-10 apart": (1e-3, 1e-3, 1e-26),
         "equal eigenvalues, coarse": (3.0, 3.0, 1e-20), "z -> 0": (1e-14, 1e-14, 5e-15),
         "viscosity inf (SLS)": (0.0, 2e-2, 1e-2), "stiff Kelvin spring": (2e-2, 5e7, 1e-2),
         "eta_K large": (2e-2, 1e-17, 2e-17), "x2 near -1": (0.3, 0.4, 0.3000001),
         "z -> 0, 1e-30": (1e-30, 2e-30, 1e-30)}


@pytest.mark.parametrize("case", list(STEPS))
def test_exponential_step_to_round_off(case):
    """step_matrix's exponential step, every entry against the 80-digit one,
    relative to itself (each entry is a sum of non-negative terms, so it can be
    that accurate), within 4 eps (1 + |x1|) (|x1| eps: exp's own conditioning);
    covers near-equal eigenvalues (where float Sylvester would lose 10 digits),
    z -> 0, the standard linear solid, the stiff Kelvin spring and a nearly
    rigid Kelvin dashpot. The explicit step is I + hA, (1, 0)."""
    a, b, c = STEPS[case]
    got = step_matrix(a, b, c, EXPONENTIAL)
    want, x1 = exact_step(a, b, c)
    errs = [abs(float((Decimal(g) - w) / w)) for g, w in zip(got, want)]
    print(f"step {case}: " + " ".join(f"{e:.1e}" for e in errs))
    assert max(errs) <= 4 * EPS * (1 + abs(x1))
    assert step_matrix(a, b, c, EXPLICIT) == (1 - a - c, b, c, 1 - b, 1.0, 0.0)
    assert step_matrix(0.0, 0.0, 0.0, EXPONENTIAL) == (1.0, 0.0, 0.0, 1.0, 1.0, 0.0)


# -- 6. the explicit update's time-step limit with relaxing moments -----------------------
def turning_anchor(rate_w0, kelvin, kelvin_rate_w0):
    """Factory of a sphere on a bond to a clamped one, free to turn but not to
    move (the bending and the shear lever's modes only), with the Maxwell
    arm's rate E / eta = rate_w0 w0, E_K = kelvin E and E_K / eta_K =
    kelvin_rate_w0 w0, w0 = sqrt(k_b / I) of the sphere."""
    def make():
        p = Particles()
        p.add(position=[[0, 0, 0], 2.1e-3 * np.array([0.6, 0.0, 0.8])], radius=[1e-3, 1.1e-3],
              density=2500.0)
        p.fixed_translation[:] = True
        p.fixed_rotation[0] = True
        b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.6, young=1e8, poisson=0.3)
        w0 = math.sqrt(b.young[0] * math.pi * b.radius[0] ** 4 / 4 / b.length_init[0]
                       / p.inertia[1])
        b.viscosity = b.young / (rate_w0 * w0)
        b.kelvin_young = kelvin * b.young
        b.kelvin_viscosity = b.kelvin_young / (kelvin_rate_w0 * w0)
        return p, b
    return make


@pytest.mark.parametrize("rates", [(1.0, 1.0, 1.0), (0.5, 2.0, 0.3)])
def test_explicit_relaxing_moments_limit_the_step(rates):
    """Burgers(explicit, relax_moments=True) declares the bending moment's
    fast rate where an end rotates freely: on a sphere that only turns, its
    critical_timestep is below the one without relax_moments, it is stable
    there and blows up at 1 / 0.75 of it (the pairing of the fastest mode
    with the fastest rate is pessimistic here: 0.80 and 0.92 of the first
    blow-up step found on a 1 % grid), and the estimate that ignores the
    moments' rate is unstable for it."""
    make = turning_anchor(*rates)
    relaxing, elastic = Burgers("explicit", relax_moments=True), Burgers("explicit")

    def estimate(law):
        scene = Scene(*make())
        scene.pipeline = default_pipeline(scene, law=law, breakage=False)
        return critical_timestep(scene)

    dt, plain = estimate(relaxing), estimate(elastic)
    assert dt.branch == "viscous" and float(dt) < 0.95 * float(plain)
    assert not blows_up(make, relaxing, float(dt), 3000)
    assert blows_up(make, relaxing, float(dt) / 0.75, 3000)
    assert blows_up(make, relaxing, float(plain), 3000)
    assert not blows_up(make, elastic, float(plain), 3000)


# -- 7. the driver -------------------------------------------------------------------
def test_contract_options_and_checks(pair):
    law = Burgers("exponential")
    assert repr(law) == "Burgers(relaxation='exponential', relax_moments=False)"
    assert law.parameters() == {"relaxation": "exponential", "relax_moments": False}
    assert repr(Burgers()) == "Burgers(relaxation='explicit', relax_moments=False)"
    assert repr(Burgers(relax_moments=True)) == "Burgers(relaxation='explicit', relax_moments=True)"
    with pytest.raises(ValueError, match="Burgers.relaxation"):
        Burgers("implicit")
    with pytest.raises(TypeError, match=r"Burgers.relax_moments: expected True or False, "
                                        r"got 'yes'"):
        Burgers(relax_moments="yes")
    force = BondForce(law)
    for column in ("bonds.viscosity", "bonds.kelvin_young", "bonds.kelvin_viscosity"):
        assert column in force.reads
    assert {"bonds.kelvin_normal", "bonds.kelvin_tangential"} <= set(force.writes)
    # the Kelvin rotations are state only when the moments relax
    assert not {"bonds.kelvin_twist", "bonds.kelvin_bend"} & set(force.writes)
    relaxing = BondForce(Burgers(relax_moments=True))
    assert {"bonds.kelvin_twist", "bonds.kelvin_bend"} <= set(relaxing.writes)
    assert type(law).state == law.state  # the class keeps the default
    # a Burgers pickled before the option existed (no relax_moments in its
    # __dict__) loads as the default
    old = Burgers.__new__(Burgers)
    old.__dict__.update(_mode=law._mode, relaxation="exponential")
    assert old.relax_moments is False and old.state == law.state
    assert pickle.loads(pickle.dumps(old)).parameters() == law.parameters()
    # relaxing the moments: a deformed rigid Kelvin spring is refused in rotation too
    scene = burgers_scene(pair, kelvin_young=np.inf)
    scene.bonds.kelvin_bend = [1e-4 * pair.t1]
    Burgers().check(scene.bonds)  # not read without relax_moments
    with pytest.raises(ValueError, match=r"bonds.kelvin_bend .*kelvin_young is inf.*bond 0"):
        Burgers(relax_moments=True).check(scene.bonds)
    # usable: a locked Kelvin spring (eta_K inf) holding a deformation, the SLS
    scene = burgers_scene(pair, kelvin_viscosity=np.inf)
    scene.bonds.kelvin_normal = [1e-7 * pair.n]
    law.check(scene.bonds)
    law.check(burgers_scene(pair, viscosity=np.inf).bonds)
    # unusable: a deformed rigid Kelvin spring, a rate that overflows
    scene = burgers_scene(pair, kelvin_young=np.inf)
    scene.bonds.kelvin_tangential = [1e-7 * pair.t1]
    with pytest.raises(ValueError, match=r"bonds.kelvin_tangential .*kelvin_young is inf.*bond 0"):
        law.check(scene.bonds)
    with pytest.raises(ValueError, match=r"bonds.kelvin_viscosity = 1e-300 on bond 0"):
        law.check(burgers_scene(pair, kelvin_viscosity=1e-300).bonds)
    # and the engine runs the check before step 0
    scene.pipeline = [BondKinematics(), BondForce(law), Leapfrog()]
    with pytest.raises(ValueError, match="kelvin_tangential"):
        scene.run(steps=1, dt=1e-6)
