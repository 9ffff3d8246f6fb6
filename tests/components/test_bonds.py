import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viscobond.components import Bonds, Particles
from viscobond.engine import TableError


def spheres(positions, radii):
    p = Particles()
    p.add(position=positions, radius=radii, density=1000.0)
    return p


def test_surface_and_centre_lengths_oblique_unequal():
    d = np.array([1.0, 2.0, -0.5])
    d *= 2.9e-3 / np.linalg.norm(d)
    p = spheres([[0.1, 0.2, 0.3], np.add([0.1, 0.2, 0.3], d)], [1e-3, 1.5e-3])
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.8, young=1e8, poisson=0.3)
    rb = 0.8e-3
    assert b.radius[0] == pytest.approx(rb, rel=1e-15)
    want = 2.9e-3 - np.sqrt(1e-6 - rb**2) - np.sqrt(2.25e-6 - rb**2)
    assert b.length_init[0] == pytest.approx(want, rel=1e-13)
    # positions ~0.3 m, separation ~3e-3 m: the difference keeps ~eps * 100 relative
    np.testing.assert_allclose(b.normal[0], d / 2.9e-3, rtol=0, atol=100 * np.finfo(float).eps)
    c = Bonds.from_pairs(p, [(0, 1)], radius=0.5e-3, young=1e8, poisson=0.3, length="centre")
    assert c.length_init[0] == pytest.approx(2.9e-3, rel=1e-14)
    assert b.intact[0] and np.isnan(b.broken_time[0]) and np.isinf(b.viscosity[0])


def brute_force_pairs(x, r, tol):
    d = np.linalg.norm(x[:, None] - x[None], axis=2) - r[:, None] - r[None]
    i, j = np.nonzero(np.triu(d <= tol, k=1))
    return np.stack([i, j], 1)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 120), tol=st.floats(-1e-4, 5e-4))
def test_gap_constructor_equals_brute_force(seed, n, tol):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1e-2, (n, 3)) * rng.uniform(0.05, 1, 3)  # flat boxes too
    r = rng.uniform(2e-4, 1e-3, n)
    p = spheres(x.reshape(n, 3), r)
    want = brute_force_pairs(x, r, tol) if n else np.empty((0, 2), int)
    b = Bonds()
    rows = b.add_within_gap(p, tol, radius_ratio=0.5, young=1.0, poisson=0.2, length="centre")
    assert len(rows) == len(want)
    np.testing.assert_array_equal(np.stack([b.i, b.j], 1), want)


@pytest.mark.parametrize("pairs, kwargs, match", [
    ([(0, 0)], {}, "bonds particle 0 to itself"),
    ([(0, 3)], {}, r"\(0, 3\) but there are only particles 0..2"),
    ([(0, 1), (1, 0)], {}, r"particles \(0, 1\) are bonded twice"),
    ([(0, 1)], dict(radius_ratio=None, radius=1.5e-3), "larger than the smaller particle radius"),
    ([(0, 1)], dict(radius_ratio=None), "exactly one of radius and radius_ratio"),
    ([(0, 1)], dict(length="middle"), "'surface' or 'centre'"),
    ([(0, 1)], dict(young=-1.0), r"Bonds.young: must be finite and > 0; row 0 has -1.0"),
    ([(0, 1)], dict(poisson=0.5), r"Bonds.poisson: must be in \(-1, 0.5\)"),
    ([(0, 1)], dict(viscosity=np.nan), "Bonds.viscosity"),
    ([(0, 2)], {}, "bond length .* <= 0"),  # overlapping by half a radius
    ([0, 1], {}, r"expected an \(n, 2\) integer array"),
])
def test_bad_bonds_are_refused(pairs, kwargs, match):
    p = spheres([[0, 0, 0], [2e-3, 0, 0], [0, 1.5e-3, 0]], 1e-3)
    args = dict(radius_ratio=0.5, young=1e8, poisson=0.3)
    args.update(kwargs)
    args = {k: v for k, v in args.items() if v is not None}
    with pytest.raises(TableError, match=match):
        Bonds.from_pairs(p, pairs, **args)


def test_duplicate_of_an_existing_bond_is_refused():
    p = spheres([[0, 0, 0], [2e-3, 0, 0]], 1e-3)
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    with pytest.raises(TableError, match="bonded twice"):
        b.add_pairs(p, [(1, 0)], radius_ratio=0.5, young=1e8, poisson=0.3)
    assert len(b) == 1


def test_lazy_columns_take_memory_only_when_used():
    """The Kelvin arm's columns and the unfused kinematics' work columns stay
    out of memory until used; then they hold their defaults, also for rows
    added before and after; peek reads a default without storing it."""
    from viscobond.engine import Scene
    from viscobond.engine import every
    from viscobond.engine.defaults import default_pipeline
    from viscobond.systems import Recorder
    from viscobond.systems.bond_laws import Burgers, Maxwell

    x = np.arange(4)[:, None] * [2e-3, 0, 0]
    p = spheres(x, 1e-3)
    b = Bonds.from_pairs(p, [(0, 1), (1, 2)], radius_ratio=0.5, young=1e8, poisson=0.3)
    lazy = {c.name for c in Bonds.schema if c.lazy}
    assert {"kelvin_young", "frame_rotation", "increment_bend"} <= lazy
    assert not lazy & set(b.stored)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell())
    scene.run(steps=3, dt=1e-7, progress=False)
    assert not lazy & set(b.stored)  # the fused Maxwell pass reads none of them
    full = b.nbytes
    assert b.peek("kelvin_young").tolist() == [np.inf, np.inf] and "kelvin_young" not in b.stored
    b.add_pairs(p, [(2, 3)], radius_ratio=0.5, young=1e8, poisson=0.3, kelvin_young=[2e8],
                kelvin_viscosity=[1e3])
    assert b.kelvin_young.tolist() == [np.inf, np.inf, 2e8]
    assert b.kelvin_viscosity.tolist() == [np.inf, np.inf, 1e3]
    assert "kelvin_normal" not in b.stored
    scene.pipeline = default_pipeline(scene, law=Burgers())
    scene.run(steps=3, dt=1e-7, progress=False)
    assert {"kelvin_normal", "kelvin_tangential"} <= set(b.stored)
    assert "frame_rotation" not in b.stored  # the fused Burgers pass reads no work column
    scene.pipeline = default_pipeline(scene, law=Burgers(),  # a work column read: unfused
                                      recorders=[Recorder(every(10**9), "increment_normal")])
    scene.run(steps=3, dt=1e-7, progress=False)
    assert "frame_rotation" in b.stored
    assert b.kelvin_normal.shape == (3, 3) and np.isfinite(b.kelvin_normal).all()
    assert b.nbytes > full
    b.add_pairs(p, [(0, 3)], radius_ratio=0.5, young=1e8, poisson=0.3, length="centre")
    assert b.kelvin_normal.shape == (4, 3) and (b.kelvin_normal[3] == 0).all()
    assert b.frame_rotation.shape == (4, 3, 3)
