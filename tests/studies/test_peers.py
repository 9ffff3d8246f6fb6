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


# -- the cantilever chain ---------------------------------------------------------

def test_chain_is_the_readme_scene():
    """The peers' chain and viscobond's: five touching spheres along x, the
    four bonds' stiffnesses those of viscobond's bonds (surface length)."""
    c = peers.chain()
    np.testing.assert_array_equal(c["positions"][:, 0], 2e-3 * np.arange(5))
    assert not c["positions"][:, 1:].any()
    assert c["pairs"].tolist() == [[0, 1], [1, 2], [2, 3], [3, 4]]
    scene = peers.viscobond_chain()
    b, p = scene.bonds, scene.particles
    np.testing.assert_array_equal(np.c_[b.i, b.j], c["pairs"])
    np.testing.assert_allclose(b.length_init, c["length"], rtol=1e-14)
    np.testing.assert_allclose(p.position, c["positions"])
    rb, length = b.radius[0], b.length_init[0]
    area, bend, g = np.pi * rb**2, np.pi * rb**4 / 4, 1e8 / 2.6
    assert c["kn"] == pytest.approx(1e8 * area / length)
    assert c["ks"] == pytest.approx(g * area / length)
    assert c["kr"] == pytest.approx(1e8 * bend / length)
    assert c["ktw"] == pytest.approx(g * 2 * bend / length)
    assert c["mass"] == pytest.approx(p.mass[0]) and c["inertia"] == pytest.approx(p.inertia[0])
    assert p.fixed_translation[0] and p.fixed_rotation[0] and not p.fixed_translation[1:].any()
    assert b.viscosity[0] == 1e3 and c["tip"] == 4 and c["clamped"] == 0
    active = [repr(s) for s in scene.plan(show=False).active]
    assert any("PointLoad([4]" in s for s in active) and "LocalDamping(0.3)" in active
    assert any("Maxwell(relaxation='exponential'" in s for s in active)


def test_chain_elastic_tip_within_the_overshoot_and_maxwell_creeps():
    """viscobond's damped elastic chain after 20,000 steps (about one first
    period) deflects along the load by less than twice the closed-form
    static deflection (the overshoot of a suddenly applied load), and its
    Maxwell chain creeps beyond it (the peers' runs agree with it, below)."""
    elastic = peers.run_viscobond_chain(20_000, viscosity=np.inf, repeats=1)
    assert 0 < elastic["tip_deflection"] < 2 * peers.chain_static_deflection()
    maxwell = peers.run_viscobond_chain(20_000, repeats=1)
    assert maxwell["tip_deflection"] > 1.2 * elastic["tip_deflection"]
    assert elastic["step_s"] > 0 and len(elastic["chunk_wall_s"]) == 1


def test_lammps_chain_input():
    """The LAMMPS input of the chain: the clamped sphere out of the
    integration, the load before the damping, no damping fix for c = 0."""
    from viscobond.studies.peers import lammps_chain

    c = peers.chain()
    cmds = lammps_chain.commands(c, "chain.data")
    assert "group clamped id 1" in cmds and "fix integrate free nve/bpm/sphere" in cmds
    load = next(k for k, s in enumerate(cmds) if "addforce" in s)
    damp = next(k for k, s in enumerate(cmds) if "damping/cundall" in s)
    assert load < damp and cmds[damp].endswith("0.3 0.3") and "tip addforce 0.0 0.001 0.0" in \
        cmds[load]
    coeff = next(s for s in cmds if s.startswith("bond_coeff")).split()
    np.testing.assert_allclose([float(v) for v in coeff[2:6]],
                               [c["kn"], c["ks"], c["ktw"], c["kr"]], rtol=1e-15)
    assert not any("damping/cundall" in s for s in lammps_chain.commands(peers.chain(0.0), "d"))


def test_lammps_chain_data_file(tmp_path):
    from viscobond.studies.peers import lammps_chain

    c = peers.chain()
    lammps_chain.write_data(tmp_path / "chain.data", c)
    text = (tmp_path / "chain.data").read_text()
    assert "5 atoms" in text and "4 bonds" in text and "1 bond types" in text
    atoms = text.split("Atoms # bpm/sphere")[1].split("Bonds")[0].split()
    rows = np.array(atoms, float).reshape(5, 8)
    np.testing.assert_allclose(rows[:, 3], 2e-3)  # diameter
    np.testing.assert_allclose(rows[:, 5:], c["positions"])
    bonds = np.array(text.split("Bonds")[1].split(), int).reshape(4, 4)
    np.testing.assert_array_equal(bonds[:, 2:] - 1, c["pairs"])


STEPS_CHAIN = 3000


@pytest.fixture(scope="module")
def chain_reference():
    """viscobond's elastic chain tip after STEPS_CHAIN steps, damped and not."""
    return {d: peers.run_viscobond_chain(STEPS_CHAIN, np.inf, d, repeats=1)["tip_deflection"]
            for d in (0.0, 0.3)}


@pytest.mark.parametrize("damping", [0.0, 0.3])
def test_yade_chain_matches_viscobond(chain_reference, damping):
    """Undamped, YADE's chain (with the half-kick start) follows viscobond's
    to round-off; damped, to the small difference of the damping's first step."""
    _need("yade")
    result = peers.run_yade_chain(STEPS_CHAIN, damping, repeats=2)
    assert result["steps"] == STEPS_CHAIN and result["interactions"] == 4
    assert result["tip_deflection"] == pytest.approx(chain_reference[damping],
                                                     rel=1e-6 if damping == 0 else 1e-3)


@pytest.mark.parametrize("damping", [0.0, 0.3])
def test_lammps_chain_matches_viscobond(chain_reference, damping):
    """LAMMPS's chain: undamped to 1e-5, damped (its Cundall damping takes
    the sign of F v at the half-step velocity) to 1e-2."""
    _need("lammps")
    result = peers.run_lammps_chain(STEPS_CHAIN, damping, repeats=2)
    assert result["bonds"] == 4 and result["particles"] == 5
    assert result["tip_deflection"] == pytest.approx(chain_reference[damping],
                                                     rel=1e-5 if damping == 0 else 1e-2)


# -- the impact ---------------------------------------------------------------------

def test_impact_scene_matches_the_npz():
    """The impact of viscobond and of the peers is the file's geometry, the
    shared copy included where there is one."""
    import hashlib
    from pathlib import Path

    shared = Path("/work/shared/bench/impact_scene.npz")
    if shared.exists():
        digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()
        assert digest(shared) == digest(peers.IMPACT_SCENE)
    with np.load(peers.IMPACT_SCENE) as g:
        geometry = {k: g[k] for k in g.files}
    s = peers.impact()
    np.testing.assert_array_equal(s["positions"], geometry["position"])
    np.testing.assert_array_equal(s["radius"], geometry["radius"])
    np.testing.assert_array_equal(s["pairs"], np.c_[geometry["bond_i"], geometry["bond_j"]])
    scene = peers.viscobond_impact()
    p, b = scene.particles, scene.bonds
    np.testing.assert_array_equal(p.position, geometry["position"])
    np.testing.assert_array_equal(p.radius, geometry["radius"])
    np.testing.assert_array_equal(b.i, geometry["bond_i"])
    np.testing.assert_array_equal(b.j, geometry["bond_j"])
    np.testing.assert_array_equal(b.radius, geometry["bond_radius"])
    np.testing.assert_allclose(b.length_init, geometry["length_init"], rtol=1e-12)
    np.testing.assert_allclose(p.mass, s["mass"], rtol=1e-14)
    np.testing.assert_array_equal(p.velocity, np.tile([0.0, 0.0, -5.0], (len(p), 1)))
    assert np.all(b.young == 5e8) and np.all(b.poisson == 0.25) and np.all(b.viscosity == 5e5)
    assert np.all(b.sigma_max == 3e6) and np.all(b.tau_max == 3e6)
    np.testing.assert_allclose(s["kn"], 5e8 * np.pi * b.radius**2 / b.length_init, rtol=1e-14)
    np.testing.assert_allclose(s["fcr"], 3e6 * np.pi * b.radius**2, rtol=1e-14)
    np.testing.assert_allclose(s["tcb"], 3e6 * np.pi * b.radius**3 / 4, rtol=1e-14)
    np.testing.assert_allclose(s["tct"], 3e6 * np.pi * b.radius**3 / 2, rtol=1e-14)
    w = scene.walls
    np.testing.assert_array_equal(w.point, [[0, 0, 0]])
    np.testing.assert_array_equal(w.normal, [[0, 0, 1]])
    active = [repr(x) for x in scene.plan(show=False).active]
    assert any(x.startswith("NeighbourSearch") for x in active)
    assert any("ContactForce(HertzMindlin(young=500000000.0, poisson=0.25, restitution=0.5, "
               "friction=0.5" in x for x in active)
    assert any("BondBreakage" in x and "Maxwell(relaxation='exponential'" in x for x in active)


def test_impact_contact_parameters_match_viscobond():
    """The peers' dashpot inputs give viscobond's dashpots: YADE's closed form
    of ``yade_restitution`` and LAMMPS's Tsuji alpha of ``lammps_restitution``
    (times sqrt(2/3)) are viscobond's factor; YADE's wall (R* = r / 2) of
    the solved material has viscobond's wall stiffnesses."""
    s = peers.impact()
    c = s["damping"]
    e = s["yade_restitution"]
    assert 2 * np.sqrt(5 / 6) * -np.log(e) / np.sqrt(np.log(e)**2 + np.pi**2) == pytest.approx(c)
    t = s["lammps_restitution"]
    alpha = np.polynomial.Polynomial([1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022,
                                      4.8218])(t)
    assert alpha * np.sqrt(2 / 3) == pytest.approx(c, rel=1e-9)
    E, nu, Ew, nuw = s["young"], s["poisson"], s["yade_wall_young"], s["yade_wall_poisson"]
    assert -1 < nuw < 0.5
    star = E * Ew / ((1 - nuw**2) * E + (1 - nu**2) * Ew)
    assert star * np.sqrt(0.5) == pytest.approx(E / (2 * (1 - nu**2)), rel=1e-12)
    G, Gw = E / (2 * (1 + nu)), Ew / (2 * (1 + nuw))
    assert 4 * np.sqrt(0.5) * (G + Gw) / 2 / (2 - (nu + nuw) / 2) == pytest.approx(
        8 * G / (2 * (2 - nu)), rel=1e-10)


def test_lammps_impact_input(tmp_path):
    from viscobond.studies.peers import lammps_impact

    s = peers.impact()
    lammps_impact.write_data(tmp_path / "impact.data", s)
    lammps_impact.write_coefficients(tmp_path / "impact.coeffs", s)
    text = (tmp_path / "impact.data").read_text()
    assert "876 atoms" in text and "2529 bonds" in text and "2529 bond types" in text
    atoms = np.array(text.split("Atoms # bpm/sphere")[1].split("Velocities")[0].split(),
                     float).reshape(876, 8)
    np.testing.assert_allclose(atoms[:, 3], 2 * s["radius"], rtol=1e-15)
    np.testing.assert_allclose(atoms[:, 5:], s["positions"], rtol=1e-15)
    vel = np.array(text.split("Velocities")[1].split("Bonds")[0].split(), float).reshape(876, 7)
    np.testing.assert_array_equal(vel[:, 1:4], np.tile([0, 0, -5.0], (876, 1)))
    bonds = np.array(text.split("\nBonds\n")[1].split(), int).reshape(2529, 4)
    np.testing.assert_array_equal(bonds[:, 1], np.arange(1, 2530))  # one type per bond
    np.testing.assert_array_equal(bonds[:, 2:] - 1, s["pairs"])
    coeffs = [line.split() for line in (tmp_path / "impact.coeffs").read_text().splitlines()]
    assert len(coeffs) == 2529 and all(c[0] == "bond_coeff" for c in coeffs)
    values = np.array([c[2:] for c in coeffs], float)
    for k, name in enumerate(("kn", "ks", "ktw", "kr", "fcr", "fcs", "tct", "tcb")):
        np.testing.assert_allclose(values[:, k], s[name], rtol=1e-15)
    assert not values[:, 8:].any()  # no bond damping
    cmds = lammps_impact.commands(s, "impact.data", "impact.coeffs")
    assert "bond_style bpm/rotational break yes smooth no" in cmds and "newton on off" in cmds
    wall = next(c for c in cmds if "wall/gran" in c)
    pair = next(c for c in cmds if c.startswith("pair_coeff"))
    assert wall.endswith("zplane 0.0 NULL") and lammps_impact.granular_model(s) in wall
    assert lammps_impact.granular_model(s) in pair and "damping tsuji" in pair


@pytest.fixture(scope="module")
def impact_reference():
    """viscobond's impact, 700 steps in 3 samples (the wall is reached at
    about step 310, after the first)."""
    return peers.run_viscobond_impact(700, samples=3)


def test_viscobond_impact_breaks_bonds_and_makes_contacts(impact_reference):
    """Bonds break and contacts form, between fragments and with the wall;
    at 2 threads the same bonds break."""
    import numba

    r = impact_reference
    _check_impact(r)
    assert r["particles"] == 876 and r["bonds"] == 2529 and r["steps"] == 700
    assert 0 < r["broken"] < 2529 and r["broken"] == r["broken_samples"][-1]
    assert r["contact_samples"][-1] > 0 and max(r["wall_contact_samples"]) > 0
    assert sum(not f for f in r["intact"]) == r["broken"]
    if numba.config.NUMBA_NUM_THREADS >= 2:
        threads = numba.get_num_threads()
        numba.set_num_threads(2)
        try:
            two = peers.run_viscobond_impact(700, samples=3)
        finally:
            numba.set_num_threads(threads)
        assert two["intact"] == r["intact"] and two["broken_samples"] == r["broken_samples"]


def _check_impact(result):
    assert result["particles"] == 876 and result["bonds"] == 2529 and result["steps"] == 700
    assert len(result["chunk_wall_s"]) == 3 and result["step_s"] > 0 and result["version"]
    assert result["broken_samples"][0] == 0  # nothing broke before the wall
    assert 0 < result["broken"] < 2529
    assert result["contact_samples"][-1] > 0 and result["wall_contact_samples"][-1] > 0


def test_yade_impact_runs(impact_reference):
    _need("yade")
    result = peers.run_yade_impact(700, samples=3)
    _check_impact(result)
    assert result["threads"] == 1 and result["bond_constants_error"] < 1e-12


@pytest.mark.parametrize("ranks", [1, 2])
def test_lammps_impact_runs(impact_reference, ranks):
    _need("lammps")
    result = peers.run_lammps_impact(700, samples=3, ranks=ranks)
    _check_impact(result)
    assert result["ranks"] == ranks
