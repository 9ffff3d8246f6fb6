"""Regions, lattices and random dense packings of studies/packings.py, checked
with scipy's k-d tree and the regions' geometry written out again in numpy."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from viscobond.studies.packings import Box, Cylinder, Sphere, hcp, random_dense, simple_cubic

R0 = 1e-3  # sphere radius [m]


def regions():
    """One of each kind, 5 to 10 diameters across, the cylinder tilted."""
    return [Box([0.0, -1e-3, 2e-3], [10.3e-3, 9e-3, 14.5e-3]),
            Sphere([1e-3, 2e-3, -3e-3], 6.2e-3),
            Cylinder([0.0, 1e-3, 0.0], [1.0, -2.0, 0.5], radius=4.6e-3, height=11e-3)]


def reach_outside(region, x, r):
    """How far each sphere reaches outside the region, from the geometry
    written out anew: positive outside, zero or negative inside."""
    if isinstance(region, Box):
        return np.max(np.maximum(region.lo - (x - r[:, None]), x + r[:, None] - region.hi), 1)
    if isinstance(region, Sphere):
        return np.linalg.norm(x - region.centre, axis=1) + r - region.radius
    e = x - region.centre
    a = e @ region.axis
    rho = np.linalg.norm(e - a[:, None] * region.axis, axis=1)
    return np.maximum(np.abs(a) + r - 0.5 * region.height, rho + r - region.radius)


def roundoff(region):
    lo, hi = region.bounds()
    return 1e-12 * max(np.abs(lo).max(), np.abs(hi).max())


def pair_distances(x, cutoff):
    pairs = cKDTree(x).query_pairs(cutoff, output_type="ndarray")
    return pairs, np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)


def neighbour_counts(x, cutoff):
    pairs, _ = pair_distances(x, cutoff)
    return np.bincount(pairs.ravel(), minlength=len(x))


# -- regions -------------------------------------------------------------------

@pytest.mark.parametrize("region", regions(), ids=repr)
def test_contains_and_bounds_match_the_geometry(region):
    rng = np.random.default_rng(4)
    lo, hi = region.bounds()
    span = hi - lo
    x = lo - 0.1 * span + rng.random((20000, 3)) * 1.2 * span
    r = rng.uniform(0.0, 0.3, len(x)) * span.min()
    want = reach_outside(region, x, r) <= 0
    assert 0.05 < want.mean() < 0.95
    np.testing.assert_array_equal(region.contains(x, r), want)
    excess = region.excess(x, r)
    assert np.all(excess[want] == 0) and np.all(excess[~want] > 0)
    # points (spheres of radius 0) inside lie within the bounds, and reach them
    inside = x[region.contains(x, 0.0)]
    assert np.all(inside >= lo) and np.all(inside <= hi)
    assert np.all(inside.min(0) - lo < 0.1 * span) and np.all(hi - inside.max(0) < 0.1 * span)


def test_cylinder_bounds_are_tight():
    can = regions()[2]
    # the bounding box touches the rims of the two end discs
    u = can.axis
    a = np.cross(u, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    t = np.linspace(0, 2 * np.pi, 100001)
    ring = can.radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
    rims = np.concatenate([can.centre + s * 0.5 * can.height * u + ring for s in (-1, 1)])
    lo, hi = can.bounds()
    np.testing.assert_allclose(rims.min(0), lo, rtol=0, atol=1e-9 * can.height)
    np.testing.assert_allclose(rims.max(0), hi, rtol=0, atol=1e-9 * can.height)


def test_excess_is_the_distance_to_the_admissible_centres():
    box = Box([0, 0, 0], [4, 4, 4])
    # admissible centres for radius 1: [1, 3]^3
    assert box.excess([[-1.0, 2.0, 5.0]], 1.0)[0] == pytest.approx(math.hypot(2.0, 2.0))
    ball = Sphere([1, 1, 1], 3.0)
    assert ball.excess([[1.0, 1.0, 5.0]], 0.5)[0] == pytest.approx(1.5)
    can = Cylinder([0, 0, 0], [0, 0, 2], radius=2.0, height=4.0)
    assert can.excess([[0.0, 3.0, 2.5]], 0.5)[0] == pytest.approx(math.hypot(1.0, 1.5))
    # a sphere too large for the region is outside wherever it is
    assert not can.contains([[0.0, 0.0, 0.0]], 2.01)[0]


@pytest.mark.parametrize("make", [lambda: Box([0, 0, 0], [1, 0, 1]),
                                  lambda: Sphere([0, 0, 0], -1.0),
                                  lambda: Cylinder([0, 0, 0], [0, 0, 0], 1.0, 1.0),
                                  lambda: Cylinder([0, 0, 0], [0, 0, 1], 1.0, np.nan),
                                  lambda: Box([0, 0], [1, 1])])
def test_bad_regions_are_refused(make):
    with pytest.raises(ValueError):
        make()


def test_regions_cannot_be_edited_behind_the_kernel():
    box = Box([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError):
        box.hi[0] = 2.0


# -- lattices ------------------------------------------------------------------

@pytest.mark.parametrize("size, spacing", [((20e-3, 20e-3, 20e-3), 2e-3),   # 10 diameters
                                           ((7.3e-3, 4.1e-3, 2e-3), 2e-3),
                                           ((9.9e-3, 15e-3, 6.1e-3), 2.5e-3)])
def test_simple_cubic_count_in_a_box(size, spacing):
    size = np.array(size)
    box = Box([1e-3, -2e-3, 0.0], np.add([1e-3, -2e-3, 0.0], size))
    x, r = simple_cubic(R0, spacing, box)
    per_axis = np.floor((size - 2 * R0) / spacing + 1e-9).astype(int) + 1
    assert len(x) == np.prod(per_axis)
    assert x.shape == (len(x), 3) and x.dtype == r.dtype == np.float64
    np.testing.assert_array_equal(r, R0)
    # the lattice is centred, so symmetric about the box centre
    np.testing.assert_allclose(x.mean(0), box.centre, rtol=0, atol=1e-12)


@pytest.mark.parametrize("lattice", ["simple_cubic", "hcp"])
@pytest.mark.parametrize("region", regions(), ids=repr)
def test_lattice_spheres_lie_inside(lattice, region):
    x, r = (simple_cubic(R0, 2.1e-3, region) if lattice == "simple_cubic"
            else hcp(R0, region))
    assert len(x) > 20
    assert np.all(reach_outside(region, x, r) <= roundoff(region))


@pytest.mark.parametrize("region", regions(), ids=repr)
def test_simple_cubic_regular_and_complete(region):
    s = 2.3e-3
    x, r = simple_cubic(R0, s, region)
    pairs, d = pair_distances(x, 1.2 * s)
    np.testing.assert_allclose(d, s, rtol=1e-12)
    # nothing within the next shell, at sqrt(2) s
    _, d = pair_distances(x, 1.4 * s)
    assert len(d) == len(pairs)
    # every lattice site next to a kept one is kept, unless it is outside
    kept = cKDTree(x)
    for e in np.concatenate([np.eye(3), -np.eye(3)]) * s:
        site = x + e
        found = np.isfinite(kept.query(site, distance_upper_bound=1e-6 * s)[0])
        outside = reach_outside(region, site, r) > roundoff(region)
        np.testing.assert_array_equal(found, ~outside)
    # in the bulk (where all six neighbour sites are inside), six neighbours
    bulk = reach_outside(region, x, r + 1.01 * s) < 0
    assert bulk.sum() > 0
    np.testing.assert_array_equal(neighbour_counts(x, 1.2 * s)[bulk], 6)


@pytest.mark.parametrize("spacing", [None, 2.2e-3])
def test_hcp_twelve_neighbours_none_closer(spacing):
    box = Box([0, 0, 0], [14e-3, 13e-3, 15e-3])
    x, r = hcp(R0, box, spacing)
    s = 2 * R0 if spacing is None else spacing
    _, d = pair_distances(x, 1.2 * s)
    np.testing.assert_allclose(d, s, rtol=1e-12)
    assert cKDTree(x).query(x, k=2)[0][:, 1].min() >= s * (1 - 1e-12)
    count = neighbour_counts(x, 1.2 * s)
    bulk = reach_outside(box, x, r + 1.5 * s) < 0
    assert bulk.sum() >= 10
    np.testing.assert_array_equal(count[bulk], 12)
    assert count.max() == 12


def test_hcp_is_hexagonal_not_cubic_close_packed():
    s = 2 * R0
    x, r = hcp(R0, Box([0, 0, 0], [14e-3, 14e-3, 14e-3]))
    tree = cKDTree(x)
    bulk = np.flatnonzero(reach_outside(Box([0, 0, 0], [14e-3] * 3), x, r + 1.5 * s) < 0)
    assert len(bulk) > 0
    for p in bulk:
        e = x[tree.query_ball_point(x[p], 1.2 * s)] - x[p]
        above, below = e[e[:, 2] > 0.1 * s], e[e[:, 2] < -0.1 * s]
        assert len(above) == len(below) == 3
        # hcp: the three above mirror the three below in the layer's plane (fcc: inverted)
        above, below = (v[np.lexsort(np.round(v[:, :2] / s, 6).T)] for v in (above, below))
        np.testing.assert_allclose(above[:, :2], below[:, :2], rtol=0, atol=1e-12 * s)
        np.testing.assert_allclose(above[:, 2], s * math.sqrt(2 / 3), rtol=1e-12)


def test_hcp_fills_a_box_at_its_number_density():
    s = 2 * R0
    side = 30e-3
    x, _ = hcp(R0, Box([0, 0, 0], [side] * 3))
    # each site owns a Voronoi cell of s^3 / sqrt(2), within s of the site; the
    # cells of the kept sites cover the admissible centres less a rim of s and
    # lie within them plus s
    a = side - 2 * R0
    cell = s**3 / math.sqrt(2)
    assert (a - 2 * s) ** 3 / cell <= len(x) <= (a + 2 * s) ** 3 / cell


def test_lattice_arguments_are_checked():
    box = Box([0, 0, 0], [1, 1, 1])
    for bad in (lambda: simple_cubic(-1.0, 1.0, box), lambda: simple_cubic(0.1, 0.0, box),
                lambda: hcp(0.1, box, spacing=np.inf)):
        with pytest.raises(ValueError):
            bad()
    # a region too small for one sphere holds none
    assert simple_cubic(0.6, 1.2, box)[0].shape == (0, 3)


# -- random dense packings -----------------------------------------------------

def check_packing(region, x, r, tolerance=1e-3):
    """No pair overlapping by tolerance r_min or more; every sphere inside."""
    pairs, d = pair_distances(x, 2 * r.max())
    gap = d - r[pairs[:, 0]] - r[pairs[:, 1]]
    assert gap.min() > -tolerance * r.min()
    assert np.all(reach_outside(region, x, r) <= 0)


def solids_fraction(region, r):
    return float(np.sum(4 / 3 * np.pi * r**3) / region.volume)


def test_monodisperse_box_of_ten_diameters_is_dense():
    box = Box([0, 0, 0], [20 * R0] * 3)
    x, r = random_dense(box, R0, seed=3, fraction=0.58)
    check_packing(box, x, r)
    np.testing.assert_array_equal(r, R0)
    # the radii drawn stop one sphere short of the target fraction
    one = 4 / 3 * np.pi * R0**3 / box.volume
    assert 0.58 - one < solids_fraction(box, r) <= 0.58
    # and the overlaps were relaxed, not just avoided: some spheres touch
    pairs, _ = pair_distances(x, 2 * R0 * (1 + 1e-2))
    assert len(pairs) > len(x)


def test_seed_reproduces_the_packing_exactly():
    ball = regions()[1]

    def sample(rng, size):
        return rng.uniform(0.7e-3, 1.1e-3, size)

    a = random_dense(ball, sample, seed=11, fraction=0.5)
    b = random_dense(ball, sample, seed=11, fraction=0.5)
    c = random_dense(ball, sample, seed=12, fraction=0.5)
    d = random_dense(ball, sample, seed=np.random.default_rng(11), fraction=0.5)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)
    for u, v in zip(a, d, strict=True):
        np.testing.assert_array_equal(u, v)
    assert not np.array_equal(a[1][:10], c[1][:10])
    assert not np.array_equal(a[0][:10], c[0][:10])


@pytest.mark.parametrize("region", regions(), ids=repr)
def test_uniform_size_distribution_in_each_region(region):
    lo_r, hi_r = 0.5e-3, 1.0e-3
    x, r = random_dense(region, lambda rng, size: rng.uniform(lo_r, hi_r, size), seed=5,
                        fraction=0.52)
    check_packing(region, x, r)
    assert solids_fraction(region, r) > 0.52 - 4 / 3 * np.pi * hi_r**3 / region.volume
    assert r.min() >= lo_r and r.max() <= hi_r
    sigma = (hi_r - lo_r) / math.sqrt(12)
    assert abs(r.mean() - 0.5 * (lo_r + hi_r)) < 4 * sigma / math.sqrt(len(r))
    assert abs(r.std() - sigma) < 0.15 * sigma


def test_discrete_size_distribution():
    box = regions()[0]
    values, weights = np.array([0.6e-3, 0.9e-3]), np.array([3.0, 1.0])
    x, r = random_dense(box, (values, weights), seed=8, count=300)
    check_packing(box, x, r)
    assert len(r) == 300 and set(np.unique(r)) <= set(values)
    p = weights[0] / weights.sum()
    share = np.mean(r == values[0])
    assert abs(share - p) < 4 * math.sqrt(p * (1 - p) / len(r))


def test_too_dense_fails_loudly():
    box = Box([0, 0, 0], [12 * R0] * 3)
    with pytest.raises(RuntimeError, match="too dense"):
        random_dense(box, R0, seed=0, fraction=0.7, max_steps=3000)


@pytest.mark.parametrize("kwargs", [dict(radius=6e-3, count=1), dict(radius=1e-3, fraction=1.2),
                                    dict(radius=1e-3, fraction=0.5, count=10),
                                    dict(radius=1e-3, count=2.5),
                                    dict(radius=([1e-3, 2e-3], [1.0])),
                                    dict(radius=([1e-3], [-1.0])),
                                    dict(radius=lambda rng, size: rng.uniform(-1, 1, size)),
                                    dict(radius=lambda rng, size: np.ones(size + 1)),
                                    dict(radius=1e-3, tolerance=0.0),
                                    dict(radius=1e-3, max_steps=0)])
def test_bad_random_dense_arguments_are_refused(kwargs):
    with pytest.raises(ValueError):
        random_dense(Box([0, 0, 0], [10e-3] * 3), seed=0, **kwargs)


def test_a_sphere_that_fits_only_on_a_line_is_refused_not_searched_for_forever():
    # as wide as the cylinder: its centre must lie on the (tilted) axis
    can = Cylinder([0, 0, 0], [1, 1, 1], radius=1e-3, height=10e-3)
    assert can.contains(can.centre, 1e-3)[0]
    with pytest.raises(ValueError, match="no place"):
        random_dense(can, 1e-3, seed=0, count=1)
