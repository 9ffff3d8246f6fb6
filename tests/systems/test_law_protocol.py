"""The bond-law protocol beyond the contract (tests/systems/test_bond_laws_contract.py):
columns a law adds to the Bonds table, and a law written in a script (the
guide's Zener, docs/examples/zener.py) fused, saved and restarted."""

import sys
from pathlib import Path

import numpy as np
import pytest

import viscobond as vb
from viscobond.engine import Scene, TableError, default_pipeline
from viscobond.systems.bond_step import BondStep
from viscobond.testing import chain

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


@pytest.fixture
def zener(monkeypatch):
    """The guide's Zener class, imported as a user's script module would be."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.delitem(sys.modules, "zener", raising=False)
    import zener

    return zener.Zener


def test_extend_adds_columns_once_and_refuses_a_different_definition():
    p, b = chain(4)
    extra = vb.Column("arm", unit="N", shape=(3,), default=0.0)
    b.extend(extra)
    b.extend(extra)  # the same definition again: nothing changes
    assert b.arm.shape == (3, 3) and not b.arm.any()
    assert [c.name for c in b.schema].count("arm") == 1
    assert "arm" not in [c.name for c in vb.Bonds.schema]  # this table only
    with pytest.raises(TableError, match="column 'arm' exists"):
        b.extend(vb.Column("arm", unit="m", shape=(3,), default=0.0))
    with pytest.raises(TableError, match="column 'young' exists"):
        b.extend(vb.Column("young", unit="GPa"))


def test_a_scripted_law_fuses_checkpoints_and_restarts_bit_for_bit(zener, tmp_path):
    def scene():
        p, b = chain(6)
        b.viscosity = 1e3
        s = Scene(p, b)
        s.pipeline = default_pipeline(s, law=zener(relaxed=0.5),
                                      loads=[vb.PointLoad([5], force=(0, 1e-3, 0))])
        return s

    whole = scene()
    assert any(isinstance(s, BondStep) for s in whole.plan(show=False).active)
    assert "arm_normal" in whole.bonds.stored  # added by the plan (Zener.columns)
    whole.run(steps=300, dt=1e-7, progress=False)
    half = scene()
    half.run(steps=150, dt=1e-7, progress=False)
    half.save(tmp_path / "half.nc")
    restarted = Scene.load(tmp_path / "half.nc")
    assert "arm_tangential" in [c.name for c in restarted.bonds.schema]
    restarted.run(steps=150, progress=False)
    for name in ("position", "velocity", "angular_velocity"):
        np.testing.assert_array_equal(getattr(restarted.particles, name),
                                      getattr(whole.particles, name))
    for name in ("force_normal", "force_tangential", "arm_normal", "arm_tangential"):
        np.testing.assert_array_equal(getattr(restarted.bonds, name), getattr(whole.bonds, name))
    assert np.abs(whole.bonds.arm_tangential).max() > 0  # the arm carried load
