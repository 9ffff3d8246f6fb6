"""The bond-law contract as a public check: :func:`check_law`.

Every built-in bond law passes the contract below (tests/systems/
test_bond_laws_contract.py runs it on each of them); a user's
:class:`~viscobond.systems.bond_laws.base.BondLaw` subclass can be held to
the same, in a test of its own::

    from viscobond.testing import check_law

    def test_my_law_keeps_the_contract():
        report = check_law(MyLaw(), elastic_columns={"viscosity": float("inf")})
        print(report)

The checks (``CHECKS``), each on small scenes built here, run through the
engine's own pipeline (``BondKinematics``, ``BondForce(law)``, ``Leapfrog``):

``"balance"``
    Loads balance: the jittered cube of 8 unequal spheres (18 oblique bonds
    of random radii and moduli, off the origin) tumbling at 600 rad/s,
    drifting and vibrating, 500 steps of 0.3 dt_crit: every step the bond
    loads sum to zero force and zero torque about the origin within 1e-14 of
    the sums of their magnitudes, and leapfrog keeps the linear and angular
    momentum to 1e-12.
``"rest"``
    Zero loads at rest: the unloaded cube at rest (in the typical material
    and, if declared, the elastic limit), 50 steps: every state column of the
    law stays exactly zero, no force or torque reaches a particle, no
    particle moves by a single bit.
``"objectivity"``
    A bond pair (two geometries) loaded in one step of prescribed motion
    (stretch, shear, bending, torsion), then either held still or spun
    rigidly through a full turn about an oblique axis while drifting: in the
    bond frame the spun pair's state is the held pair's, every state vector
    R(t)^T v_spun(t) within 1e-10 of v_held(t) at every step (so their
    magnitudes agree to 1e-10), the vectors along n staying along it and
    those across it across it to 1e-12; in the typical material (its
    ``Scales.w_min`` 10 / the turn's duration: the state relaxing over about
    half the turn) and in the elastic limit (state constant).
``"energy"``
    Only for a law with an elastic limit: the vibrating elastic cube,
    3000 steps of 0.2 dt_crit and 6000 of 0.1 dt_crit: the total energy
    (kinetic + ``stored_energy`` + ``dissipated``) stays in a band that is
    O(dt^2) (the ratio of the bands 3.5 ... 4.5), which does not drift (the
    means of the first and last tenth differ by under a fifth of it), and a
    dashpot's work left in the limit is below 1e-3 of the band.
``"fused"``
    Where the plan fuses the law's BondKinematics + BondForce (+ BondBreakage)
    into one pass (systems.bond_step.BondStep: every law with a ``kernel``):
    a jittered block of 4^3 spheres run fused and unfused (a Recorder of
    ``increment_normal`` blocks the fusion), 300 steps: with strengths
    never reached the same bits in every particle and state column; with
    bonds breaking, the same bonds break and the states agree to 1e-12 of
    their largest values, or to 10 times the law's own round-off
    sensitivity where that is larger: the difference between two unfused
    runs whose positions differ by one ulp (the fused pass withholds a
    breaking bond's loads, the unfused pipeline adds and then subtracts
    them: a round-off difference at each break, which a law whose force
    follows the total strain, such as Elastic's F_n, amplifies by
    d / (d - d_init)). Skipped (and reported) where the plan does not
    fuse. (A Maxwell subclass is fused on Maxwell's own kernel: an
    ``update`` it overrides runs only unfused, which this check shows.)
``"timestep"``
    On a clamped oblique chain of 12 spheres and a free 3 x 3 x 3 lattice
    (those of tests/engine/test_timestep.py), excited with small random
    velocities and spins: a run at ``critical_timestep(scene)`` stays stable
    (the estimate is not above the observed blow-up step), one at
    estimate / 0.9 blows up (within 10 %), and bisection measures the
    observed step; a step of 1.02 times ``unstable_above`` blows up and no
    stable step is above it.

Material. The scenes' bond columns other than the geometry and the elastic
ones (``young``, ``poisson``) come from ``material``: column -> value, or
callable ``(bonds, scales) -> value`` with :class:`Scales` of the scene (its
slowest and fastest deformation modes and the run's step); by default, for
the columns the law reads (``law.reads``), :data:`TYPICAL`: a viscosity
relaxing over 5 periods of the slowest mode, a Kelvin arm as stiff as the
spring retarding over 2. ``elastic_columns`` declares the law's elastic
limit as columns set on top of the material (``{"viscosity": inf}`` for
Maxwell, ``{"viscosity": inf, "kelvin_young": inf}`` for Burgers, ``{}``
for a law that is elastic as it is); ``None`` (the default): no elastic
limit, and the checks that need one are skipped (and reported).

Energy. ``stored_energy(ds, bonds) -> (time,)`` [J] of the elastic limit,
by default SPEC's springs |F_n|^2 / 2 k_a + |F_t|^2 / 2 k_s + |M_t|^2 / 2 k_b +
|M_n|^2 / 2 k_tor (:func:`spring_energy`); :func:`strain_energy` is the one
of a law whose normal force follows the total strain (``Elastic``);
``dissipated(ds, bonds, dt) -> (time,)`` the work of a dashpot left in the
elastic limit (:func:`dashpot_work`, Kelvin-Voigt's).

Steps. The cube's and the block's steps are fractions of 2 / w_max of the
scene linearised about its unloaded state (:func:`modes`: SPEC's springs
with ``young``, or the law's ``moduli`` where they are stiffer).

Failures raise AssertionError (:class:`ContractError`) naming the law, the
check and the numbers; a pass returns a :class:`LawReport` of what was
measured. The whole contract takes a few seconds per law once numba's cache
is warm (the energy check's 9000 steps and the time-step bisection most of
it); ``checks`` runs a subset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, System, critical_timestep, every
from viscobond.engine.timestep import LiveBonds

__all__ = ["CHECKS", "TYPICAL", "ContractError", "LawReport", "Scales", "blows_up", "check_law",
           "dashpot_work", "spring_energy", "strain_energy"]

#: The checks of :func:`check_law`, in the order they run.
CHECKS = ("balance", "rest", "objectivity", "energy", "fused", "timestep")
#: The four state vectors every law writes (the bond's action on particle i).
STATE = ("force_normal", "force_tangential", "moment_normal", "moment_tangential")


@dataclass(frozen=True)
class Scales:
    """Time scales of a scene: its slowest and fastest elastic deformation
    modes [rad/s] and the time step [s] of the run."""

    w_min: float
    w_max: float
    dt: float


#: Default material of the columns a law reads: relaxation over 5 periods of
#: the slowest mode (w tau = 5 ... 50), a Kelvin arm as stiff as the Maxwell
#: spring retarding over 2.
TYPICAL = {"viscosity": lambda b, s: b.young * 5 / s.w_min,
           "kelvin_young": lambda b, s: b.young,
           "kelvin_viscosity": lambda b, s: b.young * 2 / s.w_min}


@dataclass
class LawReport:
    """What :func:`check_law` measured: per check a dict of numbers (or of
    such dicts per scene), and the checks skipped with the reason."""

    law: str
    measured: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)

    def __str__(self):
        lines = [f"check_law({self.law}):"]
        for name, values in self.measured.items():
            lines.append(f"  {name}: {_format(values)}")
        for name, reason in self.skipped.items():
            lines.append(f"  {name}: skipped ({reason})")
        return "\n".join(lines)


def _format(values):
    if isinstance(values, dict):
        return ", ".join(f"{k} {_format(v)}" for k, v in values.items())
    if isinstance(values, float):
        return f"{values:.3g}"
    return str(values)


class ContractError(AssertionError):
    """A law broke its contract (an AssertionError, as pytest expects)."""


def _require(ok, law, check, message):
    if not ok:
        raise ContractError(f"check_law({law!r}) {check}: {message}")


# -- energies ------------------------------------------------------------------------------
def _stiffness(bonds, E=None, G=None):
    """k_a, k_s, k_b, k_tor of every bond from the moduli (E, G) (default
    young and young / (2 (1 + poisson)): studies.analysis.bond_stiffness)."""
    if E is None:
        E = bonds.young
        G = bonds.young / (2.0 * (1.0 + bonds.poisson))
    rb, length = bonds.radius, bonds.length_init
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4.0
    return {"k_a": E * area / length, "k_s": G * area / length, "k_b": E * bend / length,
            "k_tor": G * 2.0 * bend / length}


def spring_energy(ds, bonds):
    """SPEC's springs |F_n|^2 / 2 k_a + |F_t|^2 / 2 k_s + |M_t|^2 / 2 k_b +
    |M_n|^2 / 2 k_tor summed over the bonds, (time,) [J]
    (studies.analysis.stored_energy)."""
    from viscobond.studies.analysis import stored_energy

    return stored_energy(ds, bonds).values


def strain_energy(tangential="force_tangential"):
    """The stored energy of a law whose normal force follows the total strain
    s = |r_c| - d_init (k_a s^2 / 2, from the recorded positions) and whose
    tangential spring force is the recorded column ``tangential``: a callable
    ``(ds, bonds) -> (time,)`` for :func:`check_law`'s ``stored_energy``."""

    def energy(ds, bonds):
        k = _stiffness(bonds)
        x = ds.position.values
        s = np.linalg.norm(x[:, bonds.j] - x[:, bonds.i], axis=-1) - bonds.distance_init
        square = lambda name: np.einsum("tbx,tbx->tb", ds[name].values, ds[name].values)
        per_bond = (k["k_a"] * s**2 / 2 + square(tangential) / (2 * k["k_s"])
                    + square("moment_tangential") / (2 * k["k_b"])
                    + square("moment_normal") / (2 * k["k_tor"]))
        return per_bond.sum(axis=1)

    return energy


def dashpot_work(ds, bonds, dt):
    """Work done on a dashpot c = eta A / L_init on the bond ends' relative
    velocity (Kelvin-Voigt's) since the first sample: its force c dd / dt
    over each step's increments dd, (time,) [J]."""
    c = bonds.viscosity * np.pi * bonds.radius**2 / bonds.length_init
    dd2 = sum(np.einsum("tbx,tbx->tb", ds[n].values, ds[n].values)
              for n in ("increment_normal", "increment_tangential"))
    return np.concatenate([[0.0], np.cumsum((dd2[1:] * c).sum(axis=1) / dt)])


# -- scenes --------------------------------------------------------------------------------
_CORNERS = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=float)
#: the cube's 12 edges and one diagonal per face: 18 bonds, 11 independent loops
_PAIRS = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if np.abs(_CORNERS[a] - _CORNERS[b]).sum() == 1]
                  + [(0, 3), (4, 7), (0, 5), (2, 7), (0, 6), (1, 7)])


def bonded_cube(seed, viscosity=np.inf):
    """Eight spheres of radius 0.8-1.2 mm on the corners of a jittered 2.2 mm
    cube, off the origin, bonded along its edges and one diagonal per face
    (oblique bonds, L_init 0.3-2 mm), with random bond radii and moduli:
    (particles, bonds, the generator that made them)."""
    rng = np.random.default_rng(seed)
    p = Particles()
    p.add(position=2.2e-3 * _CORNERS + rng.normal(0, 1.5e-4, (8, 3)) + [3e-3, -2e-3, 1e-3],
          radius=rng.uniform(0.8e-3, 1.2e-3, 8), density=2500.0)
    n = len(_PAIRS)
    b = Bonds.from_pairs(p, _PAIRS, radius_ratio=rng.uniform(0.4, 0.7, n),
                         young=rng.uniform(0.5e8, 2e8, n), poisson=rng.uniform(0.2, 0.35, n),
                         viscosity=viscosity)
    return p, b, rng


def excite(p, rng, spin=0.0, axis=(0.3, -0.5, 0.8)):
    """Random velocities (0.05 m/s) and spins (100 rad/s) with the rigid-body
    part removed, then a rigid rotation at ``spin`` rad/s about ``axis``
    through the centre of mass."""
    m = p.mass
    centre = m @ p.position / m.sum()
    r = p.position - centre
    v = rng.normal(0, 0.05, (len(p), 3))
    w = rng.normal(0, 100.0, (len(p), 3))
    v -= m @ v / m.sum()
    L = m @ np.cross(r, v) + p.inertia @ w
    inertia = (np.eye(3) * (np.einsum("p,pk,pk->", m, r, r) + p.inertia.sum())
               - np.einsum("p,pi,pj->ij", m, r, r))
    omega = np.linalg.solve(inertia, L)
    omega = spin * np.asarray(axis) / np.linalg.norm(axis) - omega
    p.velocity = v + np.cross(omega, r)
    p.angular_velocity = w + omega


def chain(n=12, axis=(1.0, -0.4, 0.3)):
    """A clamped chain of touching spheres (radius 1 mm) along an oblique
    axis, bonds of radius ratio 0.6 (tests/engine/test_timestep.py's)."""
    a = np.asarray(axis) / np.linalg.norm(axis)
    p = Particles()
    p.add(position=2e-3 * np.arange(n)[:, None] * a + [1e-3, 2e-3, -1e-3], radius=1e-3,
          density=2500.0)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    b = Bonds.from_pairs(p, [(k, k + 1) for k in range(n - 1)], radius_ratio=0.6, young=1e8,
                         poisson=0.3)
    return p, b


def lattice(n=3):
    """A free simple-cubic block of n^3 touching spheres, nearest neighbours
    bonded (radius ratio 0.5) (tests/engine/test_timestep.py's)."""
    g = np.array([(x, y, z) for x in range(n) for y in range(n) for z in range(n)], float)
    p = Particles()
    p.add(position=2e-3 * g, radius=1e-3, density=2500.0)
    b = Bonds.from_gap(p, 1e-7, radius_ratio=0.5, young=1e8, poisson=0.25)
    return p, b


def block(n=4, seed=1):
    """A jittered cubic block of n^3 spheres, random velocities (0.05 m/s)
    and spins (50 rad/s), bonds to every neighbour within the gap and
    random strengths (tests/systems/test_bond_step.py's)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3) * 2e-3
    p = Particles()
    p.add(position=g + rng.uniform(-2e-5, 2e-5, g.shape), radius=1e-3, density=2500.0)
    p.velocity = rng.normal(0, 0.05, g.shape)
    p.angular_velocity = rng.normal(0, 50.0, g.shape)
    b = Bonds.from_gap(p, 1e-4, radius_ratio=0.5, young=1e8, poisson=0.3)
    strength = rng.uniform(2e4, 2e6, len(b))
    return p, b, strength


def modes(p, b, keep_fixed=False, moduli=None):
    """Squared angular frequencies [rad^2/s^2], ascending, of the scene
    linearised about its unloaded state: the eigenvalues of M^-1/2 K M^-1/2
    with K from SPEC's springs (tests/linearised.py), over the free degrees
    of freedom (all with ``keep_fixed``); ``moduli`` (E, G) per bond
    (default young and its shear modulus)."""
    k = _stiffness(b, *(moduli or (None, None)))
    n = len(p)
    rc = p.position[b.j] - p.position[b.i]
    along = np.einsum("bi,bj->bij", rc, rc) / np.einsum("bi,bi->b", rc, rc)[:, None, None]
    eye = np.eye(3)
    skew = np.zeros((len(rc), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -rc[:, 2], rc[:, 1], -rc[:, 0]
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = rc[:, 2], -rc[:, 1], rc[:, 0]
    # per bond, u = x_j - x_i + [r_c]x (theta_i + theta_j) / 2 and
    # phi = theta_i - theta_j over its dofs (x_i, theta_i, x_j, theta_j)
    B_u, B_phi = np.zeros((len(rc), 3, 12)), np.zeros((len(rc), 3, 12))
    B_u[:, :, 0:3], B_u[:, :, 6:9] = -eye, eye
    B_u[:, :, 3:6] = B_u[:, :, 9:12] = skew / 2
    B_phi[:, :, 3:6], B_phi[:, :, 9:12] = eye, -eye
    C_u = k["k_a"][:, None, None] * along + k["k_s"][:, None, None] * (eye - along)
    C_phi = k["k_tor"][:, None, None] * along + k["k_b"][:, None, None] * (eye - along)
    blocks = (np.einsum("bki,bkl,blj->bij", B_u, C_u, B_u)
              + np.einsum("bki,bkl,blj->bij", B_phi, C_phi, B_phi))
    dof = np.concatenate([6 * b.i[:, None] + np.arange(6), 6 * b.j[:, None] + np.arange(6)], 1)
    K = np.zeros((6 * n, 6 * n))
    np.add.at(K, (dof[:, :, None], dof[:, None, :]), blocks)
    mass = np.repeat(np.stack([p.mass, p.inertia], 1), 3, axis=1).ravel()
    free = np.ones(6 * n, dtype=bool) if keep_fixed else ~np.repeat(
        np.stack([p.fixed_translation, p.fixed_rotation], 1), 3, axis=1).ravel()
    s = 1 / np.sqrt(mass[free])
    return np.linalg.eigvalsh(s[:, None] * K[np.ix_(free, free)] * s[None, :])


# -- drivers: prescribed motion without inertia -------------------------------------------
class Schedule(System):
    """Replaces the integrator: at the end of step k sets the velocities
    ``motion(k)`` = (v, w), each (n, 3), and drifts x <- x + v dt."""

    requires = ("particles",)
    writes = ("particles.position", "particles.velocity", "particles.angular_velocity")
    advances_time = True

    def __init__(self, motion):
        super().__init__()
        self.motion = motion

    def run(self, view):
        p = view.particles
        v, w = self.motion(view.step)
        p.velocity[:] = v
        p.angular_velocity[:] = w
        p.position[:] += p.velocity * view.dt


def _rotation_minus_identity(axis, angle):
    """R - I of Rodrigues' rotation, without cancellation (1 - cos as 2 sin^2)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return math.sin(angle) * k + 2 * math.sin(angle / 2) ** 2 * k @ k


def rotation(axis, angle):
    """Rodrigues' rotation matrix about the unit ``axis`` by ``angle``."""
    return np.eye(3) + _rotation_minus_identity(axis, angle)


class RigidSpin(System):
    """Replaces the integrator with an exact rigid motion of all particles:
    x(t) = c + V t + R(Omega t) (x(0) - c), w = Omega a, the velocities the
    chords (x(t + dt) - x(t)) / dt (so every increment is round-off)."""

    requires = ("particles",)
    writes = ("particles.position", "particles.velocity", "particles.angular_velocity")
    advances_time = True

    def __init__(self, x0, centre, axis, rate, drift):
        super().__init__()
        self.x0, self.c = np.array(x0), np.asarray(centre, dtype=float)
        self.axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.rate, self.drift = rate, np.asarray(drift, dtype=float)

    def rotation(self, t):
        return rotation(self.axis, self.rate * t)

    def run(self, view):
        p = view.particles
        t = (view.step + 1) * view.dt
        arm = (self.x0 - self.c) @ self.rotation(t - view.dt).T
        chord = arm @ _rotation_minus_identity(self.axis, self.rate * view.dt).T
        p.velocity[:] = self.drift + chord / view.dt
        p.position[:] = self.c + self.drift * t + (self.x0 - self.c) @ self.rotation(t).T
        p.angular_velocity[:] = self.rate * self.axis


#: The bond pairs of the objectivity check (tests/systems/test_maxwell_analytic.py's).
GEOMETRIES = {
    "aligned-equal": {"r1": 1.0e-3, "r2": 1.0e-3, "direction": (1, 0, 0),
                      "tangent": (0, 1, 0), "gap": 0.0, "origin": (0.0, 0.0, 0.0),
                      "poisson": 0.3},
    "oblique-unequal": {"r1": 0.8e-3, "r2": 1.3e-3, "direction": (0.3, -0.5, 0.8),
                        "tangent": (0.6, 0.2, 0.77), "gap": 4e-5, "origin": (2e-4, -1e-4, 3e-4),
                        "poisson": 0.22},
}
_PAIR_YOUNG, _PAIR_RATIO, _PAIR_DT, _PAIR_STEPS = 2.0e8, 0.6, 2.0e-5, 720


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def pair_scene(geometry):
    """A prescribed (inertia-free) bonded pair of :data:`GEOMETRIES`, elastic
    (viscosity inf, E = 2e8 Pa, R_b = 0.6 of the smaller radius), at rest:
    (scene, n, t1, t2, d)."""
    g = GEOMETRIES[geometry]
    n = _unit(g["direction"])
    t = np.asarray(g["tangent"], dtype=float)
    t1 = _unit(t - (t @ n) * n)
    t2 = np.cross(n, t1)
    d = g["r1"] + g["r2"] + g["gap"]
    x = np.array([g["origin"], np.asarray(g["origin"]) + d * n], dtype=float)
    p = Particles()
    p.add(position=x, radius=[g["r1"], g["r2"]], density=2500.0,
          prescribed_velocity=np.zeros((2, 3)), prescribed_angular_velocity=np.zeros((2, 3)))
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=_PAIR_RATIO, young=_PAIR_YOUNG,
                         poisson=g["poisson"])
    return Scene(p, b), n, t1, t2, d


# -- the check -------------------------------------------------------------------------------
def _materials(law, material, elastic_columns):
    """(typical, elastic or None): callables (bonds, scales) setting the columns."""
    reads = {c.split(".", 1)[1] for c in law.reads if c.startswith("bonds.")}
    if material is None:
        material = {name: value for name, value in TYPICAL.items() if name in reads}

    def setter(columns):
        def apply(bonds, scales):
            for name, value in columns.items():
                v = value(bonds, scales) if callable(value) else value
                setattr(bonds, name, np.broadcast_to(np.asarray(v, dtype=float), len(bonds)))
        return apply

    typical = setter(dict(material))
    if elastic_columns is None:
        return typical, None
    return typical, setter({**dict(material), **dict(elastic_columns)})


def _state_names(law):
    return tuple(c.split(".", 1)[1] for c in law.state)


def _qualified(law, columns):
    """The law's state columns named with their table: a column the law adds
    (``law.columns``) is in no class schema, which plain names look up."""
    return tuple(f"bonds.{c}" if f"bonds.{c}" in law.state else c for c in columns)


def _run(p, b, law, dt, steps, columns, loads=()):
    from viscobond.engine import default_pipeline
    from viscobond.systems import Recorder

    scene = Scene(p, b)
    recorder = Recorder(every(1), *_qualified(law, columns))
    scene.pipeline = default_pipeline(scene, law=law, loads=loads, recorders=[recorder])
    return scene.run(steps=steps, dt=dt, progress=False)


def _cube(material, seed, fraction=0.3, law=None):
    """The jittered cube, its material applied, and its Scales."""
    p, b, rng = bonded_cube(seed)
    w = np.sqrt(np.clip(modes(p, b, keep_fixed=True), 0, None))
    w_min = w[w > 1e-6 * w[-1]][0]
    scales = Scales(w_min=w_min, w_max=w[-1], dt=fraction * 2 / w[-1])
    material(b, scales)
    w_law = _law_w_max(p, b, law, keep_fixed=True)
    if w_law > w[-1]:  # a law stiffer than SPEC's springs: its own step
        scales = Scales(w_min=w_min, w_max=w_law, dt=fraction * 2 / w_law)
    return p, b, rng, scales


def _law_w_max(p, b, law, keep_fixed=False):
    """w_max [rad/s] with the law's instantaneous moduli (0 where they are
    the default ones or the law declares none)."""
    if law is None or not callable(getattr(law, "moduli", None)):
        return 0.0
    E, G = law.moduli(LiveBonds(b, np.arange(len(b))))
    E, G = np.broadcast_to(E, len(b)), np.broadcast_to(G, len(b))
    if np.array_equal(E, b.young) and np.array_equal(G, b.young / (2 * (1 + b.poisson))):
        return 0.0
    return float(np.sqrt(max(modes(p, b, keep_fixed, (E, G))[-1], 0.0)))


def _check_balance(law, typical, report):
    p, b, rng, scales = _cube(typical, seed=2, law=law)
    excite(p, rng, spin=600.0)
    p.velocity = p.velocity + [0.1, -0.05, 0.02]
    ds = _run(p, b, law, scales.dt, 500, ("position", "velocity", "angular_velocity", "force",
                                          "torque", *STATE))
    from viscobond.studies.analysis import angular_momentum, linear_momentum

    # step 0 (the unloaded state at creation) has no load to balance
    f, m, x = ds.force.values[1:], ds.torque.values[1:], ds.position.values[1:]
    moment = np.cross(x, f) + m
    scale_f = np.abs(f).sum(axis=(1, 2))
    scale_m = (np.linalg.norm(x, axis=-1) * np.linalg.norm(f, axis=-1)
               + np.linalg.norm(m, axis=-1)).sum(axis=1)
    net_f = float((np.abs(f.sum(axis=1)).max(axis=1) / scale_f).max())
    net_m = float((np.abs(moment.sum(axis=1)).max(axis=1) / scale_m).max())
    P, L = linear_momentum(ds, p).values, angular_momentum(ds, p).values
    drift_P = float(np.abs(P - P[0]).max() / np.linalg.norm(P[0]))
    drift_L = float(np.abs(L - L[0]).max() / np.linalg.norm(L[0]))
    report.measured["balance"] = dict(net_force=net_f, net_torque=net_m, momentum_drift=drift_P,
                                      angular_momentum_drift=drift_L)
    _require(net_f <= 1e-14 and net_m <= 1e-14, law, "balance",
             f"the bond loads on a free cluster do not balance: net force {net_f:.3g}, net "
             f"torque about the origin {net_m:.3g} of the sums of their magnitudes (tolerance "
             f"1e-14)")
    _require(drift_P <= 1e-12 and drift_L <= 1e-12, law, "balance",
             f"leapfrog loses momentum: linear {drift_P:.3g}, angular {drift_L:.3g} (relative, "
             f"tolerance 1e-12) over 500 steps of the tumbling cube")
    # not vacuous: every bond loaded in every mode, and the cube turned
    for name in STATE:
        least = float(np.linalg.norm(ds[name].values[-1], axis=-1).min())
        _require(least > 0, law, "balance", f"{name} is zero on a bond of the vibrating cube "
                 f"(vacuous: every bond should carry load in every mode)")
    x = ds.position.values
    rc = x[:, b.j] - x[:, b.i]
    n = rc / np.linalg.norm(rc, axis=-1, keepdims=True)
    turned = float(np.arccos(np.clip(np.sum(n[0] * n[-1], axis=-1), -1, 1)).min())
    _require(turned > 0.1, law, "balance", f"the cube turned only {turned:.3g} rad")


def _check_rest(law, typical, elastic, report):
    measured = {}
    for kind, material in (("typical", typical), ("elastic-limit", elastic)):
        if material is None:
            continue
        p, b, _, scales = _cube(material, seed=3, law=law)
        x0 = p.position.copy()
        ds = _run(p, b, law, scales.dt, 50, ("position", "velocity", "angular_velocity",
                                             "force", "torque", *_state_names(law)))
        for name in (*_state_names(law), "force", "torque", "velocity", "angular_velocity"):
            largest = float(np.abs(ds[name].values).max())
            _require(largest == 0, law, "rest", f"{name} became {largest:.3g} in a bonded "
                     f"cube at rest ({kind} material): a law at rest must give exactly zero")
        moved = float(np.abs(ds.position.values - x0).max())
        _require(moved == 0 and np.array_equal(p.position, x0), law, "rest",
                 f"a particle of the cube at rest moved by {moved:.3g} m ({kind} material)")
        measured[kind] = "exactly zero"
    report.measured["rest"] = measured


def _check_objectivity(law, typical, elastic, report):
    from viscobond.systems import BondForce, BondKinematics, Recorder

    dt, steps = _PAIR_DT, _PAIR_STEPS
    rest = np.zeros((2, 3))
    names = _state_names(law)
    measured = {}
    for geometry in GEOMETRIES:
        for kind, material in (("typical", typical), ("elastic-limit", elastic)):
            if material is None:
                continue

            def loaded():
                scene, n, t1, t2, d = pair_scene(geometry)
                p, b = scene.particles, scene.bonds
                w0 = math.sqrt(_stiffness(b)["k_a"][0] / p.mass[1])
                # the typical material relaxes over the turn (about 2 tau_n), not in a step
                w_min = w0 if kind == "elastic-limit" else 10.0 / (steps * dt)
                material(b, Scales(w_min=w_min, w_max=w0, dt=dt))
                x0, angle = 1e-3 * d, 1e-3
                v = np.array([np.zeros(3), x0 * (n + 0.5 * t1) / dt])
                spin = angle * (t2 + n) / (2 * dt)
                w = np.array([spin, -spin])
                scene.pipeline = [BondKinematics(), BondForce(law),
                                  Schedule(lambda k: (v, w) if k == 0 else (rest, rest))]
                scene.run(steps=2, dt=dt, progress=False)  # state 1 carries the load
                return p, b

            runs = {}
            for motion in ("held", "spun"):
                p, b = loaded()
                if motion == "held":
                    driver = Schedule(lambda k: (rest, rest))
                else:
                    driver = RigidSpin(p.position.copy(), centre=(1e-3, -2e-3, 0.5e-3),
                                       axis=(0.4, 0.7, -0.59), rate=2 * math.pi / (steps * dt),
                                       drift=(0.01, 0.0, -0.02))
                scene = Scene(p, b)  # a new scene on the same tables: step 0 sees no increment
                scene.pipeline = [BondKinematics(), BondForce(law),
                                  Recorder(every(1), *_qualified(law, names), "normal"), driver]
                runs[motion] = (scene.run(steps=steps + 1, dt=dt, progress=False), driver)
            held, spun, spin = runs["held"][0], runs["spun"][0], runs["spun"][1]
            where = f"{geometry} pair, {kind} material"
            n = spun.normal.values[:, 0]
            full = abs(float(n[-1] @ n[0]) - 1)
            _require(full < 1e-12, law, "objectivity", f"the pair did not come back after a "
                     f"full turn ({where}: 1 - n_end . n_0 = {full:.3g}; driver error)")
            R = np.array([spin.rotation(t) for t in spun.time.values])
            n_held = held.normal.values[:, 0]
            errs = {}
            for name in names:
                h, s = held[name].values[:, 0], spun[name].values[:, 0]
                back = np.einsum("kji,kj->ki", R, s)  # R^T v_spun: the bond frame
                mag_h, mag_s = np.linalg.norm(h, axis=1), np.linalg.norm(s, axis=1)
                if name in STATE:
                    _require(mag_h[0] > 0, law, "objectivity", f"{name} is zero after the "
                             f"loading step ({where}): every mode should be loaded")
                scale = mag_h.max()
                live = mag_h > 0
                diff = np.linalg.norm(back - h, axis=1)
                err = float(np.max(diff[live] / mag_h[live], initial=0.0))
                dead = float(np.max(mag_s[~live], initial=0.0))
                _require(dead <= 1e-10 * scale, law, "objectivity",
                         f"{name} is {dead:.3g} in the spun pair where the held one has none "
                         f"({where})")
                mag_err = float(np.max(np.abs(mag_s[live] / mag_h[live] - 1), initial=0.0))
                errs[name] = err
                _require(err <= 1e-10 and mag_err <= 1e-10, law, "objectivity",
                         f"{name} of the pair spun rigidly through a full turn differs from "
                         f"the held pair's in the bond frame by {err:.3g} (its magnitude by "
                         f"{mag_err:.3g}) relative to it ({where}; tolerance 1e-10)")
                if not live.any():
                    continue
                # along n or across it in the held pair: stays so in the spun one
                part_h = np.abs(np.einsum("ki,ki->k", h[live], n_held[live])) / mag_h[live]
                part_s = np.abs(np.einsum("ki,ki->k", s[live], n[live])) / mag_s[live]
                along = name in ("force_normal", "moment_normal") or (
                    name not in STATE and np.all(np.abs(part_h - 1) <= 1e-12))
                across = name in ("force_tangential", "moment_tangential") or (
                    name not in STATE and np.all(part_h <= 1e-12))
                if along:
                    off = float(np.max(np.abs(part_s - 1)))
                    _require(off <= 1e-12, law, "objectivity", f"{name} leaves the bond "
                             f"normal by {off:.3g} (|v.n| / |v| - 1; {where}; tolerance 1e-12)")
                elif across:
                    off = float(np.max(part_s))
                    _require(off <= 1e-12, law, "objectivity", f"{name} has a part {off:.3g} "
                             f"of its magnitude along the bond normal ({where}; tolerance "
                             f"1e-12)")
            measured[f"{geometry} {kind}"] = max(errs.values())
    report.measured["objectivity"] = measured


def _check_energy(law, elastic, stored_energy, dissipated, report):
    from viscobond.studies.analysis import kinetic_energy

    extra = tuple(n for n in _state_names(law) if n not in STATE)
    bands, measured = [], {}
    for fraction, steps in ((0.2, 3000), (0.1, 6000)):
        p, b, rng, scales = _cube(elastic, seed=5, fraction=fraction, law=law)
        excite(p, rng)
        ds = _run(p, b, law, scales.dt, steps,
                  ("position", "velocity", "angular_velocity", *STATE, *extra,
                   "increment_normal", "increment_tangential"))
        kinetic = kinetic_energy(ds, p)
        k = len(kinetic)
        _require(np.array_equal(kinetic.time.values, ds.time.values[:k]), law, "energy",
                 "the synchronised kinetic energy is not sampled at the recorded steps")
        lost = np.zeros(k) if dissipated is None else np.asarray(dissipated(ds, b, scales.dt))[:k]
        total = kinetic.values + np.asarray(stored_energy(ds, b))[:k] + lost
        E, lost = total / total[0], lost / total[0]
        band = float(E.max() - E.min())
        tenth = len(E) // 10
        drift = float(E[-tenth:].mean() - E[:tenth].mean())
        where = f"{fraction} dt_crit, {steps} steps"
        measured[f"band {fraction}"] = band
        measured[f"drift {fraction}"] = drift
        _require(abs(drift) < 0.2 * band, law, "energy",
                 f"the total energy of the vibrating elastic cube drifts by {drift:.3g} (the "
                 f"means of the first and last tenth, relative) against a band of {band:.3g} "
                 f"({where}; allowed: a fifth of the band)")
        _require(lost[-1] <= 1e-3 * band, law, "energy",
                 f"a dashpot left in the elastic limit did work {lost[-1]:.3g} against a band "
                 f"of {band:.3g} ({where}; allowed 1e-3 of the band)")
        bands.append(band)
    ratio = bands[0] / bands[1]
    measured["band ratio"] = ratio
    report.measured["energy"] = measured
    _require(3.5 < ratio < 4.5, law, "energy",
             f"halving dt divides the energy band by {ratio:.3g} (bands {bands[0]:.3g}, "
             f"{bands[1]:.3g}): not the O(dt^2) of a conservative law (expected 3.5 ... 4.5)")
    _require(bands[0] > 1e-6, law, "energy", f"the coarse run's energy band {bands[0]:.3g} is "
             f"below 1e-6: too small to show its O(dt^2)")


def _fused_scene(law, typical, fuse, strong):
    """The block for the fused check, its pipeline (``fuse`` False: a
    Recorder of increment_normal blocks the fusion), whether the plan fuses
    the law's BondForce, and the step."""
    from viscobond.engine import default_pipeline
    from viscobond.systems import Recorder

    p, b, strength = block()
    w = np.sqrt(np.clip(modes(p, b, keep_fixed=True), 0, None))
    w_min = w[w > 1e-6 * w[-1]][0]
    dt = 0.3 * 2 / w[-1]
    typical(b, Scales(w_min=w_min, w_max=w[-1], dt=dt))
    w_law = _law_w_max(p, b, law, keep_fixed=True)
    if w_law > w[-1]:  # a law stiffer than SPEC's springs: its own step
        dt = 0.3 * 2 / w_law
    b.sigma_max = 1e12 if strong else strength
    b.tau_max = 1e12 if strong else strength[::-1].copy()
    scene = Scene(p, b)
    extra = [] if fuse else [Recorder(every(10**9), "increment_normal")]
    scene.pipeline = default_pipeline(scene, law=law, recorders=extra)
    force = scene.pipeline[1]
    fused = not any(s is force for s in scene.plan(show=False).active)
    return scene, fused, dt


def _fused_run(law, typical, fuse, strong, steps=300, nudge=False):
    """(whether the plan fused, the final particle and state columns);
    ``nudge``: the positions first scaled by 1 + 2^-52 (one ulp)."""
    scene, fused, dt = _fused_scene(law, typical, fuse, strong)
    if nudge:
        scene.particles.position = scene.particles.position * (1.0 + 2.0**-52)
    scene.run(steps=steps, dt=dt, progress=False)
    p, b = scene.particles, scene.bonds
    out = {c: np.array(getattr(p, c)) for c in ("position", "velocity", "angular_velocity")}
    out.update({c: np.array(getattr(b, c)) for c in (*_state_names(law), "intact")})
    return fused, out


def _check_fused(law, typical, report):
    if not _fused_scene(law, typical, fuse=True, strong=True)[1]:
        report.skipped["fused"] = "the plan does not fuse this law (no fused pass to compare)"
        return
    _, want = _fused_run(law, typical, fuse=True, strong=True)
    unfused, got = _fused_run(law, typical, fuse=False, strong=True)
    _require(not unfused, law, "fused", "a Recorder of increment_normal did not keep the plan "
             "from fusing: no unfused pipeline to compare with")
    differ = {c: float(np.abs(np.asarray(got[c], float) - np.asarray(want[c], float)).max())
              for c in want if not np.array_equal(got[c], want[c])}
    _require(not differ, law, "fused", "the fused pass and the unfused pipeline differ in "
             + ", ".join(f"{c} by {d:.3g}" for c, d in differ.items())
             + " after 300 steps of the block (strengths never reached: the same bits are "
             "expected)")
    _, a = _fused_run(law, typical, fuse=True, strong=False)
    _, c = _fused_run(law, typical, fuse=False, strong=False)
    broken = int((~c["intact"]).sum())
    _require(np.array_equal(a["intact"], c["intact"]), law, "fused",
             f"the fused pass broke {int((~a['intact']).sum())} bonds, the unfused pipeline "
             f"{broken} ({int((a['intact'] != c['intact']).sum())} differ)")
    _, r = _fused_run(law, typical, fuse=False, strong=False, nudge=True)

    def error(x, name):
        scale = np.abs(c[name]).max()
        return float(np.abs(x[name] - c[name]).max() / scale) if scale > 0 else 0.0

    errs, sensitivity = {}, {}
    same = np.array_equal(r["intact"], c["intact"])
    for name in a:
        if name == "intact":
            continue
        errs[name] = error(a, name)
        sensitivity[name] = error(r, name) if same else 0.0
        bound = max(1e-12, 10 * sensitivity[name])
        _require(errs[name] <= bound, law, "fused", f"with bonds breaking, {name} of the fused "
                 f"pass differs from the unfused pipeline's by {errs[name]:.3g} of its largest "
                 f"value (tolerance {bound:.3g}: 1e-12, or 10 times the "
                 f"{sensitivity[name]:.3g} that a one-ulp nudge of the positions makes)")
    report.measured["fused"] = {"strong": "bit for bit", "broken bonds": broken,
                                "breaking max error": max(errs.values()),
                                "one-ulp sensitivity": max(sensitivity.values())}


def blows_up(make, law, dt, steps=1500, seed=0):
    """A fresh copy excited with small random velocities and spins run for
    ``steps``: True when the velocities grew 100-fold or went non-finite
    (tests/engine/test_timestep.py's criterion)."""
    from viscobond.engine import default_pipeline

    p, b = make()
    rng = np.random.default_rng(seed)
    scale = 1e-3 * np.sqrt(_stiffness(b)["k_a"].max() / p.mass.min()) * b.length_init.min()
    p.velocity = np.where(p.fixed_translation[:, None], 0, rng.normal(0, scale, (len(p), 3)))
    p.angular_velocity = np.where(p.fixed_rotation[:, None], 0,
                                  rng.normal(0, scale / p.radius.min(), (len(p), 3)))
    v0 = np.abs(p.velocity).max() + np.abs(p.angular_velocity * p.radius[:, None]).max()
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=law, breakage=False)
    try:
        scene.run(steps=steps, dt=dt, insist=True, progress=False)
    except NonFiniteError:
        return True
    v = np.abs(p.velocity).max() + np.abs(p.angular_velocity * p.radius[:, None]).max()
    return not v < 100 * v0


def _check_timestep(law, typical, report, steps=1500, iterations=6):
    from viscobond.engine import default_pipeline

    measured = {}
    for name, geometry in (("chain", chain), ("lattice", lattice)):
        p, b = geometry()
        w = np.sqrt(np.clip(modes(p, b), 0, None))
        w_min = w[w > 1e-6 * w[-1]][0]
        scales = Scales(w_min=w_min, w_max=w[-1], dt=2 / w[-1])

        def make():
            p, b = geometry()
            typical(b, scales)
            return p, b

        p, b = make()
        scene = Scene(p, b)
        scene.pipeline = default_pipeline(scene, law=law, breakage=False)
        estimate = critical_timestep(scene)
        dt = float(estimate)
        _require(not blows_up(make, law, dt, steps), law, "timestep",
                 f"the {name} blows up at critical_timestep = {dt:.6g} s ({estimate.branch} "
                 f"branch): the estimate is above the observed blow-up step")
        _require(blows_up(make, law, dt / 0.9, steps), law, "timestep",
                 f"the {name} is still stable at critical_timestep / 0.9 = {dt / 0.9:.6g} s: "
                 f"the estimate {dt:.6g} s ({estimate.branch} branch) is more than 10 % below "
                 f"the observed blow-up step")
        low, high = dt, dt / 0.9
        for _ in range(iterations):
            mid = 0.5 * (low + high)
            if blows_up(make, law, mid, steps):
                high = mid
            else:
                low = mid
        observed = 0.5 * (low + high)
        bound = float(estimate.unstable_above)
        _require(low <= bound * (1 + 1e-12), law, "timestep",
                 f"the {name} is stable at {low:.6g} s, above unstable_above = {bound:.6g} s "
                 f"({estimate.unstable_branch} branch): that bound is no certain instability")
        _require(blows_up(make, law, 1.02 * bound, steps), law, "timestep",
                 f"the {name} is stable at 1.02 unstable_above = {1.02 * bound:.6g} s "
                 f"({estimate.unstable_branch} branch)")
        measured[name] = {"estimate / observed": dt / observed, "branch": estimate.branch,
                          "estimate": dt, "observed": observed,
                          "unstable_above / observed": bound / observed}
    report.measured["timestep"] = measured


def check_law(law, *, material=None, elastic_columns=None, stored_energy=None, dissipated=None,
              checks=CHECKS) -> LawReport:
    """Run the bond-law contract (the module docstring) on ``law``.

    Parameters
    ----------
    law : BondLaw
        A bond law instance, built-in or a user's subclass.
    material : dict, optional
        Bond column -> value or callable ``(bonds, scales) -> value`` (see
        :class:`Scales`), set on every scene; default :data:`TYPICAL` for the
        columns the law reads.
    elastic_columns : dict, optional
        The law's elastic limit: columns (as for ``material``) set on top of
        the material, e.g. ``{"viscosity": float("inf")}``; ``{}`` for a law
        elastic as it is; None (default): no elastic limit, "energy" and the
        elastic-limit parts of "rest" and "objectivity" are skipped.
    stored_energy : callable, optional
        ``(ds, bonds) -> (time,)`` [J] in the elastic limit (default
        :func:`spring_energy`).
    dissipated : callable, optional
        ``(ds, bonds, dt) -> (time,)`` [J], the work of a dashpot left in the
        elastic limit (e.g. :func:`dashpot_work`); default none.
    checks : iterable of str
        Which of :data:`CHECKS` to run (default all).

    Returns
    -------
    LawReport
        What each check measured, and which were skipped and why.

    Raises
    ------
    AssertionError
        The first check the law fails, naming it and the numbers.
    """
    from viscobond.systems.bond_laws.base import BondLaw

    if not isinstance(law, BondLaw):
        raise TypeError(f"check_law: expected a bond law instance such as Maxwell(), got "
                        f"{law!r}")
    checks = tuple(checks)
    unknown = [c for c in checks if c not in CHECKS]
    if unknown:
        raise ValueError(f"check_law: unknown checks {unknown}; expected some of {CHECKS}")
    typical, elastic = _materials(law, material, elastic_columns)
    report = LawReport(repr(law))
    for name in CHECKS:
        if name not in checks:
            continue
        if name == "balance":
            _check_balance(law, typical, report)
        elif name == "rest":
            _check_rest(law, typical, elastic, report)
        elif name == "objectivity":
            _check_objectivity(law, typical, elastic, report)
        elif name == "energy":
            if elastic is None:
                report.skipped["energy"] = "no elastic limit declared (elastic_columns)"
                continue
            _check_energy(law, elastic, stored_energy or spring_energy, dissipated, report)
        elif name == "fused":
            _check_fused(law, typical, report)
        elif name == "timestep":
            _check_timestep(law, typical, report)
    if elastic is None and ({"rest", "objectivity"} & set(checks)):
        report.skipped.setdefault("elastic limit", "no elastic_columns: rest and objectivity "
                                  "ran in the typical material only")
    return report
