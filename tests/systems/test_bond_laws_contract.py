"""Contract tests every bond law passes (STYLE.md), run for every law class that
systems.bond_laws exports, each in its typical instances (both relaxation
updates where the law has the option):

1. loads balance: the bond loads on a free cluster sum to zero force and zero
   torque about the origin, and leapfrog keeps its momentum and angular
   momentum to 1e-12 over hundreds of steps;
2. zero at rest: a bonded cluster at rest stays at rest with an exactly zero
   state;
3. objectivity: a pre-loaded pair spun rigidly through a full turn keeps the
   magnitudes of its force and moment vectors (elastic limit) to 1e-10;
4. conservative in the elastic limit: the energy of a vibrating cluster
   stays in an O(dt^2) band with no drift;
5. the law's kernel (through its driver) equals its numpy twin.

Every law exported in ``systems.bond_laws.__all__`` is picked up. Its
material columns (``viscosity``, ``kelvin_young``, ``kelvin_viscosity``,
those it reads), elastic limit (those columns infinite) and stored energy
(|F|^2 / 2k of SPEC's springs) follow the defaults below unless
:data:`SPECS` says otherwise; its numpy twin (tests/reference.py, or here)
is named in SPECS: a law without one fails the twin test.

The scenes and drivers are those of the Maxwell tests, loaded from their
modules: the jittered cube of test_maxwell_dynamics (8 unequal spheres off
the origin, 18 oblique bonds with random radii and moduli), the pairs and
the RigidSpin driver of test_maxwell_analytic, the random bonded chain of
test_kernels_vs_numpy.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import numpy as np
import pytest

import reference as ref
import viscobond.systems.bond_laws as bond_laws
from viscobond.engine import Scene, every
from viscobond.studies.analysis import (
    angular_momentum,
    bond_stiffness,
    kinetic_energy,
    linear_momentum,
    stored_energy,
)
from viscobond.systems import BondForce, BondKinematics, Recorder
from viscobond.systems.bond_laws.base import RELAXATION, BondLaw

STATE = ("force_normal", "force_tangential", "moment_normal", "moment_tangential")
#: material columns a law may read beyond SPEC's (radius, young, poisson, L_init)
MATERIAL = ("viscosity", "kelvin_young", "kelvin_viscosity")


def _sibling(name):
    """A test module next to this one, by path (tests/systems/ is no package)."""
    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"_contract_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


dynamics = _sibling("test_maxwell_dynamics")
analytic = _sibling("test_maxwell_analytic")
kernels = _sibling("test_kernels_vs_numpy")


# -- what each law needs ---------------------------------------------------------
@dataclass(frozen=True)
class Scales:
    """Time scales of a scene: its slowest and fastest elastic deformation
    modes [rad/s] and the time step [s] of the run."""

    w_min: float
    w_max: float
    dt: float


def _columns(values):
    """A material factory: set each named column to value(bonds, scales)."""

    def apply(bonds, scales):
        for name, value in values.items():
            setattr(bonds, name, np.broadcast_to(value(bonds, scales), len(bonds)))

    return apply


def increments(bonds):
    """(dd_n, dd_t, dphi_n, dphi_t) of the bonds' last kinematics update."""
    return tuple(getattr(bonds, f"increment_{k}") for k in ("normal", "tangential", "twist",
                                                            "bend"))


def spring_energy(ds, bonds):
    """SPEC's springs: |F_n|^2 / 2 k_a + |F_t|^2 / 2 k_s + moments (studies.analysis)."""
    return stored_energy(ds, bonds).values


def strain_energy(tangential):
    """Energy of a bond whose normal force follows the total strain
    s = |r_c| - d_init (k_a s^2 / 2, from the recorded positions) and whose
    tangential spring force is the recorded column ``tangential``."""

    def energy(ds, bonds):
        k = bond_stiffness(bonds)
        x = ds.position.values
        s = np.linalg.norm(x[:, bonds.j] - x[:, bonds.i], axis=-1) - bonds.distance_init
        square = lambda name: np.einsum("tbx,tbx->tb", ds[name].values, ds[name].values)
        per_bond = (k["k_a"] * s**2 / 2 + square(tangential) / (2 * k["k_s"])
                    + square("moment_tangential") / (2 * k["k_b"])
                    + square("moment_normal") / (2 * k["k_tor"]))
        return per_bond.sum(axis=1)

    return energy


def dashpot_work(ds, bonds, dt):
    """Work done on the Kelvin-Voigt dashpot c = eta A / L_init since the
    first sample: its force c dd / dt over each step's increments dd."""
    c = bonds.viscosity * np.pi * bonds.radius**2 / bonds.length_init
    dd2 = sum(np.einsum("tbx,tbx->tb", ds[n].values, ds[n].values)
              for n in ("increment_normal", "increment_tangential"))
    return np.concatenate([[0.0], np.cumsum((dd2[1:] * c).sum(axis=1) / dt)])


def maxwell_twin(law, bonds, particles, before, dt):
    new = ref.maxwell(tuple(before[c] for c in STATE), bonds.frame_rotation, bonds.normal,
                      increments(bonds),
                      bonds.radius, bonds.young, bonds.poisson, bonds.viscosity,
                      bonds.length_init, dt, law.relaxation == "exponential",
                      law.relax_moments)
    return dict(zip(STATE, new))


def elastic_twin(dashpot):
    """Twin of Elastic (dashpot False) and KelvinVoigt (True), from their
    docstrings: the tangential spring S_t and the moments are the elastic
    limit of Maxwell (tests/reference.py, viscosity inf), the normal force
    k_n A / L_init (|r_c| - d_init) n, and the dashpot eta A / L_init dd / dt
    (none at dt = 0) on F_n and F_t = S_t + dashpot."""

    def twin(law, bonds, particles, before, dt):
        incs = increments(bonds)
        nb = len(bonds)
        _, S_t, M_n, M_t = ref.maxwell(
            (before["force_normal"], before["spring_tangential"], before["moment_normal"],
             before["moment_tangential"]), bonds.frame_rotation, bonds.normal, incs,
            bonds.radius, bonds.young, bonds.poisson, np.full(nb, np.inf), bonds.length_init, dt)
        x = particles.position
        stretch = np.linalg.norm(x[bonds.j] - x[bonds.i], axis=1) - bonds.distance_init
        area = np.pi * bonds.radius**2
        k = bonds.young * area / bonds.length_init
        c = (bonds.viscosity * area / bonds.length_init / dt if dashpot and dt > 0
             else np.zeros(nb))[:, None]
        return {"force_normal": (k * stretch)[:, None] * bonds.normal + c * incs[0],
                "force_tangential": S_t + c * incs[1], "moment_normal": M_n,
                "moment_tangential": M_t, "spring_tangential": S_t}

    return twin


def burgers_twin(law, bonds, particles, before, dt):
    state, kelvin = ref.burgers(tuple(before[c] for c in STATE),
                                (before["kelvin_normal"], before["kelvin_tangential"]),
                                bonds.frame_rotation, bonds.normal, increments(bonds),
                                bonds.radius, bonds.young, bonds.poisson, bonds.viscosity,
                                bonds.kelvin_young, bonds.kelvin_viscosity, bonds.length_init,
                                dt, law.relaxation == "exponential")
    return {**dict(zip(STATE, state)), "kelvin_normal": kelvin[0],
            "kelvin_tangential": kelvin[1]}


#: Default material of a law's typical and elastic-limit instances, per column
#: it reads: relaxation over 5 periods of the slowest mode (w tau = 5 ... 50),
#: a Kelvin arm as stiff as the Maxwell spring retarding over 2; elastic: all inf.
TYPICAL = {"viscosity": lambda b, s: b.young * 5 / s.w_min,
           "kelvin_young": lambda b, s: b.young,
           "kelvin_viscosity": lambda b, s: b.young * 2 / s.w_min}
ELASTIC = {name: (lambda b, s: np.inf) for name in MATERIAL}

#: Where a law differs from the defaults.
SPECS = {
    "Maxwell": {"twin": maxwell_twin},
    "Elastic": {"stored": strain_energy("force_tangential"), "twin": elastic_twin(False)},
    "KelvinVoigt": {
        # the dashpot c = eta A / L_init damps mode w by zeta = w eta / (2 E):
        # 0.2 at w_max keeps leapfrog (explicit dashpot) stable at 0.3 dt_crit
        "typical": {"viscosity": lambda b, s: b.young * 0.4 / s.w_max},
        # it must stay finite: eta = 1e-12 E dt adds 1e-12 of the spring's
        # increment per step (the energy test bounds its work)
        "elastic": {"viscosity": lambda b, s: b.young * 1e-12 * s.dt},
        "stored": strain_energy("spring_tangential"),
        "dissipated": dashpot_work,
        "twin": elastic_twin(True),
    },
    # the elastic limit: Maxwell's arm elastic, the Kelvin spring rigid (its
    # dashpot then never moves; the docstring: "Maxwell to the bit")
    "Burgers": {"elastic": {"kelvin_viscosity": TYPICAL["kelvin_viscosity"]},
                "twin": burgers_twin},
}


@dataclass
class Case:
    """A law instance and what the contract tests need to know about it."""

    law: BondLaw
    typical: Callable      # (bonds, Scales): its usual material columns
    elastic: Callable      # (bonds, Scales): its elastic limit
    stored: Callable       # (ds, bonds) -> (time,) stored energy, elastic limit
    dissipated: Callable | None  # (ds, bonds, dt) -> (time,) work of a dashpot left in it
    twin: Callable | None  # (law, bonds, particles, before, dt) -> {column: new value}

    @property
    def recorded(self):
        """The law's state columns, as Recorder names."""
        return tuple(c.split(".")[1] for c in self.law.state)


def law_classes():
    return [obj for name in bond_laws.__all__ if isinstance(obj := getattr(bond_laws, name), type)
            and issubclass(obj, BondLaw) and obj is not BondLaw]


def instances(cls):
    """The typical instances: one per relaxation update where there is the option."""
    if "relaxation" in cls.options:
        return [(f"{cls.__name__}-{mode}", cls(relaxation=mode)) for mode in RELAXATION]
    return [(cls.__name__, cls())]


def case_of(cls, law):
    spec = SPECS.get(cls.__name__, {})
    reads = {c.split(".")[1] for c in cls.reads}
    pick = lambda defaults, own: _columns({n: own.get(n, defaults[n]) for n in MATERIAL
                                           if n in reads})
    return Case(law, pick(TYPICAL, spec.get("typical", {})), pick(ELASTIC, spec.get("elastic", {})),
                spec.get("stored", spring_energy), spec.get("dissipated"),
                spec.get("twin"))


CASES = [pytest.param((cls, law), id=name) for cls in law_classes()
         for name, law in instances(cls)]


@pytest.fixture(params=CASES)
def case(request):
    """A factory's product: a fresh law instance and its needs."""
    cls, law = request.param
    return case_of(cls, type(law)(**law.parameters()))


@pytest.fixture
def cube():
    """Factory: the jittered cube, its law's material applied, and its scales."""

    def make(case, seed, elastic=False, fraction=0.3):
        p, b, rng = dynamics.bonded_cube(seed)
        w = dynamics.frequencies(p, b)  # elastic modes, viscosity plays no part
        scales = Scales(w_min=w[6], w_max=w[-1], dt=fraction * 2 / w[-1])
        (case.elastic if elastic else case.typical)(b, scales)
        return p, b, rng, scales

    return make


def test_every_exported_law_is_covered():
    """The parametrisation really picks up the laws (and both updates)."""
    names = {p.id for p in CASES}
    assert {"Maxwell-explicit", "Maxwell-exponential", "Elastic", "KelvinVoigt"} <= names
    assert len(names) == sum(len(instances(cls)) for cls in law_classes())


# -- 1. loads balance -------------------------------------------------------------------
def test_loads_balance_and_momentum_is_conserved(case, cube):
    """The cube tumbling (600 rad/s), drifting, vibrating and (typical
    material) dissipating, no external load, 500 steps of 0.3 dt_crit. Every
    step the bond loads on the particles sum to zero force and zero torque
    about the origin (the cube sits ~5 mm off it) to round-off, relative to
    the sums of their magnitudes; leapfrog then keeps sum m v and
    sum m x_k x v_{k-1/2} + I w_{k-1/2} to 1e-12."""
    p, b, rng, scales = cube(case, seed=2)
    dynamics.excite(p, rng, spin=600.0)
    p.velocity = p.velocity + [0.1, -0.05, 0.02]
    ds = dynamics.run(p, b, case.law, scales.dt, 500,
                      columns=("position", "velocity", "angular_velocity", "force", "torque",
                               *STATE))
    # step 0 (the unloaded state at creation) has no load to balance
    f, m, x = ds.force.values[1:], ds.torque.values[1:], ds.position.values[1:]
    moment = np.cross(x, f) + m
    scale_f = np.abs(f).sum(axis=(1, 2))
    scale_m = (np.linalg.norm(x, axis=-1) * np.linalg.norm(f, axis=-1)
               + np.linalg.norm(m, axis=-1)).sum(axis=1)
    net_f = np.abs(f.sum(axis=1)).max(axis=1) / scale_f
    net_m = np.abs(moment.sum(axis=1)).max(axis=1) / scale_m
    P, L = linear_momentum(ds, p).values, angular_momentum(ds, p).values
    drift_P = np.abs(P - P[0]).max() / np.linalg.norm(P[0])
    drift_L = np.abs(L - L[0]).max() / np.linalg.norm(L[0])
    print(f"{case.law!r}: net force {net_f.max():.1e}, net torque {net_m.max():.1e}, "
          f"momentum drift {drift_P:.1e}, angular {drift_L:.1e}")
    assert net_f.max() <= 1e-14 and net_m.max() <= 1e-14, (net_f.max(), net_m.max())
    assert drift_P <= 1e-12 and drift_L <= 1e-12, (drift_P, drift_L)
    # not vacuous: every bond loaded in every mode, and the cube turned
    for name in STATE:
        assert np.linalg.norm(ds[name].values[-1], axis=-1).min() > 0, name
    x = ds.position.values
    rc = x[:, b.j] - x[:, b.i]
    n = rc / np.linalg.norm(rc, axis=-1, keepdims=True)
    assert np.arccos(np.clip(np.sum(n[0] * n[-1], axis=-1), -1, 1)).min() > 0.1


# -- 2. zero at rest ----------------------------------------------------------------------
@pytest.mark.parametrize("elastic", [False, True], ids=["typical", "elastic-limit"])
def test_a_scene_at_rest_stays_at_rest(case, cube, elastic):
    """The unloaded cube at rest, 50 steps of the default pipeline: every
    state column of the law stays exactly zero, no force or torque reaches
    a particle, no particle moves by a single bit."""
    p, b, _, scales = cube(case, seed=3, elastic=elastic)
    x0 = p.position.copy()
    ds = dynamics.run(p, b, case.law, scales.dt, 50,
                      columns=("position", "velocity", "angular_velocity", "force", "torque",
                               *case.recorded))
    for name in (*case.recorded, "force", "torque", "velocity", "angular_velocity"):
        assert not np.any(ds[name].values), name
    assert np.array_equal(ds.position.values, np.broadcast_to(x0, ds.position.shape))
    assert np.array_equal(p.position, x0)


# -- 3. objectivity -----------------------------------------------------------------------
@pytest.mark.parametrize("geometry", list(analytic.GEOMETRIES))
def test_preloaded_pair_spun_rigidly_keeps_its_magnitudes(case, geometry):
    """A pair (test_maxwell_analytic's) in the law's elastic limit is loaded
    in one step by a prescribed motion: stretch x0 = 1e-4 d along n, a shear
    offset x0 / 2 along t1, opposite spins bending it by 1e-4 rad about t2
    and twisting it by 1e-4 rad about n. Then, a new scene on the same tables
    (its step 0 sees no increment), RigidSpin turns the pair rigidly through
    a full turn about an oblique axis through a point off the pair, drifting,
    with positions on the exact circle every step: each of |F_n|, |F_t|,
    |M_n|, |M_t| keeps its value to 1e-10, F_n and M_n stay along n, F_t and
    M_t normal to it."""
    dt, steps = analytic.DT, 720
    pair = analytic.Pair(**analytic.GEOMETRIES[geometry])
    scene = pair.scene(viscosity=np.inf)
    p, b = scene.particles, scene.bonds
    w0 = math.sqrt(pair.k_a / p.mass[1])
    case.elastic(b, Scales(w_min=w0, w_max=w0, dt=dt))
    x0, angle = 1e-3 * pair.d, 1e-3
    v = np.array([np.zeros(3), x0 * (pair.n + 0.5 * pair.t1) / dt])
    spin = angle * (pair.t2 + pair.n) / (2 * dt)
    scene.pipeline = [BondKinematics(), BondForce(case.law),
                      analytic.step_then_hold(v, np.array([spin, -spin]))]
    scene.run(steps=2, dt=dt)  # state 1 carries the load; the positions are then held

    turn = analytic.RigidSpin(p.position.copy(), centre=(1e-3, -2e-3, 0.5e-3),
                              axis=(0.4, 0.7, -0.59), rate=2 * math.pi / (steps * dt),
                              drift=(0.01, 0.0, -0.02))
    spun = Scene(p, b)
    spun.pipeline = [BondKinematics(), BondForce(case.law),
                     Recorder(every(1), *STATE, "normal"), turn]
    ds = spun.run(steps=steps + 1, dt=dt)
    n = ds.normal.values[:, 0]
    assert abs(np.einsum("i,i", n[-1], n[0]) - 1) < 1e-12  # a full turn
    errs = {}
    for name in STATE:
        vec = ds[name].values[:, 0]
        mag = np.linalg.norm(vec, axis=1)
        assert mag[0] > 0, name  # every mode loaded
        errs[name] = np.max(np.abs(mag / mag[0] - 1))
        along = np.abs(np.einsum("ki,ki->k", vec, n)) / mag
        if name in ("force_normal", "moment_normal"):
            assert np.max(np.abs(along - 1)) <= 1e-12, name
        else:
            assert np.max(along) <= 1e-12, name
    print(f"{case.law!r} {geometry}: " + ", ".join(f"{k} {v:.1e}" for k, v in errs.items()))
    assert max(errs.values()) <= 1e-10, errs


# -- 4. energy in the elastic limit ----------------------------------------------------
def elastic_energy(case, cube, fraction, steps):
    """Total energy (synchronised kinetic + the law's stored + dissipated)
    of the excited elastic cube, relative to the initial one, and the
    dissipated part relative to it."""
    p, b, rng, scales = cube(case, seed=5, elastic=True, fraction=fraction)
    dynamics.excite(p, rng)
    extra = tuple(n for n in case.recorded if n not in STATE)
    ds = dynamics.run(p, b, case.law, scales.dt, steps,
                      columns=(*dynamics.STATE, *extra, "increment_normal",
                               "increment_tangential"))
    kinetic = kinetic_energy(ds, p)
    k = len(kinetic)
    assert np.array_equal(kinetic.time.values, ds.time.values[:k])
    lost = np.zeros(k) if case.dissipated is None else case.dissipated(ds, b, scales.dt)[:k]
    total = kinetic.values + case.stored(ds, b)[:k] + lost
    return total / total[0], lost / total[0]


def test_energy_is_conserved_in_the_elastic_limit(case, cube):
    """The vibrating elastic cube (random velocities and spins, no rigid
    part), 3000 steps of 0.2 dt_crit and 6000 of 0.1 dt_crit (the same end
    time, ~27 periods of the slowest mode, ~190 of the fastest): the total energy stays in a band
    that is O(dt^2) (halving dt divides it by 3.5 ... 4.5) and does not
    drift (the means of the first and last tenth differ by less than a
    fifth of the band). A dashpot left in the elastic limit (Kelvin-Voigt's)
    is counted in, and its work must be below 1e-3 of the band."""
    bands = []
    for fraction, steps in ((0.2, 3000), (0.1, 6000)):
        E, lost = elastic_energy(case, cube, fraction, steps)
        band = E.max() - E.min()
        tenth = len(E) // 10
        drift = E[-tenth:].mean() - E[:tenth].mean()
        assert abs(drift) < 0.2 * band, (drift, band)
        assert lost[-1] <= 1e-3 * band, (lost[-1], band)
        bands.append(band)
        print(f"{case.law!r} {fraction} dt_crit: band {band:.2e}, drift {drift:+.1e}, "
              f"dashpot work {lost[-1]:.1e}")
    assert 3.5 < bands[0] / bands[1] < 4.5, bands
    assert bands[0] > 1e-6  # the coarse run does show its O(dt^2) band


# -- 5. kernel and numpy twin -----------------------------------------------------------
@pytest.mark.parametrize("seed, dt", [(1, 0.0), (2, 3e-7), (3, 1e-5), (4, 8e-5)])
def test_kernel_matches_its_numpy_twin(case, seed, dt):
    """test_kernels_vs_numpy's random chain (polydisperse, oblique, random
    velocities, spins, previous normals and pre-loaded states), its centres
    moved off their bonding distance, every state column of the law and its
    material columns random but for three bonds in its elastic limit, one
    bond broken: one update through the law's
    driver (``law.update``) against the twin, to 1e-12 of each column's
    largest value; the broken bond's state is untouched. dt = 0 is step 0."""
    if case.twin is None:
        pytest.fail(f"{case.law!r} has no numpy twin: add one to tests/reference.py "
                    f"(or to SPECS here)")
    p, b, rng = kernels.random_bonded(seed)
    p.position = p.position + rng.normal(0, 2e-5, p.position.shape)
    random = {name: (b.young * rng.uniform(1e-5, 1e-3, len(b)) if "viscosity" in name
                     else b.young * rng.uniform(0.5, 2.0, len(b))) for name in MATERIAL}
    case.elastic(b, Scales(w_min=1e4, w_max=1e6, dt=1e-6))
    limit = np.arange(len(b)) < 3  # three bonds in the law's elastic limit
    for name in MATERIAL:
        if f"bonds.{name}" in case.law.reads:
            setattr(b, name, np.where(limit, getattr(b, name), random[name]))
    for name in case.recorded:
        scale = {"force": 1e-2, "moment": 1e-6, "kelvin": 1e-8, "spring": 1e-2}[
            name.split("_")[0]]  # N, N m, m (a Kelvin arm's deformation), N
        value = rng.normal(0, scale, (len(b), 3))
        if name.startswith("kelvin"):  # a rigid Kelvin spring does not deform
            value[np.isinf(b.kelvin_young)] = 0.0
        setattr(b, name, value)
    case.law.check(b)
    kernels.run_kinematics(p, b, dt)
    b.intact = np.arange(len(b)) != 5
    before = {name: getattr(b, name).copy() for name in case.recorded}
    want = case.twin(case.law, b, p, before, dt)
    view = SimpleNamespace(bonds=b, particles=p, last_dt=dt)
    assert case.law.update(view) == -1
    assert set(want) == set(case.recorded)
    for name in case.recorded:
        got = getattr(b, name)
        assert np.array_equal(got[5], before[name][5]), name
        kernels.close(np.delete(got, 5, axis=0), np.delete(want[name], 5, axis=0))
