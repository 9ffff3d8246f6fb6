"""The benchmark block of studies.peers, and its runs in YADE and LAMMPS
against viscobond (those skipped where the peer is not installed)."""

import functools

import numpy as np
import pytest

import viscobond.studies.peers as peers


@functools.lru_cache(maxsize=None)
def _available():
    return peers.available()


def _need(peer):
    if not _available()[peer]:
        pytest.skip(f"{peer} is not installed")


# -- the scene -----------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 4, 7])
def test_block_counts_order_and_spacing(n):
    b = peers.block(n)
    x, pairs = b["positions"], b["pairs"]
    assert x.shape == (n**3, 3) and b["velocities"].shape == (n**3, 3)
    assert pairs.shape == (3 * n**2 * (n - 1), 2) and pairs.dtype == np.int64
    grid = np.array([(i, j, k) for i in range(n) for j in range(n) for k in range(n)])
    np.testing.assert_array_equal(x, 2e-3 * grid)  # index (i n + j) n + k
    assert np.all(pairs[:, 0] < pairs[:, 1])
    np.testing.assert_array_equal(pairs, np.array(sorted(map(tuple, pairs))).reshape(-1, 2))
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    d = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
    np.testing.assert_allclose(d, 2e-3, rtol=1e-12)
    # every nearest-neighbour pair of the lattice is there
    close = np.linalg.norm(x[:, None] - x[None], axis=2) < 2.1e-3
    assert np.triu(close, 1).sum() == len(pairs)


def test_block_of_thirty_has_78300_bonds():
    b = peers.block(30)
    assert len(b["positions"]) == 27000 and len(b["pairs"]) == 78300


def test_block_velocities_and_determinism():
    a, b, c = peers.block(4, seed=3), peers.block(4, seed=3), peers.block(4, seed=4)
    np.testing.assert_allclose(np.linalg.norm(a["velocities"], axis=1), 0.01, rtol=1e-12)
    np.testing.assert_array_equal(a["velocities"], b["velocities"])
    assert not np.allclose(a["velocities"], c["velocities"])
    rng = np.random.default_rng(3)
    d = rng.standard_normal((64, 3))
    np.testing.assert_array_equal(a["velocities"], 0.01 * (d / np.linalg.norm(d, axis=1)[:, None]))


def test_block_beam_stiffnesses():
    b = peers.block(2)
    rb, l, e = 0.5e-3, 2e-3, 1e8
    g = e / 2.6
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4
    assert b["kn"] == pytest.approx(e * area / l) and b["ks"] == pytest.approx(g * area / l)
    assert b["kr"] == pytest.approx(e * bend / l) and b["ktw"] == pytest.approx(g * 2 * bend / l)
    assert b["mass"] == pytest.approx(2500 * 4 / 3 * np.pi * 1e-9)
    assert b["inertia"] == pytest.approx(0.4 * b["mass"] * 1e-6)


def test_available_and_clear_errors(monkeypatch):
    found = _available()
    assert set(found) == {"yade", "lammps"} and all(isinstance(v, bool) for v in found.values())
    monkeypatch.setattr(peers, "_yade", lambda: None)
    monkeypatch.setattr(peers, "_lammps_version", lambda: None)
    with pytest.raises(RuntimeError, match="YADE is not installed"):
        peers.run_yade(2, 1)
    with pytest.raises(RuntimeError, match="LAMMPS is not installed"):
        peers.run_lammps(2, 1)


# -- the peers against viscobond -------------------------------------------------

N, STEPS = 5, 50


@pytest.fixture(scope="module")
def reference():
    """viscobond's kinetic energy of the 5^3 block after 50 steps."""
    return peers.run_viscobond(N, STEPS, repeats=1)


def _check(result, energy, reference):
    assert result["particles"] == N**3 and result["bonds"] == 3 * N**2 * (N - 1)
    assert result["steps"] == STEPS and result["bond_updates_per_s"] > 0
    assert result["version"]
    assert energy == pytest.approx(reference["kinetic_energy"], rel=1e-3)


def test_viscobond_laws_agree(reference):
    from viscobond.systems.bond_laws import Maxwell

    maxwell = peers.run_viscobond(N, STEPS, law=Maxwell(), repeats=1)
    assert maxwell["kinetic_energy"] == pytest.approx(reference["kinetic_energy"], rel=1e-9)
    # the bonds do work: the energy moved away from its initial value
    assert reference["kinetic_energy"] < 0.9 * 0.5 * N**3 * peers.block(1)["mass"] * 1e-4


def test_yade_matches_viscobond(reference):
    _need("yade")
    result = peers.run_yade(N, STEPS, threads=1, repeats=2)
    assert result["interactions"] == result["bonds"] and result["broken"] == 0
    _check(result, result["kinetic_energy"], reference)


def test_lammps_matches_viscobond(reference):
    _need("lammps")
    result = peers.run_lammps(N, STEPS, ranks=1, repeats=2)
    _check(result, result["kinetic_energy_half"], reference)
    # velocity Verlet's full-step energy is another half step along
    assert result["kinetic_energy"] != pytest.approx(result["kinetic_energy_half"], rel=1e-3)


def test_lammps_two_ranks_match_one(reference):
    _need("lammps")
    result = peers.run_lammps(N, STEPS, ranks=2, repeats=1)
    assert result["ranks"] == 2
    _check(result, result["kinetic_energy_half"], reference)
