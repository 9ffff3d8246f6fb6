"""The Verlet list of NeighbourSearch against brute force."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, System
from viscobond.systems import Leapfrog, NeighbourSearch


class Consumer(System):
    """Reads the lists (so the on-demand search runs) and checks the Verlet
    guarantee each step: every touching pair is listed."""

    requires = ("particles",)
    reads = ("contacts.i", "contacts.j", "particles.position", "particles.radius")

    def __init__(self):
        super().__init__()
        self.misses = 0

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
    scene = scene_of(seed, n, skin, bonded)
    consumer = Consumer()
    consumer.bonded = bonded_pairs(scene)
    scene.pipeline = [NeighbourSearch(skin), consumer]
    scene.run(steps=1, dt=1.0)
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    p = scene.particles
    assert got == brute_force(p.position, p.radius, skin) - consumer.bonded
    assert np.all(np.diff(c.i * n + c.j) > 0)  # sorted, no duplicates


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_list_follows_particles_across_cells_and_grows(seed):
    skin = 2e-4
    scene = scene_of(seed, 120, skin, bonded=True, speed=2.0)
    consumer = Consumer()
    consumer.bonded = bonded_pairs(scene)
    scene.pipeline = [NeighbourSearch(skin), consumer, Leapfrog()]
    p, start = scene.particles, scene.particles.position.copy()
    scene.run(steps=100, dt=2e-5)  # the fastest move several 2.2 mm cells
    build = scene.contacts.build
    assert build["count"] > 3
    assert np.max(np.linalg.norm(p.position - start, axis=1)) > 3 * 2.2e-3
    assert consumer.misses == 0
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    assert got == brute_force(build["position"], p.radius, skin) - consumer.bonded
    # squeeze everything into a tenth of the box: far more pairs than the buffer had
    capacity = build["capacity"]
    p.position = p.position * 0.1
    p.velocity = 0.0
    scene.run(steps=1, dt=2e-5)
    c = scene.contacts
    got = set(zip(c.i.tolist(), c.j.tolist()))
    assert len(got) + len(consumer.bonded) > capacity
    assert got == brute_force(p.position, p.radius, skin) - consumer.bonded


def test_include_bonded_keeps_bonded_pairs():
    scene = scene_of(3, 60, 1e-4, bonded=True)
    scene.pipeline = [NeighbourSearch(1e-4, include_bonded=True), Consumer()]
    scene.pipeline[1].bonded = set()
    scene.run(steps=1, dt=1.0)
    c = scene.contacts
    p = scene.particles
    assert len(bonded_pairs(scene)) > 0
    assert set(zip(c.i.tolist(), c.j.tolist())) == brute_force(p.position, p.radius, 1e-4)


def test_search_without_a_reader_is_dropped():
    scene = scene_of(0, 10, 1e-4)
    scene.pipeline = [NeighbourSearch(1e-4), Leapfrog()]
    plan = scene.plan(show=False)
    assert "skipped: nothing later in the pipeline reads its output" in str(plan)
    assert [s.name for s in plan.active] == ["Leapfrog"]
