"""The fused bond pass (systems/bond_step.py): the plan fuses BondKinematics,
BondForce(Maxwell) and BondBreakage only when nothing else reads the work
columns; the fused pass gives the unfused pipeline's states bit for bit
(serial) and, in parallel, the same results whatever the thread count; the
block colouring never puts two blocks that share a particle in one colour."""

import numba
import numpy as np
import pytest

import viscobond.systems.bond_step as bond_step
from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Maxwell
from viscobond.systems.bond_step import BondStep
from viscobond.systems.kernels.bond_step import colour_blocks

COLUMNS = ("position", "velocity", "angular_velocity", "force_normal", "force_tangential",
           "moment_normal", "moment_tangential", "intact")


def block(n=6, seed=1):
    """A jittered cubic block of n^3 spheres, random velocities and spins,
    bonds to every neighbour within the gap, strengths that break a few."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3) * 2e-3
    p = Particles()
    p.add(position=g + rng.uniform(-2e-5, 2e-5, g.shape), radius=1e-3, density=2500.0)
    p.velocity = rng.normal(0, 0.05, g.shape)
    p.angular_velocity = rng.normal(0, 50.0, g.shape)
    b = Bonds.from_gap(p, 1e-4, radius_ratio=0.5, young=1e8, poisson=0.3, viscosity=1e8 * 2e-6)
    b.sigma_max = rng.uniform(2e4, 2e6, len(b))
    return p, b


def run(p, b, law, fuse, steps=300, dt=2e-7):
    scene = Scene(p, b)
    extra = [] if fuse else [Recorder(every(10**9), "increment_normal")]  # blocks fusion
    scene.pipeline = default_pipeline(scene, law=law, recorders=extra)
    assert any(isinstance(s, BondStep) for s in scene.plan(show=False).active) == fuse
    scene.run(steps=steps, dt=dt, progress=False)
    return {c: np.array(getattr(p if hasattr(p, c) else b, c)) for c in COLUMNS}


@pytest.mark.parametrize("relaxation", ["explicit", "exponential", "trapezoidal"])
def test_fused_serial_pass_is_the_unfused_pipeline_bit_for_bit(relaxation):
    """Strengths checked but never reached: the same bits. With bonds
    breaking, the unfused pipeline adds a breaking bond's loads and takes them
    back (a + f - f, not exactly a), the fused pass never adds them: the same
    bonds break on the same steps and the states agree to round-off."""
    def strong():
        p, b = block()
        b.sigma_max = 1e12
        return p, b

    want = run(*strong(), Maxwell(relaxation), fuse=False)
    got = run(*strong(), Maxwell(relaxation), fuse=True)
    assert want["intact"].all()
    for c in COLUMNS:
        np.testing.assert_array_equal(got[c], want[c], err_msg=c)
    want = run(*block(), Maxwell(relaxation), fuse=False)
    got = run(*block(), Maxwell(relaxation), fuse=True)
    assert 0 < want["intact"].sum() < want["intact"].size  # some bonds broke
    np.testing.assert_array_equal(got["intact"], want["intact"])
    for c in COLUMNS[:-1]:
        assert np.abs(got[c] - want[c]).max() <= 1e-12 * np.abs(want[c]).max(), c


def test_fused_pass_with_large_rotations_is_the_unfused_pipeline_bit_for_bit():
    """Bonds turning by more than a = 0.02 rad in a step leave the fused
    pass's vectorised loop (its tan(a / 2) / (a / 2) is a series below that)
    and are redone with tan: still the unfused pipeline's bits."""
    def spinning():
        p, b = block(seed=3)
        b.young = 1e3  # soft: dt = 2e-5 s is stable, and 1500 rad/s turns 0.03 rad a step
        b.sigma_max = 1e12
        p.angular_velocity = np.random.default_rng(4).normal(0, 1500.0, p.position.shape)
        return p, b

    p, b = spinning()
    phi = 0.5 * 2e-5 * (p.angular_velocity[b.i] + p.angular_velocity[b.j])
    large = 0.25 * (phi**2).sum(1) >= 1e-4
    assert 0.05 < large.mean() < 0.95  # both paths taken
    want = run(*spinning(), Maxwell("exponential"), fuse=False, steps=20, dt=2e-5)
    got = run(*spinning(), Maxwell("exponential"), fuse=True, steps=20, dt=2e-5)
    for c in COLUMNS:
        np.testing.assert_array_equal(got[c], want[c], err_msg=c)


def test_fused_pass_with_half_turns_is_the_unfused_pipeline_bit_for_bit():
    """Bonds whose stored normal points against the current one (the frame
    turns by a half turn: onto's other branch) leave the fused pass's
    vectorised loop and are redone with the general formulas: still the
    unfused pipeline's bits."""
    def flipped():
        p, b = block(seed=5)
        rng = np.random.default_rng(6)
        b.sigma_max = 1e12
        p.velocity[:] = 0.0  # at rest: the flipped normals stay exactly opposed
        p.angular_velocity[:] = 0.0
        flip = np.arange(len(b)) % 3 == 0
        b.normal[flip] *= -1.0
        b.force_tangential = rng.normal(0, 1e-3, (len(b), 3))  # state the frame turns
        b.moment_tangential = rng.normal(0, 1e-7, (len(b), 3))
        return p, b, flip

    p, b, flip = flipped()
    n = p.position[b.j] - p.position[b.i]
    n /= np.linalg.norm(n, axis=1)[:, None]
    assert ((b.normal * n).sum(1)[flip] <= -1.0 + 1e-15).all()
    want = run(*flipped()[:2], Maxwell("exponential"), fuse=False, steps=5)
    got = run(*flipped()[:2], Maxwell("exponential"), fuse=True, steps=5)
    for c in COLUMNS:
        np.testing.assert_array_equal(got[c], want[c], err_msg=c)


def test_parallel_pass_is_deterministic_across_thread_counts(monkeypatch):
    """Small blocks (8 bonds) and the parallel kernel forced: 1 and 2 threads
    give identical bits; against the serial unfused order they differ only by
    the order of the sums into the particles (round-off)."""
    monkeypatch.setattr(bond_step, "PARALLEL_MIN", 1)
    monkeypatch.setattr(bond_step, "BLOCKS_PER_COLOUR", 1)
    monkeypatch.setattr(bond_step, "BLOCK", 8)
    threads = numba.get_num_threads()
    results = []
    try:
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            results.append(run(*block(), Maxwell("exponential"), fuse=True))
    finally:
        numba.set_num_threads(threads)
    for c in COLUMNS:
        np.testing.assert_array_equal(results[0][c], results[1][c], err_msg=c)
    want = run(*block(), Maxwell("exponential"), fuse=False)
    np.testing.assert_array_equal(results[0]["intact"], want["intact"])
    for c in COLUMNS[:-1]:
        scale = np.abs(want[c]).max()
        assert np.abs(results[0][c] - want[c]).max() <= 1e-12 * scale, c


class _Unfusable(Maxwell):
    """A law with only an update of its own (no per-bond kernel)."""

    kernel = None


def test_plan_fuses_every_law_with_a_kernel_and_keeps_the_others_unfused():
    from viscobond.systems.bond_laws import Burgers, Elastic, KelvinVoigt

    p, b = block(3)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"))
    plan = scene.plan(show=False)
    assert [s.name for s in plan.active] == ["BondStep", "Leapfrog"]
    assert "fused: BondKinematics() + BondForce(Maxwell(" in str(plan)
    assert all(r.runs for r in plan.rows)  # the rows still list what the user wrote
    for law in (Elastic(), KelvinVoigt(), Burgers(), Burgers(relax_moments=True)):
        scene.pipeline = default_pipeline(scene, law=law)
        assert [s.name for s in scene.plan(show=False).active] == ["BondStep", "Leapfrog"], law
    scene.pipeline = default_pipeline(scene, law=_Unfusable())
    assert "BondStep" not in [s.name for s in scene.plan(show=False).active]


def test_length_is_refreshed_after_a_fused_run():
    p, b = block(3)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"), breakage=False)
    scene.run(steps=50, dt=2e-8, progress=False)
    d = np.linalg.norm(p.position[b.j] - p.position[b.i], axis=1)
    want = d - 2 * np.sqrt(p.radius[b.i] ** 2 - b.radius**2)
    np.testing.assert_allclose(b.length, want, rtol=0, atol=1e-18)


@pytest.mark.parametrize("size", [1, 8, 64])
def test_colour_blocks_never_share_a_particle_within_a_colour(size):
    p, b = block(5, seed=3)
    order = np.random.default_rng(0).permutation(len(b))  # a scrambled bond order too
    for i, j in ((b.i, b.j), (b.i[order], b.j[order])):
        colour, count = colour_blocks(i, j, len(p), size)
        assert count > 0
        owner = {}
        for k, c in enumerate(colour):
            for q in np.concatenate([i[k * size:(k + 1) * size], j[k * size:(k + 1) * size]]):
                assert owner.setdefault((c, int(q)), k) == k


def test_profile_times_every_running_system():
    p, b = block(3)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"))
    scene.run(steps=20, dt=2e-8, progress=False, profile=True)
    names = list(scene.timings)
    assert names[0] == "accumulators" and names[-1] == "Leapfrog()"
    assert names[1].startswith("BondKinematics() + BondForce(")
    assert all(t >= 0 for t in scene.timings.values()) and sum(scene.timings.values()) > 0


def test_a_scrambled_bond_table_is_visited_in_z_order_with_the_same_physics(monkeypatch):
    """Bonds listed in random order: the natural blocks need too many colours,
    the pass visits them in Z-order of their midpoints instead; states (in
    the user's order) agree with the unfused pipeline to round-off, and 1 and
    2 threads agree bit for bit."""
    monkeypatch.setattr(bond_step, "PARALLEL_MIN", 1)
    monkeypatch.setattr(bond_step, "BLOCKS_PER_COLOUR", 1)
    monkeypatch.setattr(bond_step, "BLOCK", 8)

    def scrambled():
        p, b = block()
        perm = np.random.default_rng(5).permutation(len(b))
        s = Bonds.from_pairs(p, np.c_[b.i, b.j][perm], radius_ratio=0.5, young=1e8,
                             poisson=0.3, viscosity=1e8 * 2e-6)
        s.sigma_max = b.sigma_max[perm]
        return p, s

    p, b = scrambled()
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"))
    plan = scene.plan(show=False)
    step = plan.active[0]
    step.start(scene, plan)
    visit = step._blocks[0]
    assert not np.array_equal(visit, np.arange(len(b)))  # Z-order, not the table's
    assert sorted(visit) == list(range(len(b)))
    want = run(*scrambled(), Maxwell("exponential"), fuse=False)
    threads = numba.get_num_threads()
    results = []
    try:
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            results.append(run(*scrambled(), Maxwell("exponential"), fuse=True))
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(results[0]["intact"], want["intact"])
    assert 0 < want["intact"].sum() < want["intact"].size
    for c in COLUMNS:
        np.testing.assert_array_equal(results[0][c], results[1][c], err_msg=c)
        if c != "intact":
            assert np.abs(results[0][c] - want[c]).max() <= 1e-12 * np.abs(want[c]).max(), c


def test_fused_pass_in_a_deforming_periodic_cell_is_the_unfused_pipeline_bit_for_bit():
    """A jittered block filling a cell periodic along x and y (bonded across
    both boundaries) stretched along x and sheared: the fused pass gathers
    each bond's particle j at its image x_j + H k moving at v_j + Hdot k,
    the same bits as the unfused periodic kinematics, and refreshes the
    lengths from the final positions with the images."""
    import viscobond as vb
    from viscobond.studies.packings import periodic_cubic

    def scene(fuse):
        x, r, cell = periodic_cubic(1e-3, 2e-3, (4, 4, 3), periodic=(True, True, False))
        cell.velocity_gradient = [[[30.0, 10.0, 0.0], [0.0, -5.0, 0.0], [0.0, 0.0, 0.0]]]
        rng = np.random.default_rng(4)
        p = Particles()
        p.add(position=x + rng.uniform(-2e-5, 2e-5, x.shape), radius=r, density=2500.0,
              velocity=rng.normal(0, 0.05, x.shape), angular_velocity=rng.normal(0, 50, x.shape))
        b = Bonds.from_gap(p, 1e-4, cell=cell, radius_ratio=0.5, young=1e8, poisson=0.3,
                           viscosity=1e8 * 2e-6)
        s = vb.Scene(p, b, cell=cell)
        extra = [] if fuse else [Recorder(every(10**9), "increment_normal")]  # blocks fusion
        s.pipeline = default_pipeline(s, law=Maxwell("exponential"), recorders=extra)
        assert any(isinstance(a, BondStep) for a in s.plan(show=False).active) == fuse
        return s

    got, want = scene(True), scene(False)
    assert np.abs(got.bonds.image).sum() > 0  # bonds across the boundary
    for s in (got, want):
        s.run(steps=300, dt=2e-7, progress=False)
    for c in COLUMNS:
        table = got.particles if hasattr(got.particles, c) else got.bonds
        other = want.particles if table is got.particles else want.bonds
        np.testing.assert_array_equal(getattr(table, c), getattr(other, c), err_msg=c)
    assert np.abs(want.bonds.force_normal).max() > 0
    p, b = got.particles, got.bonds
    rc = p.position[b.j] + b.image @ got.cell.matrix[0].T - p.position[b.i]
    want_length = np.linalg.norm(rc, axis=1) - 2 * np.sqrt(p.radius[b.i] ** 2 - b.radius**2)
    np.testing.assert_allclose(b.length, want_length, rtol=0, atol=1e-18)


def _layout(n):
    """(bonds, block size, colours) the fused pass of an n^3 block chose."""
    p, b = block(n)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"))
    plan = scene.plan(show=False)
    step = next(s for s in plan.active if isinstance(s, BondStep))
    step.start(scene, plan)
    return len(b), step._blocks[1], len(step._blocks[3]) - 1


def test_the_pass_is_shared_out_only_where_colours_hold_enough_blocks(monkeypatch):
    """From PARALLEL_MIN bonds the blocks of BLOCK bonds are coloured; a
    colouring with fewer than BLOCKS_PER_COLOUR blocks a colour (too little
    for a second thread between the colours' barriers) runs as one block."""
    bonds, size, colours = _layout(8)  # 1344 bonds: 6 blocks in 2 colours
    assert bonds >= bond_step.PARALLEL_MIN and size == bond_step.BLOCK
    assert -(-bonds // size) >= bond_step.BLOCKS_PER_COLOUR * colours > 1
    few, size, colours = _layout(6)  # 540 bonds: below PARALLEL_MIN
    assert few < bond_step.PARALLEL_MIN and (size, colours) == (few, 1)
    monkeypatch.setattr(bond_step, "PARALLEL_MIN", 1)
    p, b = block(6)  # coloured, its 3 blocks would take 2 colours: too few, one block
    assert colour_blocks(b.i, b.j, len(p), bond_step.BLOCK)[1] == 2
    assert _layout(6) == (few, few, 1)
