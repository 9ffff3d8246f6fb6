"""viscobond.testing.check_law on users' laws: one written from scratch on
Maxwell's kernel passes the whole contract; laws each broken in one way fail
the check that is about that, with an AssertionError naming the law, the
check and the numbers; the options are validated. (The built-in laws run the
contract in tests/systems/test_bond_laws_contract.py.)"""

import numpy as np
import pytest

from viscobond.systems.bond_laws import Maxwell
from viscobond.systems.bond_laws.base import (KINEMATICS, MATERIAL, MAXWELL_RELAXATION, BondLaw,
                                              explicit_relaxation, relaxation_mode)
from viscobond.systems.kernels.bond_laws.maxwell import maxwell
from viscobond.testing import CHECKS, LawReport, check_law

INF = {"viscosity": np.inf}


class MyMaxwell(BondLaw):
    """A user's law, outside the package and no Maxwell subclass (so the plan
    does not fuse it): Maxwell's kernel behind the BondLaw contract."""

    reads = (*MATERIAL, "bonds.viscosity", *KINEMATICS)
    options = ("relaxation",)

    def __init__(self, relaxation="exponential"):
        self._mode = relaxation_mode("MyMaxwell", relaxation, MAXWELL_RELAXATION)
        self.relaxation = relaxation

    def timestep_limits(self, bonds):
        if self.relaxation != "explicit":
            return ()
        E, G = self.moduli(bonds)
        return (explicit_relaxation(bonds, E / bonds.viscosity, G / bonds.viscosity),)

    def frame(self, b):
        return b.frame_rotation

    def update(self, view):
        b = view.bonds
        return maxwell(b.radius, b.young, b.poisson, b.viscosity, b.length_init, b.intact,
                       b.normal, self.frame(b), b.increment_normal, b.increment_tangential,
                       b.increment_twist, b.increment_bend, b.force_normal, b.force_tangential,
                       b.moment_normal, b.moment_tangential, view.last_dt, self._mode, False)


class Skewed(MyMaxwell):
    """Broken: part of F_t leaks into F_n, which then leaves the bond axis
    (its torque about the particles is no longer balanced)."""

    def update(self, view):
        bad = super().update(view)
        b = view.bonds
        b.force_normal[:] += 1e-3 * b.force_tangential
        return bad


class Unturned(MyMaxwell):
    """Broken: the state is not carried with the bond frame (T = I)."""

    def frame(self, b):
        return np.ascontiguousarray(np.broadcast_to(np.eye(3), b.frame_rotation.shape))


class Prestressed(MyMaxwell):
    """Broken: a load appears at rest."""

    def update(self, view):
        bad = super().update(view)
        b = view.bonds
        b.force_normal[:] += 1e-9 * b.normal
        return bad


class Nudged(Maxwell):
    """Broken: a Maxwell subclass whose update changes the force, which the
    fused pass (Maxwell's own kernel) does not do."""

    def update(self, view):
        bad = super().update(view)
        view.bonds.force_normal[:] *= 1 + 1e-9
        return bad


class Declares(Maxwell):
    """Broken: declares instantaneous moduli ``factor`` times those it has."""

    def __init__(self, factor):
        super().__init__("exponential")
        self.factor = factor

    def moduli(self, bonds):
        E, G = super().moduli(bonds)
        return self.factor * E, self.factor * G


def test_a_users_law_passes_the_whole_contract():
    report = check_law(MyMaxwell(), elastic_columns=INF)
    print(report)
    assert isinstance(report, LawReport)
    assert set(report.measured) == set(CHECKS) - {"fused"}
    assert "does not fuse" in report.skipped["fused"]
    assert report.measured["balance"]["net_torque"] <= 1e-14
    assert 3.5 < report.measured["energy"]["band ratio"] < 4.5
    for scene in ("chain", "lattice"):
        assert 0.9 <= report.measured["timestep"][scene]["estimate / observed"] <= 1.0
    text = str(report)
    assert text.startswith("check_law(MyMaxwell(relaxation='exponential')):")
    assert "fused: skipped" in text


@pytest.mark.parametrize("law, check, words", [
    (Skewed(), "balance", ["Skewed(relaxation='exponential')", "balance", "net torque",
                           "tolerance 1e-14"]),
    (Prestressed(), "rest", ["rest", "force_normal became", "at rest", "exactly zero"]),
    (Unturned(), "objectivity", ["objectivity", "differs from the held pair's in the bond "
                                 "frame", "tolerance 1e-10"]),
    (Nudged(), "fused", ["fused", "unfused pipeline differ in position", "force_normal by",
                         "same bits"]),
    (Declares(4.0), "timestep", ["timestep", "still stable at critical_timestep / 0.9",
                                 "more than 10 % below"]),
    (Declares(0.25), "timestep", ["timestep", "blows up at critical_timestep",
                                  "above the observed blow-up step"]),
], ids=["balance", "rest", "objectivity", "fused", "timestep-low", "timestep-high"])
def test_a_broken_law_fails_its_check_with_the_numbers(law, check, words):
    with pytest.raises(AssertionError) as err:
        check_law(law, checks=[check], elastic_columns=INF)
    message = str(err.value)
    print(message)
    for w in words:
        assert w in message, (w, message)
    assert message.startswith(f"check_law({law!r}) {check}: ")


def test_a_dissipating_elastic_limit_fails_the_energy_check():
    """Declaring a viscous material as the elastic limit: the energy drifts."""
    with pytest.raises(AssertionError, match=r"energy: the total energy .* drifts by -"):
        check_law(Maxwell("exponential"), checks=["energy"],
                  elastic_columns={"viscosity": lambda b, s: b.young * 20 / s.w_min})


def test_without_an_elastic_limit_the_energy_check_is_skipped():
    report = check_law(Maxwell("exponential"), checks=["energy", "rest"])
    assert "energy" in report.skipped and "elastic_columns" in report.skipped["energy"]
    assert set(report.measured["rest"]) == {"typical"}


def test_options_are_checked():
    with pytest.raises(TypeError, match="a bond law instance"):
        check_law(Maxwell)
    with pytest.raises(ValueError, match=r"unknown checks \['speed'\]"):
        check_law(Maxwell(), checks=["speed"])
