"""Property-based tests (hypothesis) of the bond systems over random valid scenes.

A scene strategy draws small bonded scenes across decades: 2-8 spheres of
radius 1e-6 ... 1 m, bonded by ``Bonds.from_gap`` on a jittered lattice or
as random pairs (``length="centre"``) among random positions, off the origin
by up to 10 radii; Young moduli 1e3 ... 1e12 Pa (and a factor 10 either way
per bond), Poisson ratios in (-0.9, 0.49), bond radius ratios 0.1 ... 1,
relaxation times tau / dt 0.1 ... 1e3 (a factor 3 either way per bond) or
inf, random velocities (1e-4 ... 10 m/s) and spins, and a random pre-load
of every state vector of the law (strain 1e-6 ... 1e-3, in the bond frame),
all within the small-strain model (the run guard refuses a bond strained
beyond 1). Every bond law in each of its options runs, Maxwell through the
fused pass and through the separate systems.

The protocol: one drift step ([Leapfrog()], no loads), so that the bond
kinematics of the next step see motion, then one step of the bond systems
alone ([BondKinematics(), BondForce(law)], plus BondBreakage with strengths
about the pre-load's stresses, so that some bonds break), which leaves the
step's loads in particles.force and particles.torque.

1. Momentum balance: the loads sum to zero force and to zero torque about
   the origin, x x F included, within round-off of the load scale.
2. Objectivity: the whole scene turned rigidly by a random rotation R
   (positions, velocities, spins, bond normals and every state vector)
   gives R times the loads and the bond states of the unturned scene,
   within round-off of the scale (see ``objectivity_tolerance``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, every
from viscobond.systems import BondBreakage, BondForce, BondKinematics, Leapfrog
from viscobond.systems.bond_laws import Burgers, Elastic, KelvinVoigt, Maxwell

EPS = np.finfo(float).eps
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

#: every law in each of its options (built fresh for every example)
LAWS = {
    "Maxwell-explicit": lambda: Maxwell("explicit"),
    "Maxwell-exponential": lambda: Maxwell("exponential"),
    "Maxwell-trapezoidal": lambda: Maxwell("trapezoidal"),
    "Maxwell-relax-moments": lambda: Maxwell("exponential", relax_moments=True),
    "Maxwell-explicit-relax-moments": lambda: Maxwell("explicit", relax_moments=True),
    "Burgers-explicit": lambda: Burgers("explicit"),
    "Burgers-exponential": lambda: Burgers("exponential"),
    "Elastic": Elastic,
    "KelvinVoigt": KelvinVoigt,
}
#: the bond's vector state columns: along the normal, across it
ALONG = ("force_normal", "moment_normal", "kelvin_normal")
ACROSS = ("force_tangential", "moment_tangential", "spring_tangential", "kelvin_tangential")


@dataclass(frozen=True)
class Spec:
    """What a scene is drawn from (the arrays come from ``seed``)."""

    seed: int
    n: int
    lattice: bool
    radius: float
    young: float
    density: float
    speed: float
    spin: float       # |w| r / |v|
    tau_ratio: float  # tau / dt (inf: elastic)
    strain: float     # of the pre-load
    offset: float     # distance of the scene from the origin [radii]
    law: str
    fused: bool


decade = lambda lo, hi: st.floats(lo, hi).map(lambda e: 10.0 ** e)
specs = st.builds(
    Spec, seed=st.integers(0, 2**32 - 1), n=st.integers(2, 8), lattice=st.booleans(),
    radius=decade(-6, 0), young=decade(3, 12), density=decade(2, 4), speed=decade(-4, 1),
    spin=decade(-2, 1), tau_ratio=st.one_of(st.just(np.inf), decade(-1, 3)),
    strain=decade(-6, -3), offset=st.floats(0, 10), law=st.sampled_from(sorted(LAWS)),
    fused=st.booleans())


def positions(spec, rng):
    """(x, radii, pairs or None): a connected set of sites of a jittered
    lattice (spacing 2.1 r, bonded by from_gap), or random positions at
    least 0.6 r apart with random pairs among them."""
    r = spec.radius
    if spec.lattice:
        sites = [np.zeros(3, int)]
        while len(sites) < spec.n:  # grow a connected cluster
            step = np.zeros(3, int)
            step[rng.integers(3)] = rng.choice([-1, 1])
            new = sites[rng.integers(len(sites))] + step
            if not any((new == s).all() for s in sites):
                sites.append(new)
        x = 2.1 * r * np.array(sites, float) + rng.uniform(-0.03, 0.03, (spec.n, 3)) * r
        return x, r * rng.uniform(0.7, 0.9, spec.n), None
    size = 3 * r * spec.n ** (1 / 3)
    x = [rng.uniform(0, size, 3)]
    while len(x) < spec.n:
        y = rng.uniform(0, size, 3)
        if min(np.linalg.norm(y - z) for z in x) > 0.6 * r:
            x.append(y)
    every_pair = [(a, b) for a in range(spec.n) for b in range(a + 1, spec.n)]
    keep = rng.random(len(every_pair)) < 0.5
    keep[rng.integers(len(every_pair))] = True
    return np.array(x), r * rng.uniform(0.5, 1.0, spec.n), np.array(every_pair)[keep]


def build(spec):
    """The scene of ``spec`` and its time step."""
    rng = np.random.default_rng(spec.seed)
    x, radii, pairs = positions(spec, rng)
    x = x - x.mean(axis=0) + spec.offset * spec.radius * unit(rng.normal(size=3))
    r = spec.radius
    dt = 1e-4 * r / spec.speed  # strains of the step ~1e-4 / (L_init / r)
    p = Particles()
    p.add(position=x, radius=radii, density=spec.density,
          velocity=rng.normal(0, spec.speed, (spec.n, 3)),
          angular_velocity=rng.normal(0, spec.spin * spec.speed / r, (spec.n, 3)))
    ratio = rng.uniform(0.1, 1.0)
    if pairs is None:  # surface lengths (the default): the lattice's spheres barely touch
        b = Bonds.from_gap(p, 0.75 * r, radius_ratio=ratio, young=spec.young, poisson=0.2)
    else:
        ratio = rng.uniform(0.1, 1.0, len(pairs))
        b = Bonds.from_pairs(p, pairs, radius_ratio=ratio, young=spec.young, poisson=0.2,
                             length="centre")
    spread = lambda: 10.0 ** rng.uniform(-1, 1, len(b))
    b.young = spec.young * spread()
    b.poisson = rng.uniform(-0.9, 0.49, len(b))
    b.viscosity = spec.tau_ratio * dt * 10.0 ** rng.uniform(-0.5, 0.5, len(b)) * b.young
    if spec.law == "KelvinVoigt" and np.isinf(spec.tau_ratio):
        b.viscosity = dt * b.young  # its dashpot must be finite
    if spec.law.startswith("Burgers"):
        b.kelvin_young = b.young * 10.0 ** rng.uniform(-0.5, 0.5, len(b))
        b.kelvin_viscosity = b.kelvin_young * dt * 10.0 ** rng.uniform(-1, 3, len(b))
    preload(b, spec, rng)
    return Scene(p, b), dt


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def preload(b, spec, rng):
    """Random state vectors in the bond frame: along n (``ALONG``) or across
    it (``ACROSS``), of the size a strain ``spec.strain`` gives."""
    n = b.normal
    area = np.pi * b.radius**2
    size = {"force": b.young * area, "spring": b.young * area,
            "moment": b.young * area * b.radius, "kelvin": b.length_init}
    for name in (*ALONG, *ACROSS):
        if f"bonds.{name}" not in LAWS[spec.law]().state:
            continue
        v = rng.normal(size=(len(b), 3))
        along = n * np.sum(v * n, axis=1, keepdims=True)
        v = (along if name in ALONG else v - along) * (spec.strain * size[name.split("_")[0]])[
            :, None]
        setattr(b, name, v)


def step(scene, spec, dt, breakage=False):
    """A drift step, then one step of the bond systems alone (their loads
    are then in particles.force and particles.torque)."""
    scene.pipeline = [Leapfrog()]
    scene.run(steps=1, dt=dt, insist=True)
    law = LAWS[spec.law]()
    # a trigger other than `always` keeps BondKinematics and BondForce apart
    scene.pipeline = [BondKinematics(), BondForce(law, trigger=None if spec.fused else every(1))]
    if breakage:
        scene.pipeline.append(BondBreakage())
    scene.run(steps=1, dt=dt, insist=True)
    return law


def norms(a):
    return np.linalg.norm(a, axis=-1)


def ratio(err, tol):
    """The largest err / tol (where tol is 0, err must be too)."""
    return float(np.max(err / np.where(tol > 0, tol, np.inf), initial=0.0))


# -- 1. momentum balance --------------------------------------------------------------
@SETTINGS
@given(spec=specs, strength=decade(-1, 1))
def test_bond_loads_balance(spec, strength):
    """Sum of particles.force = 0 and sum of x x force + torque = 0.

    Each bond adds F to particle i and -F to j, M + (r_c / 2) x F_t to i and
    -M + (r_c / 2) x F_t to j (a breaking bond takes its loads back), so the
    exact sums vanish, but for the torque's -sum r_c x F_n, which vanishes
    since F_n lies along n = r_c / |r_c| (to round-off). In floating point,
    each particle's sum of its <= 2 deg terms (deg bonds, each added and
    perhaps taken back), each term a cross product, and the sum over the n
    particles, is within (2 deg + n + 6) eps of the sum of the magnitudes
    involved (Higham, Accuracy and Stability, 2002, ch. 4); those are bounded
    by S_F = sum_b |F_b| and S_M = sum_b (|M_b| + |r_c| |F_t| + (|x_i| + |x_j|)
    |F_b|); the tolerance takes twice that (over 300 random scenes the
    largest sums were 0.02 of it).
    """
    scene, dt = build(spec)
    b = scene.bonds
    stress = spec.young * spec.strain
    b.sigma_max = stress * strength * 10.0 ** np.random.default_rng(spec.seed).uniform(
        -1, 1, len(b))
    b.tau_max = b.sigma_max[::-1].copy()
    step(scene, spec, dt, breakage=True)
    p = scene.particles
    f, m, x = p.force, p.torque, p.position
    assert np.isfinite(f).all() and np.isfinite(m).all()
    F = b.force_normal + b.force_tangential
    rc = x[b.j] - x[b.i]
    deg = np.bincount(np.concatenate([b.i, b.j]), minlength=len(p)).max()
    K = 2 * (2 * deg + len(p) + 6) * EPS
    S_F = norms(F).sum()
    S_M = (norms(b.moment_normal + b.moment_tangential) + norms(rc) * norms(b.force_tangential)
           + (norms(x[b.i]) + norms(x[b.j])) * norms(F)).sum()
    assert S_F > 0  # not vacuous: the pre-load and the step load every bond
    net_f = np.abs(f.sum(axis=0)).max()
    net_m = np.abs((np.cross(x, f) + m).sum(axis=0)).max()
    assert net_f <= K * S_F, (net_f / S_F, K)
    assert net_m <= K * S_M, (net_m / S_M, K)


# -- 2. objectivity ---------------------------------------------------------------------
def rotation(rng):
    """A uniformly random rotation matrix (QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def turned(scene, R):
    """The scene's tables with every vector turned by R (rows @ R^T)."""
    p, b = scene.particles, scene.bonds
    for name in ("position", "velocity", "angular_velocity"):
        setattr(p, name, getattr(p, name) @ R.T)
    for name in ("normal", *ALONG, *ACROSS):
        if name in b.stored:
            setattr(b, name, getattr(b, name) @ R.T)
    return scene


def objectivity_tolerance(scene, before, spec, dt):
    """Per bond, the round-off bound of its state and of its loads on each
    particle, C eps (1 + X) S, with (all of the unturned scene):

    S_F = rho (|F_n| + |F_t| + K_K |x_K|)_before + K (|v_rel| dt + |r_c|
          [total strain]) + c |v_rel|: the sizes of the terms of the force update,
          rho = 1 + dt max(1, G / E) (E / eta [+ E / eta_K + E_K / eta_K]) bounding
          the factors of the step on the state (explicit Maxwell |1 - dt / tau|;
          explicit Burgers |1 - a - c| on F and b (= c K_K / K_M) on K_M x_K, in
          dt k / eta, dt k_K / eta_K, dt k / eta_K of either direction, the
          tangential rates G / E times the normal ones: larger for a negative
          Poisson ratio), K the bond's axial plus shear stiffness (with the
          Kelvin arm's), |v_rel| = |v_i| + |v_j| + (|w_i| + |w_j|) |r_c|,
          c the Kelvin-Voigt dashpot, |r_c| for laws whose normal force
          follows the total strain |r_c| - d_init (Elastic, KelvinVoigt);
    S_M = rho (|M_n| + |M_t|)_before + K_r (|w_i| + |w_j|) dt + |r_c| S_F
          (the rotational stiffnesses K_r, the lever r_c / 2 x F_t);
    X = (|x_i| + |x_j|) / |r_c|: turning the positions rounds them by
          ~eps |x|, which the difference r_c = x_j - x_i (the bond's normal,
          its length, the frame rotation T) sees relative to |r_c|;
    C = 16: each result is a chain of floating-point operations (turning
          the inputs, the kinematics' quaternions, T, the re-projection, the
          update, the loads), each within eps of the magnitudes above, whose
          errors mostly cancel: hypothesis's search steered to the largest
          ratio (target()) over 7500 scenes found 1.5 eps (1 + X) S at most
          (C = 16 leaves a factor 10; a scene whose spins are left unturned
          misses by 1e13). With rho from the normal rates alone it found
          11 eps (1 + X) S, on an explicit Burgers bond of Poisson ratio -0.9
          (G = 4.8 E) and dt E / eta_K = 17.
    Returns (force tolerance per bond, moment tolerance per bond).
    """
    p, b = scene.particles, scene.bonds
    i, j = b.i, b.j
    rc = norms(p.position[j] - p.position[i])
    X = (norms(p.position[i]) + norms(p.position[j])) / rc
    v_rel = (norms(p.velocity[i]) + norms(p.velocity[j])
             + (norms(p.angular_velocity[i]) + norms(p.angular_velocity[j])) * rc)
    area = np.pi * b.radius**2
    shear = 1 / (2 * (1 + b.poisson))
    k = b.young * (1 + shear) * area / b.length_init
    k_r = b.young * (1 + 2 * shear) * area * b.radius**2 / 4 / b.length_init
    rates = [b.young / b.viscosity]
    law = spec.law
    S_F = k * v_rel * dt
    state = norms(before["force_normal"]) + norms(before["force_tangential"])
    if law.startswith("Burgers"):
        kelvin = b.kelvin_young * (1 + shear) * area / b.length_init
        k = k + kelvin
        state = state + kelvin * (norms(before["kelvin_normal"])
                                  + norms(before["kelvin_tangential"]))
        rates += [b.young / b.kelvin_viscosity, b.kelvin_young / b.kelvin_viscosity]
    if law in ("Elastic", "KelvinVoigt"):
        S_F = S_F + k * rc
    if law == "KelvinVoigt":
        S_F = S_F + b.viscosity * area / b.length_init * v_rel * 2
    rho = 1 + dt * np.maximum(1, shear) * np.sum(rates, axis=0)
    S_F = S_F + rho * state
    if "spring_tangential" in before:
        S_F = S_F + norms(before["spring_tangential"])
    S_M = (rho * (norms(before["moment_normal"]) + norms(before["moment_tangential"]))
           + k_r * (norms(p.angular_velocity[i]) + norms(p.angular_velocity[j])) * dt
           + rc * S_F)
    C = 16 * EPS * (1 + X)
    return C * S_F, C * S_M


@SETTINGS
@given(spec=specs, turn=st.integers(0, 2**32 - 1))
def test_rigid_rotation_of_the_scene_rotates_the_loads(spec, turn):
    """One step of the bond systems on a scene and on the same scene turned
    by R: the turned scene's loads and bond states are R times the
    unturned ones, within ``objectivity_tolerance``."""
    R = rotation(np.random.default_rng(turn))
    scene, dt = build(spec)
    twin = turned(build(spec)[0], R)
    b, b2 = scene.bonds, twin.bonds
    state = [c.split(".")[1] for c in LAWS[spec.law]().state]
    before = {name: getattr(b, name).copy() for name in state}
    step(scene, spec, dt)
    step(twin, spec, dt)
    p, p2 = scene.particles, twin.particles
    tol_f, tol_m = objectivity_tolerance(scene, before, spec, dt)
    # a Kelvin arm's deformation x_K follows its force F / K_K
    kelvin = b.peek("kelvin_young") * np.pi * b.radius**2 / b.length_init
    scale = {"force": tol_f, "spring": tol_f, "moment": tol_m, "kelvin": tol_f / kelvin}
    for name in state:
        err = norms(getattr(b2, name) - getattr(b, name) @ R.T)
        tol = scale[name.split("_")[0]]
        assert np.all(err <= tol), (name, ratio(err, tol))
    # the loads on each particle: the sum of its bonds' bounds (and the
    # lever's: |r_c| times the force bound, in tol_m)
    on = lambda tol: np.bincount(np.concatenate([b.i, b.j]), np.concatenate([tol, tol]),
                                 minlength=len(p))
    for name, tol in (("force", on(tol_f)), ("torque", on(tol_m))):
        err = norms(getattr(p2, name) - getattr(p, name) @ R.T)
        tol = tol + 4 * EPS * norms(getattr(p, name))  # rounding of R f itself
        assert np.all(err <= tol), (name, ratio(err, tol))
    # not vacuous: loads and states of the size of the pre-load, turned
    assert norms(p.force).max() > 0 and norms(b.force_normal).min() > 0
