"""Triangle-mesh walls: sphere-triangle contacts against the analytic plane,
line and point, no double counting on shared edges and corners, the meshed
incline against its closed form, the rigid motion and its reaction, the
neighbour search's mesh list, checkpoints.

The references are the plane wall (components.Walls), whose contact is the
same law on the analytic plane: a sphere touching a line or a point touches
the plane through the contact point normal to the line of centres, so a
plane wall placed there is the analytic line and point contact.
"""

import math

import numpy as np
import pytest

from viscobond.components import Particles, Walls
from viscobond.components.meshes import Meshes, Triangles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.engine.table import TableError
from viscobond.systems import Recorder
from viscobond.systems.contact_force import MeshMotion
from viscobond.systems.contact_laws import HertzMindlin, LinearSpringDashpot
from viscobond.systems.kernels.mesh import triangle_gap

R, RHO = 1e-3, 2500.0
G = 9.81


def law_of(kind="hertz", friction=0.5, restitution=0.3):
    if kind == "hertz":
        return HertzMindlin(1e7, 0.3, restitution=restitution, friction=friction)
    return LinearSpringDashpot(3e3, 2e3, restitution=restitution, friction=friction)


def rotation(axis, angle):
    """The rotation matrix of ``angle`` about ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + 2 * math.sin(angle / 2) ** 2 * K @ K


#: an oblique frame: the meshed plane is its (u, v) plane, NORMAL its normal
FRAME = rotation([1.0, -2.0, 0.5], 0.7)
NORMAL = FRAME[:, 2]


def fan(n=6, size=4 * R):
    """A flat fan of n triangles around a centre corner, in FRAME's plane:
    (points, faces); its edges all meet at the centre."""
    angle = 2 * np.pi * (np.arange(n) + 0.3) / n
    rim = np.c_[size * np.cos(angle), size * np.sin(angle), np.zeros(n)]
    points = np.vstack([[0.0, 0.0, 0.0], rim]) @ FRAME.T
    faces = [[0, 1 + k, 1 + (k + 1) % n] for k in range(n)]
    return points, faces


def mesh_scene(particles, surfaces, law, gravity=None, motion=None, recorders=()):
    """A scene of ``particles`` and one mesh per (points, faces) surface;
    ``motion`` (origin, velocity, angular_velocity) for the first mesh."""
    meshes, triangles = Meshes(), Triangles()
    for k, surface in enumerate(surfaces):
        meshes.add()
        triangles.add_surface(surface, mesh=k)
    if motion is not None:
        origin, velocity, omega = motion
        meshes.origin[0], meshes.velocity[0], meshes.angular_velocity[0] = origin, velocity, omega
    scene = Scene(particles, meshes=meshes, triangles=triangles)
    scene.pipeline = default_pipeline(scene, contact=law, gravity=gravity,
                                      recorders=list(recorders))
    return scene


def wall_scene(particles, points, normals, law, gravity=None, recorders=()):
    walls = Walls()
    walls.add(point=points, normal=normals)
    scene = Scene(particles, walls=walls)
    scene.pipeline = default_pipeline(scene, contact=law, gravity=gravity,
                                      recorders=list(recorders))
    return scene


def sphere(position, velocity=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), **columns):
    x = np.reshape(position, (-1, 3))
    p = Particles()
    p.add(position=x, radius=R, density=RHO,
          velocity=np.broadcast_to(np.reshape(velocity, (-1, 3)), x.shape),
          angular_velocity=np.broadcast_to(np.reshape(omega, (-1, 3)), x.shape), **columns)
    return p


def loads(scene):
    """(force, torque) on the particles after one step."""
    scene.run(steps=1, dt=1e-6)
    return scene.particles.force.copy(), scene.particles.torque.copy()


def assert_close(got, want, rel=1e-12):
    scale = np.abs(want).max()
    assert scale > 0
    np.testing.assert_allclose(got, want, rtol=0, atol=rel * scale)


# -- 1. one contact on a face, an edge, a corner --------------------------------------

RNG = np.random.default_rng(7)
#: in-plane points of the fan: random ones, its centre corner, an edge's midpoint
FAN_POINTS = [*RNG.uniform(-2 * R, 2 * R, (6, 2)), (0.0, 0.0),
              tuple(0.5 * 4 * R * np.array([math.cos(2 * np.pi * 0.3 / 6),
                                            math.sin(2 * np.pi * 0.3 / 6)]))]


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("uv", FAN_POINTS)
def test_sphere_on_a_meshed_plane_feels_the_plane(kind, uv):
    """Anywhere over a flat fan, on its shared corner and edges included,
    the sphere touches once, with the plane wall's force and torque."""
    law = law_of(kind)
    x = FRAME @ [uv[0], uv[1], R - 2e-5]
    v, w = RNG.normal(0, 0.01, 3), RNG.normal(0, 5.0, 3)
    mesh = mesh_scene(sphere(x, v, w), [fan()], law)
    wall = wall_scene(sphere(x, v, w), [[0, 0, 0]], [NORMAL], law)
    for _ in range(3):  # the spring builds up over the steps
        got, want = loads(mesh), loads(wall)
        assert_close(got[0], want[0])
        assert_close(got[1], want[1])
    assert np.count_nonzero(mesh.mesh_contacts.feature >= 0) == 1
    assert_close(mesh.meshes.force[0], -got[0][0])


def roof(slope=math.radians(25)):
    """Two triangles meeting at a convex ridge along x (z = 0), sloping down."""
    L = 5 * R
    drop = L * math.tan(slope)
    points = [[-L, 0, 0], [L, 0, 0], [0, -L, -drop], [0, L, -drop]]
    return np.array(points), [[0, 1, 3], [1, 0, 2]]


def pyramid(slope=math.radians(25)):
    """Four triangles meeting at a convex apex at the origin."""
    L = 5 * R
    drop = L * math.tan(slope)
    points = [[0, 0, 0], [L, 0, -drop], [0, L, -drop], [-L, 0, -drop], [0, -L, -drop]]
    return np.array(points), [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("where", ["edge", "corner"])
def test_sphere_on_an_edge_or_corner_feels_the_line_or_point(kind, where):
    """On the ridge of a roof, the analytic line contact; on the apex of a
    pyramid, the point contact: the plane through the contact point normal
    to the line from it to the centre. Once, not once per triangle."""
    law = law_of(kind)
    if where == "edge":
        surface = roof()
        contact = np.array([0.7e-3, 0.0, 0.0])  # on the ridge (the x axis)
        off = np.array([0.0, 0.2, 1.0])
    else:
        surface = pyramid()
        contact = np.zeros(3)
        off = np.array([0.15, -0.2, 1.0])
    off /= np.linalg.norm(off)
    x = contact + (R - 3e-5) * off
    v, w = np.array([0.01, -0.003, -0.02]), np.array([3.0, -1.0, 2.0])
    mesh = mesh_scene(sphere(x, v, w), [surface], law)
    got = loads(mesh)
    wall = wall_scene(sphere(x, v, w), [contact], [off], law)
    want = loads(wall)
    assert_close(got[0], want[0])
    assert_close(got[1], want[1])
    kept = mesh.mesh_contacts.feature[mesh.mesh_contacts.feature >= 0]
    assert kept.size == 1 and kept[0] > 0  # one row, an edge or a corner


def test_two_faces_of_a_concave_corner_are_two_contacts():
    """A sphere in the valley of two meshed planes touches both: the sum of
    the two plane walls."""
    law = law_of()
    L = 5 * R
    floor = ([[-L, -L, 0], [L, -L, 0], [L, L, 0], [-L, L, 0]], [[0, 1, 2], [0, 2, 3]])
    side = ([[-L, 0, 0], [L, 0, 0], [L, 0, 2 * L], [-L, 0, 2 * L]], [[0, 1, 2], [0, 2, 3]])
    x = [0.3e-3, R - 2e-5, R - 3e-5]
    v = [0.01, -0.02, -0.01]
    mesh = mesh_scene(sphere(x, v), [(np.vstack([floor[0], side[0]]),
                                       np.vstack([floor[1], np.add(side[1], 4)]))], law)
    wall = wall_scene(sphere(x, v), [[0, 0, 0], [0, 0, 0]], [[0, 0, 1], [0, 1, 0]], law)
    assert_close(loads(mesh)[0], loads(wall)[0])
    assert np.count_nonzero(mesh.mesh_contacts.feature >= 0) == 2


# -- 2. sliding across a shared edge, and down a meshed incline ---------------------

#: the direction a sphere slides down the incline, across the strip's edges
DOWN = np.array([math.cos(math.radians(20)), math.sin(math.radians(20)), 0.0])


CELLS = (40, 12)
#: the strip's grid spacing along x
SPACING = 14 * R / CELLS[0]


def strip(length=12 * R, width=4 * R, cells=CELLS):
    """A triangulated rectangle in the plane z = 0 (so that the plane's
    distance is exact, in the mesh as in the wall), from x = -2 R: every
    rectangle of the grid split along a diagonal, so a sphere sliding along
    DOWN crosses edges of all three kinds."""
    u = np.linspace(-2 * R, length, cells[0] + 1)
    v = np.linspace(-width / 2, width / 2, cells[1] + 1)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    points = np.c_[uu.ravel(), vv.ravel(), np.zeros(uu.size)]
    faces = []
    for a in range(cells[0]):
        for b in range(cells[1]):
            k = a * (cells[1] + 1) + b
            faces += [[k, k + cells[1] + 1, k + cells[1] + 2], [k, k + cells[1] + 2, k + 1]]
    return points, faces


def incline(theta, friction, on, kind="hertz", duration=0.05, lateral=0.0):
    """A sphere (no rotation) resting at its static overlap on the plane
    z = 0, gravity tilted by ``theta`` from -z towards DOWN: a plane wall
    (``on="wall"``) or the triangulated strip (``"mesh"``); ``lateral``
    moves it across DOWN (0: it starts on a corner)."""
    law = law_of(kind, friction=friction)
    along, normal = DOWN, np.array([0.0, 0.0, 1.0])
    m = RHO * 4 / 3 * math.pi * R**3
    weight = m * G * math.cos(theta)
    if kind == "hertz":
        e_star = 1e7 / (2 * (1 - 0.3**2))
        g_star = 1e7 / (2 * 1.3) / (2 * 1.7)
        d = (weight / (4 / 3 * e_star * math.sqrt(R))) ** (2 / 3)
        s_t = 8 * g_star * math.sqrt(R * d)
    else:
        d, s_t = weight / law.k_n, law.k_t
    period = 2 * math.pi * math.sqrt(m / s_t)
    dt = period / 50
    x0 = np.array([0.0, 0.0, R - d]) + lateral * np.cross(normal, along)
    g = G * (-math.cos(theta) * normal + math.sin(theta) * along)
    record = [Recorder(every(1), "position", "velocity", "force")]
    p = sphere(x0, fixed_rotation=True)
    if on == "wall":
        scene = wall_scene(p, [[0, 0, 0]], [normal], law, gravity=g, recorders=record)
    else:
        scene = mesh_scene(p, [strip()], law, gravity=g, recorders=record)
    ds = scene.run(steps=round(duration / dt), dt=dt)
    return dict(ds=ds, scene=scene, x0=x0, along=along, f_t=m * G * math.sin(theta), s_t=s_t,
                period=period, dt=dt)


@pytest.mark.parametrize("lateral", [0.0, 1e-4])
def test_sliding_across_edges_feels_the_plane_at_every_step(lateral):
    """Sliding down the strip across edges of all three directions, from a
    start on an edge (lateral = 0) or inside a face, the force is the plane
    wall's at every step: no jump where the contact passes from one triangle
    to the next (its tangential spring goes with it)."""
    mesh = incline(math.radians(35), 0.5, "mesh", lateral=lateral, duration=0.03)
    wall = incline(math.radians(35), 0.5, "wall", lateral=lateral, duration=0.03)
    got, want = mesh["ds"].force.values[:, 0], wall["ds"].force.values[:, 0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    travelled = (mesh["ds"].position.values[-1, 0] - mesh["x0"]) @ mesh["along"]
    assert travelled > 2 * SPACING  # across several triangles


@pytest.mark.parametrize("lateral", [0.0, 1e-4], ids=["on-an-edge", "on-a-face"])
@pytest.mark.parametrize("kind", ["hertz", "linear"])
def test_sphere_on_a_meshed_incline_sticks_below_the_friction_angle(kind, lateral):
    run = incline(math.radians(15), 0.5, "mesh", kind=kind, duration=0.02, lateral=lateral)
    ds = run["ds"]
    along = (ds.position.values[:, 0] - run["x0"]) @ run["along"]
    late = slice(len(along) // 2, None)
    # at rest on the Mindlin (linear) spring's displacement S_t u = m g sin(theta)
    assert np.ptp(along[late]) <= 1e-6 * run["f_t"] / run["s_t"]
    assert along[-1] == pytest.approx(run["f_t"] / run["s_t"], rel=1e-6)


@pytest.mark.parametrize("kind", ["hertz", "linear"])
def test_sphere_on_a_meshed_incline_slides_above_the_friction_angle(kind):
    theta, mu = math.radians(35), 0.5
    run = incline(theta, mu, "mesh", kind=kind)
    ds = run["ds"]
    t = ds.time.values - 0.5 * run["dt"]  # half-step velocities
    v = ds.velocity.values[:, 0] @ run["along"]
    after = t > 10 * run["period"]
    a = np.polyfit(t[after], v[after], 1)[0]
    # constant forces once it slides, integrated exactly by leapfrog: the
    # fit is good to round-off, far inside 1e-6
    assert a == pytest.approx(G * (math.sin(theta) - mu * math.cos(theta)), rel=1e-6)
    travelled = (ds.position.values[-1, 0] - run["x0"]) @ run["along"]
    assert travelled > 5 * SPACING


# -- 3. motion and reaction -----------------------------------------------------------

def test_mesh_motion_is_the_exact_rigid_motion():
    points, faces = fan()
    meshes, triangles = Meshes(), Triangles()
    meshes.add(origin=[1e-3, 2e-3, -1e-3], velocity=[0.1, -0.2, 0.05],
               angular_velocity=[3.0, -2.0, 5.0])
    triangles.add_surface((points, faces), mesh=0)
    start = triangles.vertices.copy()
    scene = Scene(sphere([1.0, 1.0, 1.0]), meshes=meshes, triangles=triangles)
    scene.pipeline = [MeshMotion()]
    dt, steps = 1e-3, 100
    scene.run(steps=steps, dt=dt)
    omega = np.array([3.0, -2.0, 5.0])
    turn = rotation(omega, np.linalg.norm(omega) * dt * steps)
    shift = np.array([0.1, -0.2, 0.05]) * dt * steps
    origin = np.array([1e-3, 2e-3, -1e-3])
    want = origin + shift + (start - origin) @ turn.T
    # each step's rotation and sum cost a few eps of the coordinates
    bound = steps * 4 * np.finfo(float).eps * np.abs(want).max()
    np.testing.assert_allclose(triangles.vertices, want, rtol=0, atol=bound)
    np.testing.assert_allclose(meshes.origin[0], origin + shift, rtol=0, atol=bound)


def test_reaction_of_a_rotating_mesh_balances_its_loads():
    """Spheres hit by a spinning, moving fan: at every step the mesh's force
    and its torque about its origin are minus the particles' total force
    and moment about that point (Newton's third law, all the contacts'
    levers and rolling torques included)."""
    points, faces = fan(size=6 * R)
    rng = np.random.default_rng(3)
    uv = rng.uniform(-4 * R, 4 * R, (6, 2))
    uv[:, 0] += 2.5 * R * np.arange(6) - 6 * R  # apart: no sphere-sphere contact
    x = np.c_[uv, np.full(6, 0.9 * R)] @ FRAME.T
    law = HertzMindlin(1e7, 0.3, restitution=0.5, friction=0.4, rolling_friction=0.1)
    origin = np.array([1e-3, -2e-3, 0.5e-3])
    scene = mesh_scene(sphere(x, rng.normal(0, 0.02, (6, 3)), rng.normal(0, 10, (6, 3))),
                       [(points, faces)], law, motion=(origin, [0.0, 0.01, -0.02],
                                                       30.0 * NORMAL + [2.0, 0, 0]))
    p, m = scene.particles, scene.meshes
    checked = 0
    for _ in range(40):
        scene.run(steps=1, dt=2e-6)
        if not np.any(scene.mesh_contacts.feature >= 0):
            continue
        checked += 1
        at = m.origin[0] - m.velocity[0] * 2e-6  # where it was during the step
        moment = np.cross(p.position - p.velocity * 2e-6 - at, p.force).sum(0) + p.torque.sum(0)
        scale = np.abs(np.cross(p.position - at, p.force)).max()
        np.testing.assert_allclose(m.force[0], -p.force.sum(0), rtol=0,
                                   atol=1e-13 * np.abs(p.force).max())
        np.testing.assert_allclose(m.torque[0], -moment, rtol=0, atol=1e-12 * scale)
    assert checked >= 30


def test_turning_plate_carries_the_moment_of_the_weights():
    """Spheres carried round by a plate turning slowly about a vertical axis
    through a point below it: the mesh's torque about that point is the
    moment of the weights it carries (their accelerations omega^2 rho are
    below 1e-7 g)."""
    L = 8 * R
    plate = ([[-L, -L, 0], [L, -L, 0], [L, L, 0], [-L, L, 0]], [[0, 1, 2], [0, 2, 3]])
    x = [[-5 * R, 1 * R, R], [2 * R, -4 * R, R], [5 * R, 5 * R, R]]
    origin = np.array([-2 * R, 3 * R, -R])
    scene = mesh_scene(sphere(x, fixed_rotation=True), [plate], law_of(), gravity=[0, 0, -G],
                       motion=(origin, [0, 0, 0], [0, 0, 0.01]))
    scene.run(steps=2000, dt=2e-5)
    p = scene.particles
    weights = np.cross(p.position - scene.meshes.origin[0], p.mass[:, None] * [0, 0, -G]).sum(0)
    np.testing.assert_allclose(scene.meshes.torque[0], weights, rtol=0,
                               atol=1e-6 * np.abs(weights).max())
    np.testing.assert_allclose(scene.meshes.force[0], [0, 0, -G * p.mass.sum()], rtol=0,
                               atol=1e-6 * G * p.mass.sum())


# -- 4. the neighbour search's mesh list ----------------------------------------------

def test_mesh_list_holds_every_touching_pair_of_a_turning_mesh():
    """Random spheres inside a turning, drifting triangulated box: at every
    step each pair within the radius is listed (against all pairs, brute
    force), and the list is rebuilt only now and then."""
    import pyvista as pv

    box = pv.Box(bounds=(-6 * R, 6 * R, -6 * R, 6 * R, -6 * R, 6 * R), level=2).triangulate()
    rng = np.random.default_rng(5)
    x = rng.uniform(-5 * R, 5 * R, (40, 3))
    p = Particles()
    p.add(position=x, radius=rng.uniform(0.3, 0.5, 40) * R, density=RHO,
          velocity=rng.normal(0, 0.05, (40, 3)))
    scene = mesh_scene(p, [box], LinearSpringDashpot(10.0, 5.0), motion=(
        [0, 0, 0], [0.02, 0, 0], [0, 0, 4.0]))
    tri = scene.triangles
    # read-only, as ContactForce hands them to the kernels (one compiled type)
    corners = tri.vertices.view()
    corners.flags.writeable = False
    work = np.empty(3)
    for n in range(30):
        scene.run(steps=10, dt=1e-4)
        if n % 5:
            continue
        listed = set(zip(scene.mesh_contacts.particle.tolist(),
                         scene.mesh_contacts.triangle.tolist()))
        for k in range(len(p)):
            for t in range(len(tri)):
                if triangle_gap(p.position[k].copy(), corners[t], work) < p.radius[k]:
                    assert (k, t) in listed
    # corners at 0.03 m/s and spheres at up to ~0.1 m/s shift by ~1e-5 m a
    # step against a skin of 6e-5 m: a rebuild every few steps, not every one
    assert 1 < scene.contacts.build["mesh_count"] < 300 / 2


# -- 5. checkpoints and bad input ---------------------------------------------------

def test_scene_with_a_mesh_restarts_bit_for_bit(tmp_path):
    def make():
        points, faces = fan()
        x = FRAME @ [0.5 * R, 0.2 * R, 0.99 * R]
        return mesh_scene(sphere(x, [0.01, 0, -0.01]), [(points, faces)], law_of(),
                          gravity=[0, 0, -G], motion=([0, 0, 0], [0, 0, 0], 20.0 * NORMAL))
    one = make()
    one.run(steps=300, dt=1e-6)
    two = make()
    two.run(steps=150, dt=1e-6)
    two.save(tmp_path / "mesh.ckpt.nc")
    two = Scene.load(tmp_path / "mesh.ckpt.nc")
    two.run(steps=150)
    for name in ("particles", "meshes", "triangles", "mesh_contacts"):
        a, b = one.tables[name], two.tables[name]
        for column in a.stored:
            np.testing.assert_array_equal(getattr(a, column), getattr(b, column), err_msg=column)


def test_surfaces_read_from_files_and_bad_ones_refused(tmp_path):
    import pyvista as pv

    path = tmp_path / "cylinder.stl"
    pv.Cylinder(radius=0.01, height=0.02, resolution=12).triangulate().save(path)
    t = Triangles()
    t.add_surface(path, mesh=0)
    assert len(t) == 4 * 12 - 4  # the mantle's 2 n, the caps' 2 (n - 2)
    shared = np.unique(t.vertex_id).size
    assert shared == 2 * 12  # corners merged: every triangle shares its corners
    with pytest.raises(TableError, match="triangle 1 is degenerate"):
        Triangles().add_surface(([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]],
                                 [[0, 1, 2], [0, 1, 3]]), mesh=0)
    with pytest.raises(TableError, match="face 0 has"):
        Triangles().add_surface(([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]]), mesh=0)
    with pytest.raises(TableError, match="no such file"):
        Triangles().add_surface(tmp_path / "missing.stl", mesh=0)
