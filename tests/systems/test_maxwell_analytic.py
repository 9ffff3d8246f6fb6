"""The Maxwell bond through the whole engine against closed forms (REFERENCE.md).

One bond between two spheres whose motion is prescribed (no inertia), so every
bond quantity has an exact answer:

1. axial ramp at constant velocity from rest (every relaxation update:
   explicit, exponential, trapezoidal; most tests below run all three),
2. step strain then hold (relaxation),
3. shear by a tangential offset, bending, torsion (moments do not relax unless
   ``relax_moments``),
4. objectivity: rigid translation / rotation give no increment, a pre-loaded
   pair spun rigidly through a full turn keeps every magnitude,
5. breakage by each criterion alone, on the first step its stress reaches the
   strength, transmitting nothing from then on.

Every test runs on two geometries: the axis-aligned pair of equal spheres, and
an oblique pair of unequal spheres with a gap, off the origin, whose tangent
directions are not coordinate axes either.

Step bookkeeping (engine/scene.py). The state at step k, time t_k = k dt, is
what the systems before the integrator see; its bond increments span the step
k-1 -> k and use the velocities that carried the particles over it (zero at
step 0, where ``last_dt`` is 0). So the state at step k has seen exactly k
increments, and a Recorder placed before the integrator samples it.

Prescribed motion. Particles with ``fixed_translation`` / ``fixed_rotation``
keep their velocities, so ``Leapfrog`` drifts them by v dt per step. Where the
velocity must change during the run (a step, then a hold) or the positions must
follow a circle exactly, a small driver System below replaces the integrator:
it writes the state of step k+1 (positions and the half-step velocities that
carry the particles there) at the end of step k.
"""

import math

import numpy as np
import pytest

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, every
from viscobond.systems import BondBreakage, BondForce, BondKinematics, Leapfrog, Recorder
from viscobond.systems.bond_laws import Maxwell
from viscobond.testing import RigidSpin, Schedule, rotation

YOUNG = 2.0e8          # Pa
ETA = 2.0e5            # Pa s: tau_n = eta / E = 1 ms
DT = 2.0e-5            # s: z_n = dt / tau_n = 0.02
RATIO = 0.6            # bond radius / smaller particle radius
STATE = ("force_normal", "force_tangential", "moment_normal", "moment_tangential")
EPS = np.finfo(float).eps


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rel(got, want):
    """Largest deviation relative to the largest magnitude of ``want``."""
    got, want = np.asarray(got), np.asarray(want)
    return float(np.max(np.abs(got - want)) / np.max(np.abs(want)))


# -- geometry ---------------------------------------------------------------------
class Pair:
    """Two bonded spheres and the closed-form constants of their bond.

    Everything here is computed from SPEC.md independently of the package:
    A = pi R_b^2, I = pi R_b^4 / 4, J = pi R_b^4 / 2, G = E / (2 (1 + nu)),
    L_init = d - sqrt(r1^2 - R_b^2) - sqrt(r2^2 - R_b^2),
    k_a = E A / L, k_s = G A / L, k_b = E I / L, k_tor = G J / L,
    tau_n = eta / E, tau_t = eta / G. ``n`` points from particle 0 (i) to 1 (j);
    ``t1``, ``t2`` complete a right-handed orthonormal frame.
    """

    def __init__(self, r1, r2, direction, tangent, gap, origin, poisson):
        self.r = np.array([r1, r2])
        self.n = unit(direction)
        t = np.asarray(tangent, dtype=float)
        self.t1 = unit(t - (t @ self.n) * self.n)
        self.t2 = np.cross(self.n, self.t1)
        self.d = r1 + r2 + gap
        self.x = np.array([origin, np.asarray(origin) + self.d * self.n], dtype=float)
        self.poisson = poisson
        self.Rb = RATIO * min(r1, r2)
        self.L = self.d - math.sqrt(r1**2 - self.Rb**2) - math.sqrt(r2**2 - self.Rb**2)
        self.A = math.pi * self.Rb**2
        self.I = math.pi * self.Rb**4 / 4
        self.J = math.pi * self.Rb**4 / 2
        self.G = YOUNG / (2 * (1 + poisson))
        self.k_a, self.k_s = YOUNG * self.A / self.L, self.G * self.A / self.L
        self.k_b, self.k_tor = YOUNG * self.I / self.L, self.G * self.J / self.L

    def taus(self, viscosity=ETA):
        return viscosity / YOUNG, viscosity / self.G

    def scene(self, viscosity=ETA, sigma_max=np.inf, tau_max=np.inf, velocity=0.0,
              angular_velocity=0.0):
        """A Scene with the pair; both particles prescribed (fixed flags set) with
        the given (2, 3) velocities and angular velocities (default at rest)."""
        p = Particles()
        p.add(position=self.x, radius=self.r, density=2500.0,
              prescribed_velocity=np.broadcast_to(velocity, (2, 3)),
              prescribed_angular_velocity=np.broadcast_to(angular_velocity, (2, 3)))
        b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=RATIO, young=YOUNG,
                             poisson=self.poisson, viscosity=viscosity, sigma_max=sigma_max,
                             tau_max=tau_max)
        # the package's L_init and R_b against the closed form (cancellation in
        # d - sqrt - sqrt costs ~ eps d / L)
        assert abs(b.length_init[0] - self.L) <= 1e-13 * self.L
        assert abs(b.radius[0] - self.Rb) <= 4 * EPS * self.Rb
        return Scene(p, b)


GEOMETRIES = {
    "aligned-equal": {"r1": 1.0e-3, "r2": 1.0e-3, "direction": (1, 0, 0),
                      "tangent": (0, 1, 0), "gap": 0.0, "origin": (0.0, 0.0, 0.0),
                      "poisson": 0.3},
    "oblique-unequal": {"r1": 0.8e-3, "r2": 1.3e-3, "direction": (0.3, -0.5, 0.8),
                        "tangent": (0.6, 0.2, 0.77), "gap": 4e-5, "origin": (2e-4, -1e-4, 3e-4),
                        "poisson": 0.22},
}


@pytest.fixture(params=list(GEOMETRIES))
def pair(request):
    return Pair(**GEOMETRIES[request.param])


# -- closed forms of the relaxation updates --------------------------------------------
#: Maxwell's relaxation updates: F <- a F + g k dd per step, z = dt / tau.
RELAXATIONS = ["explicit", "exponential", "trapezoidal"]


def log_decay(z, relaxation):
    """log a, without cancellation: explicit log(1 - z), exponential -z,
    trapezoidal log((1 - z / 2) / (1 + z / 2)) = -z - z^3 / 12 - ..."""
    if relaxation == "explicit":
        return math.log1p(-z)
    if relaxation == "exponential":
        return -z
    return math.log1p(-z / 2) - math.log1p(z / 2)


def decay(z, k, relaxation):
    """a^k: the factor a stored force keeps after k steps."""
    return np.exp(np.asarray(k, dtype=float) * log_decay(z, relaxation))


def gain(z, relaxation):
    """g: the factor on the elastic increment k dd of one step: 1 (explicit),
    (1 - e^-z) / z (exponential), 1 / (1 + z / 2) (trapezoidal)."""
    if relaxation == "explicit":
        return 1.0
    if relaxation == "exponential":
        return -math.expm1(-z) / z
    return 1.0 / (1.0 + z / 2)


def ramp(z, k, relaxation):
    """1 - a^k, written without cancellation: F_k / (k v tau) of a ramp from rest.

    F_k = a F_{k-1} + g k v dt from F_0 = 0 is the geometric sum
    g k v dt (1 - a^k) / (1 - a), and in every mode g dt / (1 - a) = tau:
    explicit (1 - a = z, g = 1), exponential (1 - a = 1 - e^-z = z g), and
    trapezoidal (1 - a = z / (1 + z / 2) = z g). So F_k = k v tau (1 - a^k):
    for the exponential update the continuous Maxwell answer at t = k dt.
    """
    return -np.expm1(np.asarray(k, dtype=float) * log_decay(z, relaxation))


# -- drivers: prescribed motion without inertia -------------------------------------
def step_then_hold(v, w=None):
    """Motion (v, w) over the first step only (0 -> 1), at rest afterwards."""
    rest = np.zeros((2, 3))
    w = rest if w is None else w
    return Schedule(lambda k: (v, w) if k == 0 else (rest, rest))


def record(*columns):
    return Recorder(every(1), *columns)


def normal_component(ds):
    """F_n . n per sample, with n the bond's current normal column."""
    return np.einsum("ki,ki->k", ds.force_normal.values[:, 0], ds.normal.values[:, 0])


# -- 1. axial ramp --------------------------------------------------------------------
@pytest.mark.parametrize("relaxation", RELAXATIONS)
def test_axial_ramp_from_rest(pair, relaxation):
    """Particle i clamped, particle j pulled along n at constant v through the
    engine's own prescribed motion (Leapfrog on fixed particles). The state of
    step k has seen k increments v dt, so F_k = k_a v tau [1 - a^k] (the linear
    recurrence F_k = a F_{k-1} + g k_a v dt summed, :func:`ramp`): for the
    explicit update the exact discrete sequence with a = 1 - z, for the
    trapezoidal one with a = (1 - z / 2) / (1 + z / 2), for the exponential
    one the continuous Maxwell answer k_a v tau (1 - e^{-t_k/tau}).
    Stretching pulls particle i towards j: F_n along +n, -F_n on j."""
    v, steps = 2e-3, 250
    tau, _ = pair.taus()
    z = DT / tau
    scene = pair.scene(velocity=[[0, 0, 0], v * pair.n])
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(relaxation=relaxation)),
                      record(*STATE, "normal", "length", "force"),
                      Leapfrog()]
    ds = scene.run(steps=steps + 1, dt=DT)

    k = ds.step.values
    assert np.array_equal(k, np.arange(steps + 1))
    assert np.array_equal(ds.time.values, k * DT)  # the clock computes t0 + k dt
    t = ds.time.values
    want = pair.k_a * v * tau * ramp(z, k, relaxation)
    if relaxation == "exponential":  # the continuous answer, written the other way
        np.testing.assert_allclose(want, pair.k_a * v * tau * (1 - np.exp(-t / tau)),
                                   rtol=1e-13)
    F = normal_component(ds)
    assert F[0] == 0.0
    err = np.max(np.abs(F[1:] / want[1:] - 1))
    print(f"axial ramp {relaxation}: max rel err {err:.2e}")
    assert err <= 1e-12
    # F_n along +n (no sideways part), no shear, no moments
    Fn = ds.force_normal.values[:, 0]
    assert np.max(np.abs(Fn - F[:, None] * pair.n)) <= 1e-12 * F.max()
    assert np.max(np.abs(ds.force_tangential.values)) <= 1e-12 * F.max()
    assert not np.any(ds.moment_normal.values) and not np.any(ds.moment_tangential.values)
    # loads: +F_n on i, -F_n on j (SPEC.md, "Forces and moments applied")
    F_i = Fn + ds.force_tangential.values[:, 0]
    np.testing.assert_allclose(ds.force.values[:, 0], F_i, rtol=0, atol=1e-15 * F.max())
    np.testing.assert_allclose(ds.force.values[:, 1], -F_i, rtol=0, atol=1e-15 * F.max())
    assert np.min(ds.force.values[1:, 0] @ pair.n) > 0  # i is pulled towards j
    # bond length: L_init + v t_k (position round-off ~ steps eps |x| << 1e-12 L)
    L = ds.length.values[:, 0]
    assert np.max(np.abs(L - (pair.L + v * t))) <= 1e-12 * pair.L
    # the two updates really differ here (so the 1e-12 above discriminates):
    # the explicit one runs ahead of the continuous answer, by at most about F_inf z / (2e)
    # ((1 - z)^k = e^{-kz} (1 - k z^2 / 2 + ...), largest at kz = 1)
    # The trapezoidal one runs ahead too, at second order: log a = -z - z^3 / 12 - ...,
    # so a^k = e^{-kz} (1 - k z^3 / 12 + ...), largest gap z^2 / (12 e) at kz = 1.
    gap = np.max(np.abs(F - pair.k_a * v * tau * -np.expm1(-t / tau))) / (pair.k_a * v * tau)
    predicted = {"explicit": z / (2 * math.e), "trapezoidal": z**2 / (12 * math.e)}
    if relaxation in predicted:
        print(f"  {relaxation} - continuous: {gap:.4e}, predicted {predicted[relaxation]:.4e}")
        assert abs(gap - predicted[relaxation]) <= 0.05 * predicted[relaxation]
    # after run(steps=m) the tables hold the bond state of step m - 1 (the last
    # one evaluated) but the positions of step m (the integrator moved on)
    assert np.array_equal(scene.bonds.force_normal, ds.force_normal.values[-1])
    assert scene.step == steps + 1
    assert np.allclose(scene.particles.position[1], pair.x[1] + v * (steps + 1) * DT * pair.n,
                       rtol=0, atol=1e-15)


# -- 2. step strain, hold -------------------------------------------------------------
@pytest.mark.parametrize("relaxation", RELAXATIONS)
def test_step_strain_then_hold(pair, relaxation):
    """j is displaced by x0 along n over the first step, then held. The engine
    sees the displacement as velocity x0/dt over that step, so the force at
    step 1 is F0 = k_a x0 g (g = 1 explicit, (1 - e^-z)/z exponential, the
    exact Maxwell response to a ramp over one step, 1 / (1 + z / 2)
    trapezoidal). Then F_k = F0 a^(k-1): exponential F0 exp(-(t_k - t_1)/tau),
    explicit F0 (1 - z)^(k-1), trapezoidal F0 ((1 - z / 2) / (1 + z / 2))^(k-1)."""
    x0, steps = 1e-6, 250
    tau, _ = pair.taus()
    z = DT / tau
    scene = pair.scene()
    v = np.array([[0, 0, 0], x0 / DT * pair.n])
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(relaxation=relaxation)),
                      record(*STATE, "normal", "length"), step_then_hold(v)]
    ds = scene.run(steps=steps + 1, dt=DT)
    k, t = ds.step.values, ds.time.values
    F = normal_component(ds)
    F0 = pair.k_a * x0 * gain(z, relaxation)
    assert F[0] == 0.0
    assert abs(F[1] / F0 - 1) <= 1e-12
    if relaxation == "exponential":
        want = F0 * np.exp(-(t[1:] - t[1]) / tau)
    elif relaxation == "explicit":
        want = F0 * (1 - z) ** (k[1:] - 1.0)
    else:
        want = F0 * ((1 - z / 2) / (1 + z / 2)) ** (k[1:] - 1.0)
    err = np.max(np.abs(F[1:] / want - 1))
    print(f"step strain {relaxation}: max rel err {err:.2e}")
    assert err <= 1e-12
    L = ds.length.values[:, 0]
    assert abs(L[0] - pair.L) <= 1e-13 * pair.L
    assert np.max(np.abs(L[1:] - (pair.L + x0))) <= 1e-12 * pair.L
    # explicit vs continuous: relative error about -t h / (2 tau^2) (REFERENCE.md)
    if relaxation == "explicit":
        s = t[1:] - t[1]
        cont = F0 * np.exp(-s / tau)
        pred = -s[-1] * DT / (2 * tau**2)
        assert abs((F[-1] / cont[-1] - 1) / pred - 1) < 0.1


# -- 3. shear, bending, torsion -------------------------------------------------------
@pytest.mark.parametrize("relaxation", RELAXATIONS)
def test_shear_offset_then_relax(pair, relaxation):
    """j is offset by delta along the tangent t1 over the first step, rotations
    held at zero, then held. |F_t| = k_s delta g_t, along +t1 on particle i
    (it resists the relative motion of j), then decays with tau_t = eta / G.

    Geometry: the offset turns the normal by alpha = atan(delta/d). The motion
    is split in the mid-step geometry (normal turned by alpha / 2), so the
    tangential part of the increment is delta cos(alpha / 2) and its normal
    part delta sin(alpha / 2) = D - d to O(delta^4): the true stretch to the
    new centre distance D. With delta = 1e-7 d, 1 - cos(alpha / 2) ~ 1e-15,
    far below the 1e-12 tolerance kept on |F_t|. The normal force
    k_a (D - d) g_n ~ 1e-7 k_a delta rests on the position's resolution of
    delta (eps |x| / delta ~ 2e-9), hence 1e-7."""
    steps = 250
    tau_n, tau_t = pair.taus()
    zn, zt = DT / tau_n, DT / tau_t
    delta = 1e-7 * pair.d
    scene = pair.scene()
    v = np.array([[0, 0, 0], delta / DT * pair.t1])
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(relaxation=relaxation)),
                      record(*STATE, "normal"), step_then_hold(v)]
    ds = scene.run(steps=steps + 1, dt=DT)
    k = ds.step.values
    Ft = ds.force_tangential.values[:, 0]
    assert not np.any(Ft[0])
    F0 = pair.k_s * delta * gain(zt, relaxation)
    mag = np.linalg.norm(Ft[1])
    err0 = abs(mag / F0 - 1)
    assert err0 <= 1e-12
    assert Ft[1] @ pair.t1 / mag >= 1 - 1e-12  # along +t1
    want = Ft[1] * decay(zt, k[1:] - 1, relaxation)[:, None]
    err = rel(Ft[1:], want)
    print(f"shear {relaxation}: |F_t| rel err {err0:.2e}, relaxation rel err {err:.2e}")
    assert err <= 1e-12
    # the normal force from the turned normal, and its relaxation with tau_n
    D = math.hypot(pair.d, delta)
    Fn = normal_component(ds)
    stretch = delta**2 / (D + pair.d)  # D - d without cancellation
    assert abs(Fn[1] / (pair.k_a * stretch * gain(zn, relaxation)) - 1) <= 1e-7
    assert np.max(np.abs(Fn[1:] / (Fn[1] * decay(zn, k[1:] - 1, relaxation)) - 1)) <= 1e-12
    assert not np.any(ds.moment_normal.values) and not np.any(ds.moment_tangential.values)


@pytest.mark.parametrize("relax_moments", [False, True])
@pytest.mark.parametrize("relaxation", RELAXATIONS)
def test_moments_hold_while_forces_relax(pair, relaxation, relax_moments):
    """In one step: stretch x0 along n, bend by theta_b about t2 and twist by
    theta_n about n, the rotations as opposite spins of the two spheres
    (w_i = -w_j, so the bond midpoint does not move and the frame does not
    spin). Then hold. Expected (SPEC.md, moments restoring on particle i,
    w_rel = w_i - w_j): M_t = -k_b theta_b t2, M_n = -k_tor theta_n n, constant
    while F_n relaxes; with relax_moments, M_t relaxes with tau_n and M_n with
    tau_t (the increment then weighted by g like the forces)."""
    x0, theta_b, theta_n, steps = 1e-6, 2e-3, 3e-3, 250
    tau_n, tau_t = pair.taus()
    zn, zt = DT / tau_n, DT / tau_t
    scene = pair.scene()
    v = np.array([[0, 0, 0], x0 / DT * pair.n])
    wi = (theta_b * pair.t2 + theta_n * pair.n) / (2 * DT)
    scene.pipeline = [BondKinematics(),
                      BondForce(Maxwell(relaxation=relaxation, relax_moments=relax_moments)),
                      record(*STATE, "normal"), step_then_hold(v, np.array([wi, -wi]))]
    ds = scene.run(steps=steps + 1, dt=DT)
    k = ds.step.values[1:]
    Mt, Mn = ds.moment_tangential.values[:, 0], ds.moment_normal.values[:, 0]
    assert not np.any(Mt[0]) and not np.any(Mn[0])
    if relax_moments:
        Mt1 = -pair.k_b * theta_b * gain(zn, relaxation) * pair.t2
        Mn1 = -pair.k_tor * theta_n * gain(zt, relaxation) * pair.n
        at, an = decay(zn, k - 1, relaxation), decay(zt, k - 1, relaxation)
    else:
        Mt1, Mn1 = -pair.k_b * theta_b * pair.t2, -pair.k_tor * theta_n * pair.n
        at = an = np.ones(len(k))
    errs = (rel(Mt[1], Mt1), rel(Mn[1], Mn1),
            rel(Mt[1:], Mt1 * at[:, None]), rel(Mn[1:], Mn1 * an[:, None]))
    print(f"moments {relaxation} relax_moments={relax_moments}: "
          + ", ".join(f"{e:.2e}" for e in errs))
    assert max(errs) <= 1e-12
    # meanwhile the force relaxes
    Fn = normal_component(ds)
    want = pair.k_a * x0 * gain(zn, relaxation) * decay(zn, k - 1, relaxation)
    assert np.max(np.abs(Fn[1:] / want - 1)) <= 1e-12
    assert Fn[-1] < 0.01 * Fn[1]  # it really did relax (5 tau_n)
    assert np.max(np.abs(ds.force_tangential.values)) <= 1e-12 * Fn[1]


# -- 4. objectivity -------------------------------------------------------------------
@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_rigid_motion_gives_no_increment(pair, motion):
    """One kinematics evaluation (step 1, last_dt = dt) with a rigid velocity
    field v = V + w x (x - c), w_i = w_j = w: v_rel = w x r_c - (2 w) x r_c / 2 = 0
    and w_rel = 0, so all four increments vanish to round-off (the velocities'
    own rounding, eps |v| dt). The half-step velocity is the chord of the
    step: the particles start at the rigid motion's position half a step
    before x, c + R(-w dt / 2)(x - c) - V dt / 2, and drift (prescribed) with
    the chord velocity to the one half a step after. Control: the same spins
    without the matching translation (v_j - v_i = 0) must give
    dd_t = -(2 tan(a / 2) / a) (w x r_c) dt, a = |w| dt (SPEC's lever with the
    mean rotation in Cayley form, exact for finite rigid rotations)."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        V = rng.normal(0, 0.3, 3)
        w = rng.normal(0, 200.0, 3) if motion == "rotation" else np.zeros(3)
        c = rng.normal(0, 2e-3, 3)
        a = np.linalg.norm(w) * DT / 2
        R = rotation(unit(w), a) if a else np.eye(3)
        before, after = (pair.x - c) @ R + c - V * DT / 2, (pair.x - c) @ R.T + c + V * DT / 2
        vel = (after - before) / DT
        scene = pair.scene(velocity=vel, angular_velocity=np.array([w, w]))
        scene.particles.position = before
        scene.pipeline = [BondKinematics(), Leapfrog()]
        scene.run(steps=2, dt=DT)  # step 1 (last_dt = dt) sees x + v dt / 2
        b = scene.bonds
        # the chord velocities are differences of positions: they carry the
        # positions' rounding, eps |x|, besides their own, eps |v| dt
        scale = ((np.linalg.norm(V) + np.linalg.norm(w) * np.abs(pair.x - c).max() * 2) * DT
                 + np.abs(before).max())
        for name in ("increment_normal", "increment_tangential"):
            assert np.abs(getattr(b, name)).max() <= 16 * EPS * scale, name
        assert not np.any(b.increment_twist) and not np.any(b.increment_bend)
        # control: spins alone roll the bond ends against each other
        if motion == "rotation":
            scene = pair.scene(velocity=V, angular_velocity=np.array([w, w]))
            scene.pipeline = [BondKinematics()]
            scene.run(steps=2, dt=DT)
            rc = pair.x[1] - pair.x[0]
            a = np.linalg.norm(w) * DT  # the mean rotation of the step, in Cayley form
            want = -2 * np.tan(a / 2) / a * np.cross(w, rc) * DT
            b = scene.bonds
            got = b.increment_normal[0] + b.increment_tangential[0]
            assert rel(got, want) <= 1e-12
            assert abs(b.increment_normal[0] @ pair.n) <= 1e-12 * np.abs(want).max()


@pytest.mark.parametrize("viscosity", [np.inf, 7 * ETA], ids=["elastic", "viscous"])
@pytest.mark.parametrize("relaxation", RELAXATIONS)
def test_preloaded_pair_spun_rigidly_through_a_full_turn(pair, relaxation, viscosity):
    """A pre-loaded pair (F_n, F_t, M_n, M_t all non-zero) translated and spun
    rigidly through one full turn about an oblique axis through a point off the
    pair, the positions on the exact circle every step (RigidSpin). The
    increments are round-off, so every magnitude is kept (elastic) or follows
    pure relaxation a^k (viscous, over about 2 tau_n: objectivity of the
    relaxation too), to 1e-10. F_n and M_n stay along the current n with their
    signs, F_t and M_t normal to it.

    After the turn every vector is back where it started, to round-off: T is
    the spheres' mean rotation corrected onto the new normal, which for a
    rigid motion is the rigid rotation itself. (SPEC.md's literal T, a spin
    about n by n . w dt = theta cos(beta) after the minimal turn
    n_prev -> n, would leave the tangential vectors lagging by
    N theta^3 |cos(beta)| sin(beta)^2 / 12 after N steps, theta = |w| dt and
    beta the angle between the spin axis and n: about 1.4e-5 here; the test
    asserts far less.)"""
    steps = 720
    rate = 2 * math.pi / (steps * DT)
    theta = rate * DT
    axis = unit((0.4, 0.7, -0.59))
    scene = pair.scene(viscosity=viscosity)
    b = scene.bonds
    F0 = {"force_normal": 0.5 * pair.n,
          "force_tangential": 0.2 * unit(0.6 * pair.t1 - 0.8 * pair.t2),
          "moment_normal": -1e-4 * pair.n,
          "moment_tangential": 2e-4 * unit(0.3 * pair.t1 + pair.t2)}
    for name, value in F0.items():
        setattr(b, name, value[None])
    spin = RigidSpin(pair.x, centre=(1e-3, -2e-3, 0.5e-3), axis=axis, rate=rate,
                     drift=(0.01, 0.0, -0.02))
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(relaxation=relaxation)),
                      record(*STATE, "normal", "position", "increment_normal",
                             "increment_tangential", "increment_twist", "increment_bend"),
                      spin]
    ds = scene.run(steps=steps + 1, dt=DT)
    t = ds.time.values
    # the driver did what it says: exact circle, increments round-off
    assert np.abs(ds.position.values[-1] - (pair.x + spin.drift * t[-1])).max() <= 1e-15
    for name in ("increment_normal", "increment_tangential"):
        assert np.abs(ds[name].values).max() <= 1e-19  # eps |v| dt ~ 4e-21 m
    assert not np.any(ds.increment_twist.values) and not np.any(ds.increment_bend.values)

    tau_n, tau_t = pair.taus(viscosity)
    k = ds.step.values
    a = {"force_normal": decay(DT / tau_n, k, relaxation),
         "force_tangential": decay(DT / tau_t, k, relaxation),
         "moment_normal": np.ones(len(k)), "moment_tangential": np.ones(len(k))}
    n = ds.normal.values[:, 0]
    cb = axis @ pair.n
    lag = steps * theta**3 * abs(cb) * (1 - cb**2) / 12
    errs, turns = {}, {}
    for name, value in F0.items():
        vec = ds[name].values[:, 0]
        mag = np.linalg.norm(vec, axis=1)
        want = np.linalg.norm(value) * a[name]
        errs[name] = np.max(np.abs(mag / want - 1))
        along = np.einsum("ki,ki->k", vec, n)
        turns[name] = np.linalg.norm(vec[-1] / mag[-1] - value / np.linalg.norm(value))
        if name in ("force_normal", "moment_normal"):
            assert np.max(np.abs(np.abs(along) / mag - 1)) <= 1e-12, name
            assert np.all(np.sign(along) == np.sign(value @ pair.n)), name
            assert turns[name] <= 1e-12, name
        else:
            assert np.max(np.abs(along) / mag) <= 1e-12, name
            assert turns[name] <= 1e-3 * lag, name
    print(f"rigid spin {relaxation} eta={viscosity}: magnitudes "
          + ", ".join(f"{k} {v:.2e}" for k, v in errs.items())
          + "; direction after the turn " + ", ".join(f"{v:.3e}" for v in turns.values())
          + f" (predicted twist lag {lag:.3e})")
    assert max(errs.values()) <= 1e-10
    if viscosity < np.inf:  # the viscous pair really relaxed
        assert np.linalg.norm(ds.force_normal.values[-1]) < 0.2 * 0.5


# -- 5. breakage ------------------------------------------------------------------------
def breaking_setup(pair, mode, relaxation, steps):
    """Prescribed velocities ramping one mode alone at constant rate, the
    closed-form stress of that criterion per step, and which strength it uses.

    tension: j along n at v; sigma_k = k_a v tau_n (1 - a_n^k) / A
    bending: opposite spins +-w/2 about t2; sigma_k = k_b w k dt R_b / I
    shear:   j along t1 at v, rotations held; tau_k = k_s v tau_t (1 - a_t^k) / A,
             up to the turning of the normal, relative O(alpha^2) with
             alpha = v t / d <= 1e-5 here (1e-10, far below the step-to-step change)
    torsion: opposite spins +-w/2 about n; tau_k = k_tor w k dt R_b / J
    """
    tau_n, tau_t = pair.taus()
    k = np.arange(steps + 1)
    vel, ang = np.zeros((2, 3)), np.zeros((2, 3))
    if mode == "tension":
        v = 2e-3
        vel[1] = v * pair.n
        stress = pair.k_a * v * tau_n * ramp(DT / tau_n, k, relaxation) / pair.A
    elif mode == "shear":
        v = 1e-5 * pair.d / (steps * DT)
        vel[1] = v * pair.t1
        stress = pair.k_s * v * tau_t * ramp(DT / tau_t, k, relaxation) / pair.A
    elif mode == "bending":
        w = 5.0
        ang[0], ang[1] = w / 2 * pair.t2, -w / 2 * pair.t2
        stress = pair.k_b * w * k * DT * pair.Rb / pair.I
    else:
        w = 5.0
        ang[0], ang[1] = w / 2 * pair.n, -w / 2 * pair.n
        stress = pair.k_tor * w * k * DT * pair.Rb / pair.J
    criterion = "sigma_max" if mode in ("tension", "bending") else "tau_max"
    return vel, ang, stress, criterion


def spec_stresses(ds, pair):
    """sigma and tau of SPEC.md from recorded states (numpy, per sample)."""
    Fn, Ft, Mn, Mt = (ds[name].values[:, 0] for name in STATE)
    n = ds.normal.values[:, 0]
    norm = lambda a: np.linalg.norm(a, axis=1)
    sigma = np.einsum("ki,ki->k", Fn, n) / pair.A + norm(Mt) * pair.Rb / pair.I
    tau = norm(Ft) / pair.A + norm(Mn) * pair.Rb / pair.J
    return sigma, tau


def spec_loads(ds, pair, s):
    """Force and torque on (i, j) that the bond state of sample s would apply."""
    Fn, Ft, Mn, Mt = (ds[name].values[s, 0] for name in STATE)
    x = ds.position.values[s]
    lever = np.cross((x[1] - x[0]) / 2, Ft)
    force = np.array([Fn + Ft, -(Fn + Ft)])
    torque = np.array([Mn + Mt + lever, -(Mn + Mt) + lever])
    return force, torque


@pytest.mark.parametrize("relaxation", ["explicit", "exponential"])
@pytest.mark.parametrize("mode", ["tension", "bending", "shear", "torsion"])
def test_breaks_on_the_first_step_the_stress_reaches_the_strength(pair, mode, relaxation):
    """Ramp one mode alone with a finite strength in its criterion only; the
    expected breaking step K is the first whose closed-form stress reaches the
    strength (60.37 % of the stress at the end of the run, checked to be clear of
    the neighbouring steps so round-off cannot move it). Then: intact until
    K - 1, broken from K on, broken_time = t_K, the state frozen at its step-K
    value (the one that broke it), and the particles get no bond load from step
    K on, read by a Recorder placed after BondBreakage (the loads the bond
    applied at K are taken back in the same step)."""
    steps = 120
    vel, ang, stress, criterion = breaking_setup(pair, mode, relaxation, steps)
    strength = 0.6037 * stress[-1]
    K = int(np.argmax(stress >= strength))
    assert 10 < K < steps - 10
    assert stress[K] - strength > 1e-6 * strength and strength - stress[K - 1] > 1e-6 * strength
    scene = pair.scene(velocity=vel, angular_velocity=ang, **{criterion: strength})
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(relaxation=relaxation)),
                      BondBreakage(),
                      record(*STATE, "normal", "position", "force", "torque", "intact",
                             "broken_time"),
                      Leapfrog()]
    ds = scene.run(steps=steps + 1, dt=DT)

    intact = ds.intact.values[:, 0]
    assert intact[:K].all() and not intact[K:].any()
    assert ds.broken_time.values[0] == ds.time.values[K] == K * DT
    # the recorded stress of the criterion follows the closed form up to K
    sigma, tau = spec_stresses(ds, pair)
    got, other = (sigma, tau) if criterion == "sigma_max" else (tau, sigma)
    tol = 1e-10 if mode == "shear" else 1e-12  # shear: the O(alpha^2) above, alpha <= 1e-5
    err = np.max(np.abs(got[1:K + 1] / stress[1:K + 1] - 1))
    print(f"breakage {mode} {relaxation}: K={K}, stress rel err {err:.2e}")
    assert err <= tol
    # the other criterion stays idle: exactly (round-off) but for shear, where the
    # turning normal gives F_n ~ k_a v t alpha / 2 against F_t ~ k_s v t, a ratio
    # below (E / G) alpha_max
    alpha = 1e-5 if mode == "shear" else 1e-12
    assert np.max(np.abs(other)) <= YOUNG / pair.G * alpha * stress.max()
    # frozen: every later state is the state of step K, bit for bit
    for name in STATE:
        vals = ds[name].values[:, 0]
        assert np.array_equal(vals[K:], np.broadcast_to(vals[K], vals[K:].shape)), name
    # loads: the SPEC load of the intact bond just before, none from K on
    force, torque = spec_loads(ds, pair, K - 1)
    scale_f, scale_t = np.abs(force).max(), np.abs(torque).max()
    np.testing.assert_allclose(ds.force.values[K - 1], force, rtol=0, atol=1e-12 * scale_f)
    np.testing.assert_allclose(ds.torque.values[K - 1], torque, rtol=0, atol=1e-12 * scale_t)
    would_f, would_t = spec_loads(ds, pair, K)  # what the breaking state would apply
    assert max(np.abs(would_f).max(), np.abs(would_t).max() / pair.d) > 0
    assert np.abs(ds.force.values[K:]).max() <= 1e-14 * np.abs(would_f).max()
    assert np.abs(ds.torque.values[K:]).max() <= 1e-14 * np.abs(would_t).max()


def test_a_stress_exactly_at_the_strength_breaks():
    """SPEC.md: sigma >= sigma_max breaks. A bond pre-loaded in tension along x
    (n = (1, 0, 0) exactly, held at rest, elastic) has sigma = F / A with
    A = pi R_b^2, evaluated here in the same IEEE double operations; a strength
    equal to it breaks the bond at step 0, the next double above does not
    (ever, the state being constant)."""
    pair = Pair(**GEOMETRIES["aligned-equal"])
    F = 0.3
    rb = pair.scene().bonds.radius[0]
    sigma = F / (math.pi * rb * rb)
    for strength, breaks in ((sigma, True), (np.nextafter(sigma, np.inf), False)):
        scene = pair.scene(viscosity=np.inf, sigma_max=strength)
        scene.bonds.force_normal = [[F, 0.0, 0.0]]
        scene.pipeline = [BondKinematics(), BondForce(Maxwell()), BondBreakage(),
                          record("intact", "force_normal"), Leapfrog()]
        ds = scene.run(steps=5, dt=DT)
        assert np.array_equal(ds.force_normal.values[:, 0, 0], np.full(5, F))
        assert not ds.intact.values.any() if breaks else ds.intact.values.all()
        assert scene.bonds.broken_time[0] == 0.0 if breaks else np.isnan(
            scene.bonds.broken_time[0])
