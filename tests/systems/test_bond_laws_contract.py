"""Contract tests every bond law passes (STYLE.md), run for every law class that
systems.bond_laws exports, each in its typical instances (every relaxation
update where the law has the option, each with and without relaxing the
moments where it has that option).

Checks 1-6 are the public contract, :func:`viscobond.testing.check_law`
(its module docstring says what each runs and asserts), called here with each
law's declarations:

1. loads balance: the bond loads on a free tumbling cluster sum to zero force
   and zero torque about the origin (1e-14), and leapfrog keeps its momentum
   and angular momentum to 1e-12 over 500 steps;
2. zero at rest: a bonded cluster at rest stays at rest with an exactly zero
   state (typical material and elastic limit);
3. objectivity: a pre-loaded pair spun rigidly through a full turn is, in the
   bond frame, the held pair: every state vector to 1e-10 (so its magnitude,
   constant in the elastic limit), along n or across it to 1e-12;
4. conservative in the elastic limit: the energy of a vibrating cluster
   stays in an O(dt^2) band with no drift;
5. fused equals unfused where the plan fuses the law (Maxwell): the same
   bits without breakage, the same bonds broken and round-off with it;
6. the time-step estimate: critical_timestep is not above the observed
   blow-up step and within 10 % of it, on a chain and a lattice.

And here:

7. the law's kernel (through its driver) equals its numpy twin.

Every law exported in ``systems.bond_laws.__all__`` is picked up. Its
material columns (``viscosity``, ``kelvin_young``, ``kelvin_viscosity``,
those it reads) follow check_law's defaults (viscobond.testing.TYPICAL), its
elastic limit is those columns infinite and its stored energy SPEC's springs
(|F|^2 / 2k), unless :data:`SPECS` says otherwise; its numpy twin
(tests/reference.py, or here) is named in SPECS: a law without one fails the
twin test.

The twin test's scene is the random bonded chain of test_kernels_vs_numpy.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import numpy as np
import pytest

import reference as ref
import viscobond.systems.bond_laws as bond_laws
from viscobond.systems.bond_laws import Maxwell
from viscobond.systems.bond_laws.base import MAXWELL_RELAXATION, BondLaw
from viscobond.testing import (CHECKS, TYPICAL, Scales, check_law, dashpot_work, spring_energy,
                               strain_energy)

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


kernels = _sibling("test_kernels_vs_numpy")
burgers_tests = _sibling("test_burgers")


# -- the numpy twins ---------------------------------------------------------------
def increments(bonds):
    """(dd_n, dd_t, dphi_n, dphi_t) of the bonds' last kinematics update."""
    return tuple(getattr(bonds, f"increment_{k}") for k in ("normal", "tangential", "twist",
                                                            "bend"))


def maxwell_twin(law, bonds, particles, before, dt):
    """tests/reference.maxwell; the trapezoidal rule (a = (1 - z / 2) / (1 + z / 2),
    g = 1 / (1 + z / 2), z = dt / tau) from its two linear parts, the state
    carried with T (no increment) and the elastic increments k dd (no state),
    both from reference.maxwell in the elastic limit."""
    state = tuple(before[c] for c in STATE)
    args = (bonds.frame_rotation, bonds.normal)
    material = (bonds.radius, bonds.young, bonds.poisson)
    if law.relaxation != "trapezoidal":
        new = ref.maxwell(state, *args, increments(bonds), *material, bonds.viscosity,
                          bonds.length_init, dt, law.relaxation == "exponential",
                          law.relax_moments)
        return dict(zip(STATE, new))
    elastic = np.full(len(bonds), np.inf)
    zero = tuple(np.zeros_like(s) for s in state)
    carried = ref.maxwell(state, *args, zero, *material, elastic, bonds.length_init, dt)
    elastic_increment = ref.maxwell(zero, *args, increments(bonds), *material, elastic,
                                    bonds.length_init, dt)
    kn, kt = bonds.young, bonds.young / (2 * (1 + bonds.poisson))

    def factors(k):
        with np.errstate(divide="ignore"):
            z = dt * k / bonds.viscosity
        g = 1 / (1 + z / 2)
        return ((1 - z / 2) * g)[:, None], g[:, None]

    (an, gn), (at, gt) = factors(kn), factors(kt)
    one = (np.ones_like(an), np.ones_like(an))
    (amn, gmn), (amt, gmt) = ((at, gt), (an, gn)) if law.relax_moments else (one, one)
    return {name: a * s + g * d for name, a, g, s, d in zip(
        STATE, (an, at, amn, amt), (gn, gt, gmn, gmt), carried, elastic_increment)}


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
    """tests/reference.burgers, and with relax_moments the moments of
    test_burgers.moments_twin."""
    args = (bonds.frame_rotation, bonds.normal, increments(bonds), bonds.radius, bonds.young,
            bonds.poisson, bonds.viscosity, bonds.kelvin_young, bonds.kelvin_viscosity,
            bonds.length_init, dt, law.relaxation == "exponential")
    state, kelvin = ref.burgers(tuple(before[c] for c in STATE),
                                (before["kelvin_normal"], before["kelvin_tangential"]), *args)
    out = {**dict(zip(STATE, state)), "kelvin_normal": kelvin[0],
           "kelvin_tangential": kelvin[1]}
    if law.relax_moments:
        (M_n, M_t), (x_w, x_b) = burgers_tests.moments_twin(
            (before["moment_normal"], before["moment_tangential"]),
            (before["kelvin_twist"], before["kelvin_bend"]), *args)
        out.update(moment_normal=M_n, moment_tangential=M_t, kelvin_twist=x_w, kelvin_bend=x_b)
    return out


# -- what each law declares -----------------------------------------------------------
#: Where a law differs from the defaults: "typical" (check_law's ``material``
#: for the columns named), "elastic" (``elastic_columns``, set on top of the
#: material; default every material column it reads infinite), "stored",
#: "dissipated" (``stored_energy``, ``dissipated``) and its numpy "twin".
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
    "Burgers": {"elastic": {"viscosity": np.inf, "kelvin_young": np.inf},
                "twin": burgers_twin},
}


@dataclass
class Case:
    """A law instance and what the contract needs to know about it."""

    law: BondLaw
    material: dict          # check_law's material: column -> value or (bonds, scales) -> value
    elastic: dict           # its elastic_columns
    stored: Callable        # (ds, bonds) -> (time,) stored energy, elastic limit
    dissipated: Callable | None  # (ds, bonds, dt) -> (time,) work of a dashpot left in it
    twin: Callable | None   # (law, bonds, particles, before, dt) -> {column: new value}

    @property
    def recorded(self):
        """The law's state columns, as Recorder names."""
        return tuple(c.split(".")[1] for c in self.law.state)

    def options(self):
        """check_law's keywords for this law."""
        return dict(material=self.material, elastic_columns=self.elastic,
                    stored_energy=self.stored, dissipated=self.dissipated)

    def apply(self, bonds, scales, elastic=False):
        """Set the law's material columns (and, ``elastic``, its limit)."""
        columns = {**self.material, **(self.elastic if elastic else {})}
        for name, value in columns.items():
            v = value(bonds, scales) if callable(value) else value
            setattr(bonds, name, np.broadcast_to(v, len(bonds)))


def law_classes():
    return [obj for name in bond_laws.__all__ if isinstance(obj := getattr(bond_laws, name), type)
            and issubclass(obj, BondLaw) and obj is not BondLaw]


def _accepts(cls, mode):
    try:
        cls(relaxation=mode)
    except ValueError:
        return False
    return True


def instances(cls):
    """The typical instances: one per relaxation update the law accepts,
    each with relax_moments False and True where it has that option."""
    modes = ([m for m in MAXWELL_RELAXATION if _accepts(cls, m)]
             if "relaxation" in cls.options else [None])
    flags = [False, True] if "relax_moments" in cls.options else [False]
    out = []
    for mode in modes:
        for flag in flags:
            kwargs = ({} if mode is None else {"relaxation": mode}) | (
                {"relax_moments": True} if flag else {})
            name = "-".join([cls.__name__] + ([mode] if mode else [])
                            + (["relax-moments"] if flag else []))
            out.append((name, cls(**kwargs)))
    return out


def case_of(cls, law):
    spec = SPECS.get(cls.__name__, {})
    reads = {c.split(".")[1] for c in cls.reads}
    material = {n: spec.get("typical", {}).get(n, TYPICAL[n]) for n in MATERIAL if n in reads}
    elastic = spec.get("elastic", {n: np.inf for n in MATERIAL if n in reads})
    return Case(law, material, elastic, spec.get("stored", spring_energy),
                spec.get("dissipated"), spec.get("twin"))


CASES = [pytest.param((cls, law), id=name) for cls in law_classes()
         for name, law in instances(cls)]


@pytest.fixture(params=CASES)
def case(request):
    """A factory's product: a fresh law instance and its needs."""
    cls, law = request.param
    return case_of(cls, type(law)(**law.parameters()))


def contract(case, *checks):
    """check_law on the case's law, only ``checks``; prints its report."""
    report = check_law(case.law, checks=checks, **case.options())
    print(report)
    return report


def test_every_exported_law_is_covered():
    """The parametrisation really picks up the laws (and every update)."""
    names = {p.id for p in CASES}
    assert {"Maxwell-explicit", "Maxwell-exponential", "Maxwell-trapezoidal",
            "Maxwell-exponential-relax-moments", "Burgers-explicit", "Burgers-exponential",
            "Burgers-explicit-relax-moments", "Burgers-exponential-relax-moments", "Elastic",
            "KelvinVoigt"} <= names
    assert len(names) == sum(len(instances(cls)) for cls in law_classes())
    assert set(CHECKS) == {"balance", "rest", "objectivity", "energy", "fused", "timestep"}


# -- 1-6. the public contract -----------------------------------------------------------
def test_loads_balance_and_momentum_is_conserved(case):
    """check_law's "balance": the cube tumbling (600 rad/s), drifting,
    vibrating and (typical material) dissipating, 500 steps of 0.3 dt_crit:
    every step the loads sum to zero force and torque about the origin within
    1e-14 of the sums of their magnitudes; leapfrog keeps sum m v and
    sum m x_k x v_{k-1/2} + I w_{k-1/2} to 1e-12."""
    measured = contract(case, "balance").measured["balance"]
    assert measured["net_force"] <= 1e-14 and measured["net_torque"] <= 1e-14
    assert measured["momentum_drift"] <= 1e-12 and measured["angular_momentum_drift"] <= 1e-12


def test_a_scene_at_rest_stays_at_rest(case):
    """check_law's "rest": the unloaded cube at rest, 50 steps of the default
    pipeline, typical material and elastic limit: every state column of the
    law stays exactly zero, no force or torque reaches a particle, no
    particle moves by a single bit."""
    assert set(contract(case, "rest").measured["rest"]) == {"typical", "elastic-limit"}


def test_preloaded_pair_spun_rigidly_is_the_held_pair_in_the_bond_frame(case):
    """check_law's "objectivity", on test_maxwell_analytic's two pairs, in the
    typical material and the elastic limit: loaded in one step by a
    prescribed motion (stretch 1e-3 d along n, a shear offset of half that,
    opposite spins bending it by 1e-3 rad about t2 and twisting it by 1e-3
    rad about n), then held or, a new scene on the same tables, turned
    rigidly through a full turn about an oblique axis through a point off
    the pair, drifting, positions on the exact circle: every state vector
    R^T v_spun = v_held to 1e-10 (so each magnitude, constant in the elastic
    limit, kept to 1e-10), F_n and M_n along n and F_t and M_t off it to
    1e-12."""
    measured = contract(case, "objectivity").measured["objectivity"]
    assert len(measured) == 4 and max(measured.values()) <= 1e-10


def test_energy_is_conserved_in_the_elastic_limit(case):
    """check_law's "energy": the vibrating elastic cube, 3000 steps of
    0.2 dt_crit and 6000 of 0.1 dt_crit (~27 periods of the slowest mode,
    ~190 of the fastest): the total energy stays in a band that is O(dt^2)
    (halving dt divides it by 3.5 ... 4.5) and does not drift (the means of
    the first and last tenth differ by less than a fifth of the band). A
    dashpot left in the elastic limit (Kelvin-Voigt's) is counted in, and its
    work must be below 1e-3 of the band."""
    measured = contract(case, "energy").measured["energy"]
    assert 3.5 < measured["band ratio"] < 4.5 and measured["band 0.2"] > 1e-6


def test_fused_pass_is_the_unfused_pipeline(case):
    """check_law's "fused": where the plan fuses the law (Maxwell, every
    update and relax_moments), the fused pass and the unfused pipeline on a
    jittered block give the same bits without breakage, and with bonds
    breaking the same bonds broken and states within 1e-12."""
    report = contract(case, "fused")
    if isinstance(case.law, Maxwell):
        assert "fused" not in report.skipped, report.skipped
        assert report.measured["fused"]["broken bonds"] > 0  # the breaking run breaks bonds
    else:
        assert "fused" in report.measured or "fused" in report.skipped


def test_time_step_estimate_is_within_ten_percent_below_the_blow_up(case):
    """check_law's "timestep": on test_timestep's clamped chain and free
    lattice in the law's typical material, critical_timestep is stable and
    estimate / 0.9 blows up (the estimate within 10 % below the observed
    blow-up step), and unstable_above is a certain instability."""
    measured = contract(case, "timestep").measured["timestep"]
    for scene in ("chain", "lattice"):
        assert 0.9 <= measured[scene]["estimate / observed"] <= 1.0, (scene, measured[scene])


# -- 7. kernel and numpy twin -----------------------------------------------------------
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
    case.apply(b, Scales(w_min=1e4, w_max=1e6, dt=1e-6), elastic=True)
    limit = np.arange(len(b)) < 3  # three bonds in the law's elastic limit
    for name in MATERIAL:
        if f"bonds.{name}" in case.law.reads:
            setattr(b, name, np.where(limit, getattr(b, name), random[name]))
    for name in case.recorded:
        scale = {"force": 1e-2, "moment": 1e-6, "kelvin": 1e-8, "spring": 1e-2}[
            name.split("_")[0]]  # N, N m, m or rad (a Kelvin arm's deformation), N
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
