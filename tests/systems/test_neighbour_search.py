"""The Verlet list of NeighbourSearch against brute force."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from viscobond.components import Bonds, Particles, Walls
from viscobond.engine import Scene, System, default_pipeline
from viscobond.systems import ContactForce, Leapfrog, NeighbourSearch
from viscobond.systems.contact_laws import HertzMindlin
from viscobond.systems.kernels.neighbour_search import build_pairs


class Consumer(System):
    """Reads the lists (so the on-demand search runs) and checks the Verlet
    guarantee each step: every touching pair is listed (``bonded``: pairs
    it need not find listed)."""

    requires = ("particles",)
    reads = ("contacts.i", "contacts.j", "particles.position", "particles.radius")

    def __init__(self):
        super().__init__()
        self.misses = 0
        self.bonded = set()

    def run(self, view):
        listed = set(zip(view.contacts.i.tolist(), view.contacts.j.tolist()))
        touching = brute_force(view.particles.position, view.particles.radius, 0.0)
        self.misses += len(touching - listed - self.bonded)


def brute_force(x, r, skin):
    gap = np.linalg.norm(x[:, None] - x[None], axis=2) - r[:, None] - r[None]
    i, j = np.nonzero(np.triu(gap < skin, k=1))
    return set(zip(i.tolist(), j.tolist()))


def scene_of(seed, n, skin, bonded=False, speed=0.0):
    rng = np.random.default_rng(seed)
    p = Particles()
    r = rng.uniform(0.2e-3, 1e-3, n)
    p.add(position=rng.uniform(0, 8e-3, (n, 3)), radius=r, density=2500.0,
          velocity=rng.normal(0, speed, (n, 3)))
    scene = Scene(p)
    if bonded:
        scene.add(Bonds.from_gap(p, 1e-4, radius_ratio=0.5, young=1e8, poisson=0.3,
                                 length="centre"))
    return scene


def bonded_pairs(scene):
    b = scene.tables.get("bonds")
    return set() if b is None else set(zip(np.minimum(b.i, b.j).tolist(),
                                           np.maximum(b.i, b.j).tolist()))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 150), skin=st.floats(1e-5, 1e-3),
       bonded=st.booleans())
def test_list_equals_brute_force(seed, n, skin, bonded):
    """Every pair within the skin, bonded or not, sorted, each bonded one
    with the bond that joins it."""
    scene = scene_of(seed, n, skin, bonded)
    scene.pipeline = [NeighbourSearch(skin), Consumer()]
    scene.run(steps=1, dt=1.0)
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    p = scene.particles
    assert got == brute_force(p.position, p.radius, skin)
    assert np.all(np.diff(c.i * n + c.j) > 0)  # sorted, no duplicates
    assert_scene_bonds_named(scene)


def assert_bonds_named(i, j, bond, bond_i, bond_j):
    """Each listed pair (i, j)'s ``bond`` joins it; -1 exactly for the pairs
    that no bond (bond_i, bond_j) joins."""
    lo, hi = np.minimum(bond_i, bond_j), np.maximum(bond_i, bond_j)
    bonded = set(zip(lo.tolist(), hi.tolist()))
    for p, q, k in zip(i.tolist(), j.tolist(), bond.tolist()):
        assert (p, q) not in bonded if k < 0 else (lo[k], hi[k]) == (p, q)


def assert_scene_bonds_named(scene):
    c, b = scene.contacts, scene.tables.get("bonds")
    none = np.empty(0, np.int64)
    assert_bonds_named(c.i, c.j, c.bond, none if b is None else b.i, none if b is None else b.j)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_list_follows_particles_across_cells_and_grows(seed):
    skin = 2e-4
    scene = scene_of(seed, 120, skin, bonded=True, speed=2.0)
    consumer = Consumer()
    scene.pipeline = [NeighbourSearch(skin), consumer, Leapfrog()]
    p, start = scene.particles, scene.particles.position.copy()
    scene.run(steps=100, dt=2e-5)  # the fastest move several 2.2 mm cells
    build = scene.contacts.build
    assert build["count"] > 3
    assert np.max(np.linalg.norm(p.position - start, axis=1)) > 3 * 2.2e-3
    assert consumer.misses == 0
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    assert got == brute_force(build["position"], p.radius, skin)
    assert_scene_bonds_named(scene)
    # squeeze everything into a tenth of the box: far more pairs than the buffer had
    capacity = build["capacity"]
    p.position = p.position * 0.1
    p.velocity = 0.0
    scene.run(steps=1, dt=2e-5)
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    assert len(got) > capacity
    assert got == brute_force(p.position, p.radius, skin)
    assert_scene_bonds_named(scene)


def test_include_bonded_lists_bonded_pairs_unmasked():
    scene = scene_of(3, 60, 1e-4, bonded=True)
    scene.pipeline = [NeighbourSearch(1e-4, include_bonded=True), Consumer()]
    scene.run(steps=1, dt=1.0)
    c = scene.contacts
    p = scene.particles
    assert len(bonded_pairs(scene) & set(zip(c.i.tolist(), c.j.tolist()))) > 0
    assert set(zip(c.i.tolist(), c.j.tolist())) == brute_force(p.position, p.radius, 1e-4)
    np.testing.assert_array_equal(c.bond, -1)  # no pair masked


def test_search_without_a_reader_is_dropped():
    scene = scene_of(0, 10, 1e-4)
    scene.pipeline = [NeighbourSearch(1e-4), Leapfrog()]
    plan = scene.plan(show=False)
    assert "skipped: nothing later in the pipeline reads its output" in str(plan)
    assert [s.name for s in plan.active] == ["Leapfrog"]


# -- incremental upkeep: broken bonds, common motion, walls, history -------------


class Checker(System):
    """Checks the Verlet guarantees each step against brute force: every
    touching pair and every particle touching a wall is listed, no pair
    twice, and each listed pair's ``bond`` joins it (-1: no bond does)."""

    requires = ("particles",)
    reads = ("contacts.i", "contacts.j", "contacts.bond", "particles.position",
             "particles.radius",
             "bonds.i", "bonds.j", "bonds.intact", "walls.point", "walls.normal",
             "wall_contacts.wall", "wall_contacts.particle")

    def __init__(self):
        super().__init__()
        self.steps = 0

    def run(self, view):
        p, b, w = view.particles, view.bonds, view.walls
        rows = list(zip(view.contacts.i.tolist(), view.contacts.j.tolist()))
        listed = set(rows)
        assert len(listed) == len(rows)
        assert brute_force(p.position, p.radius, 0.0) <= listed  # every touching pair
        c = view.contacts
        assert_bonds_named(c.i, c.j, c.bond, b.i, b.j)
        gap = np.einsum("wpk,wk->wp", p.position[None] - w.point[:, None], w.normal) - p.radius
        on_wall = set(zip(*(a.tolist() for a in np.nonzero(gap < 0))))
        assert on_wall <= set(zip(view.wall_contacts.wall.tolist(),
                                  view.wall_contacts.particle.tolist()))
        self.steps += 1


def bonded_scene(seed, n, skin, walls=True):
    scene = scene_of(seed, n, skin, bonded=True)
    if walls:
        w = Walls()
        w.add(point=[[0, 0, -1e-3], [0, 9e-3, 0]], normal=[[0, 0, 1], [0, -1, 0]])
        scene.add(w)
    return scene


def test_bonded_pair_is_masked_until_its_bond_breaks_then_pushes():
    """Two overlapping bonded spheres shearing: their pair is listed with
    its bond and gets no contact force while the bond holds; the bond
    breaks in shear, and the very next step the same row, without a
    rebuild, pushes the spheres apart."""
    r = 1e-3
    p = Particles()
    p.add(position=[[0, 0, 0], [2 * r - 2e-5, 0, 0]], radius=r, density=2500.0,
          velocity=[[0, 0, 0], [0, 0.05, 0]])
    bonds = Bonds.from_pairs(p, [(1, 0)], radius_ratio=0.5, young=1e8, poisson=0.3,
                             tau_max=1e3, length="centre")
    scene = Scene(p, bonds)
    scene.pipeline = default_pipeline(scene, contact=HertzMindlin(1e8, 0.3), skin=1e-4)
    for step in range(20):
        scene.run(steps=1, dt=1e-7)
        c = scene.contacts
        assert (c.i.tolist(), c.j.tolist(), c.bond.tolist()) == ([0], [1], [0])
        # masked (ContactForce runs before the bond breaks within a step)
        np.testing.assert_array_equal(c.force, 0.0)
        np.testing.assert_array_equal(c.spring, 0.0)
        assert c.overlap[0] == 0.0
        if not scene.bonds.intact[0]:
            break
    else:
        raise AssertionError("the bond did not break")
    scene.run(steps=1, dt=1e-7)
    assert (c.i.tolist(), c.j.tolist()) == ([0], [1])
    assert c.overlap[0] > 0
    assert c.force[0] @ [1, 0, 0] < 0  # on sphere 0, away from sphere 1
    assert np.linalg.norm(scene.particles.force[1]) > 0
    assert c.build["pair_count"] == 1


def test_breaking_bonds_rebuild_nothing_and_a_bond_intact_again_is_masked_again():
    scene = bonded_scene(4, 80, 2e-4, walls=False)
    consumer = Consumer()
    scene.pipeline = [NeighbourSearch(2e-4), consumer,
                      ContactForce(HertzMindlin(1e8, 0.3))]
    scene.run(steps=1, dt=1e-9)
    b, c = scene.bonds, scene.contacts
    assert len(b) > 10
    before = (c.i.copy(), c.j.copy(), c.bond.copy())
    masked = np.flatnonzero(c.bond >= 0)
    np.testing.assert_array_equal(c.force[masked], 0.0)
    gone = [3, 7, 8]
    b.intact[gone] = False  # as BondBreakage does, in place
    scene.run(steps=1, dt=1e-9)
    for a, z in zip(before, (c.i, c.j, c.bond)):
        np.testing.assert_array_equal(a, z)  # the same list: no rebuild
    assert c.build["pair_count"] == 1 and c.build["count"] == 1
    rows = np.flatnonzero(np.isin(c.bond, gone))
    assert len(rows) == 3
    assert np.all(c.overlap[rows] != 0.0)  # contacts now (touching or not)
    still = np.setdiff1d(masked, rows)
    np.testing.assert_array_equal(c.force[still], 0.0)
    # a bond intact again is masked again, still without a rebuild
    b.intact[7] = True
    scene.run(steps=1, dt=1e-9)
    row = np.flatnonzero(c.bond == 7)
    np.testing.assert_array_equal(c.force[row], 0.0)
    assert c.overlap[row] == 0.0 and c.build["pair_count"] == 1
    assert consumer.misses == 0


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), skin=st.floats(5e-5, 5e-4))
def test_rigid_translation_rebuilds_no_pairs_and_equals_a_fresh_build(seed, skin):
    scene = bonded_scene(seed, 100, skin, walls=False)
    scene.particles.velocity = [3.0, -2.0, 1.5]  # m/s: 3.9 mm in 50 steps
    scene.pipeline = [NeighbourSearch(skin), Consumer(), Leapfrog()]
    p, start = scene.particles, scene.particles.position.copy()
    scene.run(steps=50, dt=2e-5)
    c = scene.contacts
    assert np.min(np.linalg.norm(p.position - start, axis=1)) > 4 * skin
    assert c.build["pair_count"] == 1 and c.build["count"] == 1
    assert scene.pipeline[1].misses == 0
    b = scene.bonds
    fresh, bond, _, _ = build_pairs(p.position, p.radius, skin, b.i, b.j, b.intact,
                                    np.empty(0, np.int64), np.empty(0, np.int64), 16)
    np.testing.assert_array_equal(np.stack([c.i, c.j], 1), fresh)
    np.testing.assert_array_equal(c.bond, bond)
    assert set(zip(c.i.tolist(), c.j.tolist())) == brute_force(p.position, p.radius, skin)
    # relative motion of more than the skin: a rebuild
    p.position[0] += 2 * skin
    scene.run(steps=1, dt=1e-5)
    assert c.build["pair_count"] == 2


def test_walls_follow_motion_towards_them_only():
    """The wall list is rebuilt, on its own, when particles approach a wall
    by more than the skin; motion along the wall, or of the wall within its
    plane, or away from it, rebuilds nothing."""
    skin = 1e-4
    scene = bonded_scene(1, 60, skin)
    scene.pipeline = [NeighbourSearch(skin), Checker()]
    scene.run(steps=1, dt=1.0)
    p, w, c = scene.particles, scene.walls, scene.contacts
    # along both walls, away from wall 1, away from wall 0; the walls slide
    for shift in ([5e-4, 0, 0], [0, -3e-4, 0], [0, 0, 3e-4]):
        p.position = p.position + shift
        w.point = w.point + [[7e-3, -5e-3, 0], [1e-3, 0, 4e-3]]  # within their planes
        scene.run(steps=1, dt=1.0)
    assert c.build["wall_count"] == 1 and c.build["pair_count"] == 1
    p.position = p.position + [0, 0, -3e-4 - 0.9 * skin]  # net 0.9 skin towards wall 0
    scene.run(steps=1, dt=1.0)
    assert c.build["wall_count"] == 1
    p.position = p.position + [0, 0, -0.2 * skin]  # net 1.1 skin
    scene.run(steps=1, dt=1.0)
    assert c.build["wall_count"] == 2 and c.build["pair_count"] == 1
    w.point = w.point + [[0, 0, 0], [0, -1.1 * skin, 0]]  # wall 1 moves towards them
    scene.run(steps=1, dt=1.0)
    assert c.build["wall_count"] == 3 and c.build["pair_count"] == 1
    w.normal = [[0, 0.1, 1], [0, -1, 0]]  # a wall turned
    scene.run(steps=1, dt=1.0)
    assert c.build["wall_count"] == 4 and c.build["pair_count"] == 1
    assert scene.pipeline[1].steps == 8


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 70), skin=st.floats(2e-5, 6e-4),
       steps=st.integers(5, 25))
def test_lists_are_supersets_of_the_touching_pairs_under_random_motion(seed, n, skin, steps):
    """Random common translations (many skins), random relative jitter
    (sometimes beyond half the skin), random breaks (and a restored bond),
    walls moving: every touching pair is listed at every step, each with
    the bond that joins it (Checker)."""
    rng = np.random.default_rng(seed)
    scene = bonded_scene(seed, n, skin)
    scene.pipeline = [NeighbourSearch(skin), Checker()]
    p, b, w = scene.particles, scene.bonds, scene.walls
    for _ in range(steps):
        scene.run(steps=1, dt=1.0)
        p.position = (p.position + rng.normal(0, 3 * skin, 3)
                      + rng.normal(0, rng.choice([0.05, 0.3]) * skin, (n, 3)))
        if len(b) and rng.random() < 0.5:
            b.intact[rng.integers(0, len(b), rng.integers(1, 4))] = False
        if len(b) and rng.random() < 0.05:
            b.intact[rng.integers(0, len(b))] = True
        w.point = w.point + rng.normal(0, skin, (2, 3))
    scene.run(steps=1, dt=1.0)
    assert scene.pipeline[1].steps == steps + 1


def test_history_is_carried_across_rebuilds():
    """Every column but i, j follows its pair across a pair rebuild and a
    wall rebuild; new pairs start with no spring."""
    skin = 1e-4
    p = Particles()
    r = 1e-3
    p.add(position=[[0, 0, 0.99e-3], [1.99e-3, 0, 0.99e-3], [4e-3, 4e-3, 4e-3],
                    [4e-3, 6.02e-3, 4e-3], [6e-3, 0, 5e-3], [8.05e-3, 0, 5e-3],
                    [-6e-3, 0, 4e-3]],
          radius=r, density=2500.0)
    bonds = Bonds.from_pairs(p, [(3, 2)], radius_ratio=0.5, young=1e8, poisson=0.3)
    w = Walls()
    w.add(point=[0, 0, 0], normal=[0, 0, 1])
    scene = Scene(p, bonds, walls=w)
    scene.pipeline = [NeighbourSearch(skin), Checker()]
    scene.run(steps=1, dt=1.0)
    c, wc = scene.contacts, scene.wall_contacts
    assert list(zip(c.i.tolist(), c.j.tolist(), c.bond.tolist())) == [(0, 1, -1), (2, 3, 0),
                                                                      (4, 5, -1)]
    assert list(zip(wc.wall.tolist(), wc.particle.tolist())) == [(0, 0), (0, 1)]
    scene.bonds.intact[0] = False
    scene.run(steps=1, dt=1.0)
    assert list(zip(c.i.tolist(), c.j.tolist())) == [(0, 1), (2, 3), (4, 5)]  # unchanged
    spring = {(0, 1): [1.0, 2.0, 3.0], (4, 5): [4.0, 5.0, 6.0], (2, 3): [-7.0, 8.0, -9.0]}
    for k, pair in enumerate(zip(c.i.tolist(), c.j.tolist())):
        c.spring[k] = spring[pair]
        c.overlap[k] = 0.1 * k
        c.force[k] = [k, -k, 2 * k]
    wc.spring[:] = [[0.5, 0, 0], [0, 0.25, 0]]
    # 4 moves off 5 (that pair goes), 6 joins 0 and the wall: a pair and a
    # wall rebuild
    p.position[4] += [-0.5 * skin, 0, 0]
    p.position[5] += [0.6 * skin, 0, 0]
    p.position[6] = [-2.0e-3 - 0.5 * skin, 0, 0.99e-3]
    scene.run(steps=1, dt=1.0)
    assert c.build["pair_count"] == 2 and c.build["wall_count"] == 2
    assert list(zip(c.i.tolist(), c.j.tolist())) == [(0, 1), (0, 6), (2, 3)]
    np.testing.assert_array_equal(c.spring, [spring[(0, 1)], [0, 0, 0], spring[(2, 3)]])
    np.testing.assert_array_equal(c.overlap[[0, 2]], [0.0, 0.1])
    np.testing.assert_array_equal(c.force[[0, 2]], [[0, 0, 0], [1, -1, 2]])
    np.testing.assert_array_equal(c.bond, [-1, -1, 0])
    assert np.isnan(c.overlap[1])  # no value until a ContactForce writes one
    assert list(zip(wc.wall.tolist(), wc.particle.tolist())) == [(0, 0), (0, 1), (0, 6)]
    np.testing.assert_array_equal(wc.spring, [[0.5, 0, 0], [0, 0.25, 0], [0, 0, 0]])


def test_check_false_rebuilds_every_run():
    scene = bonded_scene(2, 40, 1e-4)
    scene.pipeline = [NeighbourSearch(1e-4, check=False), Checker()]
    assert repr(scene.pipeline[0]) == ("NeighbourSearch(skin=0.0001, include_bonded=False, "
                                       "check=False)")
    scene.run(steps=5, dt=1.0)
    assert scene.contacts.build["pair_count"] == 5 and scene.contacts.build["wall_count"] == 5
