"""Periodic cells: bonds and contacts across the boundary, the deforming cell,
its Love-Weber stress and the servo on it."""

import numpy as np
import pytest

import viscobond as vb
from viscobond.studies.packings import periodic_cubic
from viscobond.systems.contact_laws import LinearSpringDashpot

R, D = 0.5e-3, 1e-3           # particle radius, spacing [m]
L = 10 * D                    # cell length along x [m]
E, NU = 1e8, 0.3


def _chain(shift, cell, sigma_max=np.inf):
    """A chain of 4 bonded spheres along x from x = L - 1.5 D, with (cell)
    the last two wrapped into the cell (x - L) and bond 1-2 across the
    boundary, or (no cell) as it is, ``shift`` added to every position."""
    x = np.array([[L - 1.5 * D, 0, 0], [L - 0.5 * D, 0, 0], [L + 0.5 * D, 0, 0],
                  [L + 1.5 * D, 0, 0]]) + shift
    rng = np.random.default_rng(7)
    v = rng.normal(scale=0.05, size=(4, 3))
    w = rng.normal(scale=20.0, size=(4, 3))
    v -= v.mean(axis=0)
    image = np.zeros((3, 3), dtype=np.int64)
    if cell is not None:
        x[2:, 0] -= L
        image[1, 0] = 1
    p = vb.Particles()
    p.add(position=x, radius=R, density=2500.0, velocity=v, angular_velocity=w)
    options = dict(radius_ratio=0.5, young=E, poisson=NU, viscosity=E * 2e-4,
                   sigma_max=sigma_max)
    b = vb.Bonds.from_pairs(p, [(0, 1), (1, 2), (2, 3)], **options) if cell is None else \
        vb.Bonds.from_pairs(p, [(0, 1), (1, 2), (2, 3)], cell=cell, image=image, **options)
    tables = {} if cell is None else {"cell": cell}
    scene = vb.Scene(p, b, **tables)
    scene.pipeline = vb.default_pipeline(scene, law=vb.Maxwell(), breakage=True)
    return scene


def test_a_chain_across_the_boundary_moves_as_the_same_chain_inside():
    cell = vb.Cell.box([L, 8 * D, 8 * D], periodic=(True, False, False))
    across = _chain(np.zeros(3), cell)
    inside = _chain(np.zeros(3), None)
    assert "+" in str(across.plan(show=False).active)  # the fused pass, with the images
    p = across.particles
    momentum = (p.mass[:, None] * p.velocity).sum(axis=0)
    scale = np.abs(p.mass[:, None] * p.velocity).sum()
    x0 = inside.particles.position.copy()
    across.run(steps=10_000, dt=2e-8)
    inside.run(steps=10_000, dt=2e-8)
    unwrapped = p.position.copy()
    unwrapped[2:, 0] += L
    u_ref = inside.particles.position - x0
    assert np.abs(u_ref).max() > 1e-6  # the chain moved, bent and twisted
    # positions to round-off of their coordinates (~L), the displacement ~1e-6 L
    assert np.abs((unwrapped - x0) - u_ref).max() <= 1e-12 * L
    for name in ("force_normal", "force_tangential", "moment_normal", "moment_tangential"):
        got, ref = getattr(across.bonds, name), getattr(inside.bonds, name)
        assert np.abs(ref).max() > 0
        assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max(), name
    drift = (p.mass[:, None] * p.velocity).sum(axis=0) - momentum
    assert np.abs(drift).max() <= 1e-13 * scale


def test_bonds_break_across_the_boundary_as_inside():
    cell = vb.Cell.box([L, 8 * D, 8 * D], periodic=(True, False, False))
    across = _chain(np.zeros(3), cell, sigma_max=1e5)  # the chain reaches 1.9e5 Pa
    inside = _chain(np.zeros(3), None, sigma_max=1e5)
    across.run(steps=3000, dt=2e-8)
    inside.run(steps=3000, dt=2e-8)
    assert not inside.bonds.intact[1]  # the bond across the boundary broke too
    np.testing.assert_array_equal(across.bonds.broken_time, inside.bonds.broken_time)
    ref = inside.particles.velocity
    assert np.abs(across.particles.velocity - ref).max() <= 1e-12 * np.abs(ref).max()


def test_from_gap_bonds_across_the_boundary_with_their_image():
    cell = vb.Cell.box([L, 8 * D, 8 * D], periodic=(True, False, False))
    p = vb.Particles()
    p.add(position=[[0.5 * D, 0, 0], [L - 0.5 * D, 0, 0], [0.5 * D, 3 * D, 0]], radius=R,
          density=2500.0)
    b = vb.Bonds.from_gap(p, 1e-9, cell=cell, radius_ratio=0.5, young=E, poisson=NU)
    assert b.i.tolist() == [0] and b.j.tolist() == [1]
    assert b.image.tolist() == [[-1, 0, 0]] and b.distance_init[0] == pytest.approx(D)
    assert b.normal[0].tolist() == [-1.0, 0.0, 0.0]


def _pair(cell, x0):
    """Two unbonded spheres approaching along x and overlapping, from x0."""
    p = vb.Particles()
    p.add(position=x0, radius=R, density=2500.0, velocity=[[0.3, 0.01, 0], [-0.3, 0, 0.02]],
          angular_velocity=[[0, 0, 50.0], [10.0, 0, 0]])
    tables = {} if cell is None else {"cell": cell}
    scene = vb.Scene(p, **tables)
    law = LinearSpringDashpot(normal_stiffness=1e4, tangential_stiffness=5e3, restitution=0.6,
                              friction=0.5)
    scene.pipeline = vb.default_pipeline(scene, contact=law)
    return scene


def test_contacts_across_the_boundary_give_the_force_of_the_pair_inside():
    cell = vb.Cell.box([L, 8 * D, 8 * D])
    x = np.array([[L - 0.51 * D, 2 * D, 2 * D], [0.5 * D, 2 * D, 2 * D]])
    across = _pair(cell, x)
    inside = _pair(None, x + [[0, 0, 0], [L, 0, 0]])
    forces = []
    for _ in range(40):
        across.run(steps=10, dt=1e-6)
        inside.run(steps=10, dt=1e-6)
        forces.append((across.particles.force.copy(), inside.particles.force.copy()))
        if len(across.contacts):
            assert across.contacts.image.tolist() == [[1, 0, 0]]
    got = np.array([f for f, _ in forces])
    ref = np.array([f for _, f in forces])
    assert np.abs(ref).max() > 1e-3  # they collided
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


def _lattice(counts=(3, 3, 3), viscosity=np.inf, **cell_options):
    x, r, cell = periodic_cubic(R, D, counts)
    p = vb.Particles()
    p.add(position=x, radius=r, density=2500.0)
    b = vb.Bonds.from_gap(p, 1e-9, cell=cell, radius_ratio=0.5, young=E, poisson=NU,
                          viscosity=viscosity)
    return vb.Scene(p, b, cell=cell)


def test_a_deforming_cell_stretches_the_lattice_homogeneously():
    scene = _lattice()
    rate, dt, steps = 10.0, 1e-7, 2000
    scene.cell.velocity_gradient[0, 2, 2] = rate
    scene.pipeline = vb.default_pipeline(
        scene, breakage=False, recorders=[vb.Recorder(vb.every(steps - 1), "cell.stress")])
    out = scene.run(steps=steps, dt=dt)
    b, c = scene.bonds, scene.cell
    # the forces are those of the state before the last step
    strain = (c.matrix[0, 2, 2] - dt * c.velocity[0, 2, 2]) / (3 * D) - 1
    assert strain == pytest.approx((1 + rate * dt) ** (steps - 1) - 1, rel=1e-12)
    area = np.pi * (0.5 * R) ** 2
    closed = E * area / b.length_init[0] * strain * D  # every axial bond
    tension = np.einsum("ij,ij->i", b.force_normal, b.normal)
    axial = np.abs(b.normal[:, 2]) > 0.5
    assert np.abs(b.image[axial]).sum() == 9  # 9 of the 27 axial bonds cross the boundary
    crossing = np.any(b.image != 0, axis=1)
    # across the boundary as inside, to round-off; the closed form to the
    # round-off of the 2000 increments summed into each force
    assert np.abs(tension[axial & crossing] / tension[axial & ~crossing].mean() - 1).max() \
        <= 1e-14
    assert np.abs(tension[axial] / closed - 1).max() <= 1e-11
    assert np.abs(b.force_normal[~axial]).max() == 0.0
    assert np.abs(scene.particles.force).max() <= 1e-12 * closed
    # Love-Weber: sigma_zz = F / D^2 (cross-section per bond), at the sample's step
    stress = out["cell_stress"].values[-1, 0]
    assert stress[2, 2] == pytest.approx(tension[axial].mean() / D**2, rel=1e-14)
    assert stress[2, 2] == pytest.approx(closed / D**2, rel=1e-11)
    assert np.abs(stress - np.diag(np.diag(stress))).max() <= 1e-12 * stress[2, 2]


def test_the_cell_servo_holds_a_stress():
    scene = _lattice(viscosity=E * 4e-4)
    target = 2e4
    dt = 1e-7
    area = np.pi * (0.5 * R) ** 2
    modulus = E * area / (scene.bonds.length_init[0] * D)
    servo = vb.Servo(target, gain=0.8 / (dt * modulus), max_speed=1e3, cell="z")
    scene.pipeline = vb.default_pipeline(scene, breakage=False, servos=[servo],
                                         recorders=[vb.Recorder(vb.every(10), "cell.stress")])
    out = scene.run(steps=400, dt=dt)
    s = out["cell_stress"].values[:, 0, 2, 2]
    # the proportional servo lags a creeping Maxwell sample by dt / (q tau) (its docstring)
    lag = dt / (0.8 * 4e-4)
    assert np.abs(s[5:] / target - 1).max() <= 1.2 * lag
    assert np.abs(s[5:] / target - 1).min() >= 0.8 * lag


def test_bad_cells_are_refused_before_the_run():
    with pytest.raises(vb.TableError, match="det H"):
        vb.Cell.from_matrix(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(vb.TableError, match="lengths"):
        vb.Cell.box([1.0, 0.0, 1.0])
    with pytest.raises(vb.TableError, match="no axis is periodic"):
        vb.Cell.box([1.0, 1.0, 1.0], periodic=(False, False, False))
    with pytest.raises(ValueError, match="thick across axis x"):
        vb.Bonds.from_gap(*_thin(), 1e-9, cell=vb.Cell.box([1.5 * R, 1, 1]), radius_ratio=0.5,
                          young=E, poisson=NU)
    with pytest.raises(ValueError, match="Servo.cell"):
        vb.Servo(1.0, gain=1.0, max_speed=1.0, cell="w")
    with pytest.raises(ValueError, match="Servo.area"):
        vb.Servo(1.0, area=1.0, gain=1.0, max_speed=1.0, cell="z")
    scene = _lattice()
    scene.pipeline = vb.default_pipeline(scene, law=vb.Elastic(), breakage=False)
    with pytest.raises(ValueError, match="across the periodic"):
        scene.run(steps=1, dt=1e-7)


def _thin():
    p = vb.Particles()
    p.add(position=[[0.5 * R, 0, 0], [0.5 * R, 0.5, 0]], radius=0.4 * R, density=1.0)
    return (p,)


def _granular(check):
    """A loose periodic lattice of unbonded spheres with random velocities in
    a cell compressed and sheared."""
    x, r, cell = periodic_cubic(R, 2.05 * R, (4, 4, 3))
    p = vb.Particles()
    p.add(position=x, radius=r, density=2500.0,
          velocity=np.random.default_rng(3).normal(scale=0.05, size=x.shape))
    cell.velocity_gradient = [[[-40.0, 30.0, 0], [0, -40.0, 0], [0, 0, -40.0]]]
    scene = vb.Scene(p, cell=cell)
    law = LinearSpringDashpot(normal_stiffness=1e3, tangential_stiffness=5e2, restitution=0.6,
                              friction=0.5)
    scene.pipeline = vb.default_pipeline(scene, contact=law)
    scene.pipeline[0] = vb.NeighbourSearch(skin=0.1 * R, check=check)
    return scene


def test_the_pair_list_of_a_deforming_cell_misses_no_contact():
    """Rebuilt only when the class docstring's bound says so, the list gives
    the forces of one rebuilt every step (contacts across the boundary
    included)."""
    lazy, eager = _granular(True), _granular(False)
    touching = crossing = 0
    for _ in range(12):
        lazy.run(steps=50, dt=2e-6)
        eager.run(steps=50, dt=2e-6)
        np.testing.assert_array_equal(lazy.particles.force, eager.particles.force)
        c = eager.contacts
        touching += np.count_nonzero(c.overlap > 0)
        crossing += np.count_nonzero((c.overlap > 0) & np.any(c.image != 0, axis=1))
    assert crossing > 0 and touching > crossing
    assert 1 < lazy.contacts.build["pair_count"] < eager.contacts.build["pair_count"]


def test_a_bond_broken_across_the_boundary_is_a_contact_at_its_image():
    cell = vb.Cell.box([L, 8 * D, 8 * D], periodic=(True, False, False))
    p = vb.Particles()
    p.add(position=[[L - 0.5 * D, 2 * D, 2 * D], [0.5 * D, 2 * D, 2 * D]], radius=R,
          density=2500.0, velocity=[[0.5, 0, 0], [-0.5, 0, 0]])
    b = vb.Bonds.from_gap(p, 1e-9, cell=cell, radius_ratio=0.5, young=E, poisson=NU,
                          sigma_max=1e3)
    scene = vb.Scene(p, b, cell=cell)
    law = LinearSpringDashpot(normal_stiffness=1e4, tangential_stiffness=5e3)
    scene.pipeline = vb.default_pipeline(scene, contact=law)
    scene.run(steps=80, dt=1e-7)
    assert not b.intact[0] and scene.contacts.build["pair_count"] == 1  # unmasked, not rebuilt
    c = scene.contacts
    assert c.i.tolist() == [0] and c.j.tolist() == [1] and c.image.tolist() == [[1, 0, 0]]
    assert c.bond.tolist() == [0]
    x = p.position - 1e-7 * p.velocity  # where the last ContactForce saw them
    assert c.overlap[0] == pytest.approx(2 * R - (x[1, 0] + L - x[0, 0]), rel=1e-9)
