"""Post-analysis helpers: strain and stresses against closed forms, broken
fraction, fragments against a hand count, reaction forces."""

from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.studies import analysis
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Elastic

AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


@pytest.fixture(scope="module")
def stretched_pair():
    """Two free spheres flying apart along an oblique axis, one elastic bond:
    the motion stays on the axis, so F_n = E A (d - d_init) / L_init exactly."""
    r, young = 1e-3, 1e8
    p = Particles()
    p.add(position=[np.zeros(3), 2 * r * AXIS], radius=r, density=2500.0,
          velocity=[-0.01 * AXIS, 0.01 * AXIS])
    bonds = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=young, poisson=0.3)
    scene = Scene(p, bonds)
    scene.pipeline = default_pipeline(scene, law=Elastic(), recorders=[Recorder(
        every(10), "position", "velocity", "angular_velocity", *analysis._STATE, "intact")])
    return scene.run(steps=200, dt=1e-8), p, bonds


def test_strain_and_normal_stress_of_an_axial_elastic_bond(stretched_pair):
    ds, _, bonds = stretched_pair
    x = ds.position.values
    d = np.linalg.norm(x[:, 1] - x[:, 0], axis=-1)
    strain = analysis.bond_strain(ds, bonds)
    assert strain.dims == ("time", "bond") and strain.attrs["units"] == "1"
    np.testing.assert_allclose(strain.values[:, 0],
                               (d - bonds.distance_init[0]) / bonds.length_init[0], rtol=1e-12)
    assert strain.values[-1, 0] > 1e-4  # the pair really stretched
    stress = analysis.bond_stress(ds, bonds)
    # sigma_n = E eps for an elastic bond stretched along its axis
    np.testing.assert_allclose(stress.normal.values, bonds.young[0] * strain.values,
                               rtol=1e-6, atol=1e-9 * bonds.young[0] * strain.values.max())
    np.testing.assert_allclose(stress.bending.values, 0.0, atol=1e-6)
    np.testing.assert_allclose(stress.sigma.values, stress.normal + stress.bending)
    assert stress.normal.attrs["units"] == "Pa"


def test_stresses_of_known_loads_and_zero_in_broken_bonds():
    rb = 0.5
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4
    bonds = SimpleNamespace(i=[0, 1], j=[1, 2], radius=[rb, rb], broken_time=[np.nan, 1.0])
    x = [[[0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]] * 2

    def vec(v):
        return (("time", "bond", "xyz"), np.tile(np.asarray(v, float), (2, 2, 1)))

    ds = xr.Dataset({"position": (("time", "particle", "xyz"), x),
                     "force_normal": vec([2.0, 0, 0]),      # on i, towards j: tension
                     "force_tangential": vec([0, 3.0, 0]),
                     "moment_normal": vec([5.0, 0, 0]),
                     "moment_tangential": vec([0, 0, 7.0])}, coords={"time": [0.0, 1.0]})
    s = analysis.bond_stress(ds, bonds)
    expected = {"normal": 2.0 / area, "bending": 7.0 * rb / bend, "shear": 3.0 / area,
                "torsion": 5.0 * rb / (2 * bend)}
    for name, value in expected.items():
        np.testing.assert_allclose(s[name].values, [[value, value], [value, 0.0]], rtol=1e-14)
    np.testing.assert_allclose(s.tau.values[0], [expected["shear"] + expected["torsion"]] * 2)


def test_broken_fraction_from_intact_or_broken_time():
    intact = [[True, True, True, True], [True, False, True, True], [False, False, True, False]]
    ds = xr.Dataset({"intact": (("time", "bond"), intact)}, coords={"time": [0.0, 1.0, 2.0]})
    frac = analysis.broken_fraction(ds)
    np.testing.assert_allclose(frac, [0.0, 0.25, 0.75])
    assert frac.attrs["units"] == "1"
    table = SimpleNamespace(broken_time=np.array([2.0, 1.0, np.nan, 1.5]))
    np.testing.assert_allclose(analysis.broken_fraction(ds.drop_vars("intact"), table),
                               [0.0, 0.25, 0.75])


def grid_bonds(nx=4, ny=3):
    """Bonds of a simple-square nx x ny grid, particle k = x + nx y."""
    p = Particles()
    p.add(position=[[2.0 * x, 2.0 * y, 0.0] for y in range(ny) for x in range(nx)],
          radius=1.0, density=1.0)
    return Bonds.from_gap(p, tolerance=1e-9, radius_ratio=0.5, young=1.0, poisson=0.3)


def test_fragment_sizes_of_a_grid_match_a_hand_count():
    bonds = grid_bonds()
    assert len(bonds) == 17  # 3 x 3 horizontal + 4 x 2 vertical
    pairs = {tuple(sorted(e)): b for b, e in enumerate(zip(bonds.i, bonds.j))}
    #   8  9 10 11      cut: every bond between columns 1 and 2, and the bonds
    #   4  5  6  7      around particle 11 (7-11, 10-11): fragments
    #   0  1  2  3      {0,1,4,5,8,9}, {2,3,6,7,10}, {11}
    cut = [(1, 2), (5, 6), (9, 10), (7, 11), (10, 11)]
    broken = np.full(len(bonds), np.nan)
    broken[[pairs[c] for c in cut[:3]]] = 1.0   # the column cut at t = 1
    broken[[pairs[c] for c in cut[3:]]] = 2.0   # particle 11 at t = 2
    ds = xr.Dataset({"broken_time": ("bond", broken)}, coords={"time": [0.0, 1.0, 2.0]})
    sizes = analysis.fragment_sizes(ds, bonds, n_particles=12)
    assert sizes.dims == ("time", "fragment")
    assert sizes.values.tolist() == [[12, 0, 0], [6, 6, 0], [6, 5, 1]]
    labels = analysis.fragment_labels(ds, bonds, n_particles=12).values[-1]
    assert len({labels[k] for k in (0, 1, 4, 5, 8, 9)}) == 1
    assert len({labels[k] for k in (2, 3, 6, 7, 10)}) == 1
    assert labels[11] == 2 and labels[0] == 0 and labels[2] == 1  # size then lowest index


def test_fragments_of_a_long_chain_in_pieces():
    n = 200
    bonds = SimpleNamespace(i=np.arange(n - 1), j=np.arange(1, n),
                            broken_time=np.where(np.arange(n - 1) % 7 == 6, 0.0, np.nan))
    ds = xr.Dataset(coords={"time": [0.0]})
    sizes = analysis.fragment_sizes(ds, bonds, n_particles=n).values[0]
    assert sizes.sum() == n and sizes.tolist() == [7] * 28 + [4]


def test_reaction_force_balances_the_bond_forces():
    bonds = SimpleNamespace(i=[0, 1, 1], j=[1, 2, 3], broken_time=[np.nan, np.nan, 0.5])
    f = np.array([[1.0, 2.0, 0.0], [0.0, -4.0, 1.0], [9.0, 9.0, 9.0]])
    ds = xr.Dataset({"force_normal": (("time", "bond", "xyz"), np.stack([f, f])),
                     "force_tangential": (("time", "bond", "xyz"), np.zeros((2, 3, 3)))},
                    coords={"time": [0.0, 1.0]})
    np.testing.assert_allclose(analysis.reaction_force(ds, bonds, [0]), [-f[0], -f[0]])
    # particle 2 is particle j of bond 1: it gets the opposite force
    np.testing.assert_allclose(analysis.reaction_force(ds, bonds, [2]).values[0], f[1])
    np.testing.assert_allclose(analysis.reaction_force(ds, bonds, [3]).values,
                               [f[2], [0, 0, 0]])  # bond 2 broken at t = 0.5
    mask = np.array([True, True, False, False])
    np.testing.assert_allclose(analysis.reaction_force(ds, bonds, mask).values[1], -f[1])
    np.testing.assert_allclose(analysis.reaction_force(ds, bonds, [0, 1, 2, 3]), 0.0)


def test_energies_of_the_recorded_pair_use_the_same_tables(stretched_pair):
    ds, particles, bonds = stretched_pair
    stored = analysis.stored_energy(ds, bonds).values
    k_a = analysis.bond_stiffness(bonds)["k_a"][0]
    eps = analysis.bond_strain(ds, bonds).values[:, 0]
    np.testing.assert_allclose(stored, 0.5 * k_a * (eps * bonds.length_init[0]) ** 2,
                               rtol=1e-6, atol=1e-20)
