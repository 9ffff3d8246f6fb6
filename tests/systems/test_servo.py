"""The Servo: its error law and stability bound dt gain k / area < 2, and a
wall holding a bonded Maxwell (and Burgers) sample at a constant stress."""

import math

import numpy as np
import pytest

from viscobond.components import Bonds, Particles, Walls
from viscobond.components.meshes import Meshes, Triangles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Burgers, Maxwell
from viscobond.systems.contact_laws import LinearSpringDashpot
from viscobond.systems.servo import Ramp, Servo

R, RHO = 1e-3, 2500.0
K = 1e5  # N/m, the wall contact's stiffness
AREA = math.pi * R**2


def pressed_sphere(on, q, target=1e5, max_speed=math.inf, dt=1e-6, restitution=1.0):
    """A fixed sphere under a wall (``on="wall"``) or a meshed plate
    (``"mesh"``) just touching its top, driven by a servo of gain
    q area / (dt k) on a linear contact of stiffness K, undamped for
    restitution 1: the stress error obeys e_{n+1} = (1 - q) e_n exactly.
    A free sphere far away keeps ContactForce in the plan."""
    p = Particles()
    p.add(position=[[0, 0, 0], [1.0, 1.0, -1.0]], radius=R, density=RHO)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    gain = q * AREA / (dt * K)
    down = np.array([0.0, 0.0, -1.0])
    if on == "wall":
        walls = Walls()
        walls.add(point=[0, 0, R], normal=down)
        scene = Scene(p, walls=walls)
        servo = Servo(target, area=AREA, gain=gain, max_speed=max_speed, wall=0)
        record = "walls.force"
    else:
        meshes, triangles = Meshes(), Triangles()
        meshes.add()
        L = 3 * R
        triangles.add_surface(([[-L, -L, R], [L, -L, R], [L, L, R], [-L, L, R]],
                               [[0, 1, 2], [0, 2, 3]]), mesh=0)
        scene = Scene(p, meshes=meshes, triangles=triangles)
        servo = Servo(target, area=AREA, gain=gain, max_speed=max_speed, mesh=0, normal=down)
        record = None
    law = LinearSpringDashpot(K, K, restitution=restitution)
    scene.pipeline = default_pipeline(scene, contact=law, servos=[servo], recorders=[
        Recorder(every(1), *([record] if record else ["position"]))])
    return scene, servo


def stresses(scene, servo, steps, dt=1e-6):
    """The servo's measured stress at each of ``steps`` steps."""
    table = scene.walls if "walls" in scene.tables else scene.meshes
    out = []
    for _ in range(steps):
        scene.run(steps=1, dt=dt)
        out.append(servo.stress(table)[0])
    return np.array(out)


@pytest.mark.parametrize("on, q", [("wall", 0.5), ("wall", 1.0), ("wall", 1.5), ("wall", 1.9),
                                   ("wall", 2.1), ("mesh", 0.5), ("mesh", 2.1)])
def test_stress_error_follows_one_minus_q_and_is_stable_below_two(on, q):
    scene, servo = pressed_sphere(on, q)
    sigma = stresses(scene, servo, 12)
    error = 1e5 - sigma
    # the first step finds the wall just touching: no force, e_0 = target
    assert error[0] == 1e5
    # to round-off: one rounding of the wall's point and one of the gap,
    # eps R / 2 each, in stress K / area
    bound = K / AREA * 2 * np.finfo(float).eps * R
    # over the steps from and to a state where the wall presses (or just
    # touches, at the start): for q > 2 it overshoots until it lifts off,
    # where the contact force is clamped at 0
    pressing = np.r_[True, sigma[1:-1] > 0] & (sigma[1:] > 0)
    assert pressing.sum() >= 3
    np.testing.assert_allclose(error[1:][pressing], (1 - q) * error[:-1][pressing], rtol=0,
                               atol=bound)
    if q < 2:
        assert abs(error[-1]) <= abs(1 - q) ** 11 * error[0] + bound
    else:  # it never settles: lifts off and slams back
        assert np.abs(error[-4:]).min() > 0.5 * error[0]


def test_contact_dashpot_enters_the_error_law():
    """With the contact's dashpot c the stress also feels the wall's speed
    u_{n-1} = gain e_{n-1}: e_n = (1 - q - b) e_{n-1} + b e_{n-2},
    b = gain c / area (the Servo docstring); stable for q + 2 b < 2."""
    q = 0.5
    scene, servo = pressed_sphere("wall", q, restitution=0.999)
    law = scene.pipeline[1].law
    c = law.damping * math.sqrt(scene.particles.mass[0] * K)
    b = servo.gain * c / AREA
    assert 0 < b < 0.5 * (2 - q)
    error = 1e5 - stresses(scene, servo, 12)
    bound = K / AREA * 2 * np.finfo(float).eps * R + b * 1e5 * 1e-15
    np.testing.assert_allclose(error[2:], (1 - q - b) * error[1:-1] + b * error[:-2], rtol=0,
                               atol=bound)


def test_velocity_limit_and_ramp():
    scene, servo = pressed_sphere("wall", 1.0, target=Ramp(0.0, 1e5, duration=1e-4),
                                  max_speed=0.01)
    point = []
    for _ in range(30):
        scene.run(steps=1, dt=1e-6)
        point.append(scene.walls.point[0, 2])
    # the ramp asks for 1e3 Pa more a step; tracking it takes 1e3 A / (K dt)
    # = 0.031 m/s > the limit: the wall advances at exactly max_speed
    np.testing.assert_allclose(np.diff(point), -0.01 * 1e-6, rtol=1e-9)
    assert repr(servo).startswith("Servo(Ramp(0.0, 100000.0, duration=0.0001)")


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="Servo.area: must be finite and > 0, got -1"):
        Servo(1e5, area=-1, gain=1.0, max_speed=1.0, wall=0)
    with pytest.raises(ValueError, match="Servo.gain"):
        Servo(1e5, area=1.0, gain=math.nan, max_speed=1.0, wall=0)
    with pytest.raises(ValueError, match="Servo.max_speed"):
        Servo(1e5, area=1.0, gain=1.0, max_speed=0.0, wall=0)
    with pytest.raises(ValueError, match="one of wall= and mesh="):
        Servo(1e5, area=1.0, gain=1.0, max_speed=1.0)
    with pytest.raises(ValueError, match="Servo.normal: a mesh"):
        Servo(1e5, area=1.0, gain=1.0, max_speed=1.0, mesh=0)
    with pytest.raises(ValueError, match="Servo.target: must be finite"):
        Servo(math.inf, area=1.0, gain=1.0, max_speed=1.0, wall=0)
    scene, _ = pressed_sphere("wall", 1.0)
    scene.pipeline[2] = Servo(1e5, area=1.0, gain=1.0, max_speed=1.0, wall=3)
    with pytest.raises(ValueError, match="Servo.wall: row 3, but the walls table has only "
                                         "rows 0..0"):
        scene.run(steps=1, dt=1e-6)


# -- a bonded sample creeping under the servo -------------------------------------------

def column(law, steps):
    """Four spheres stacked along z, bonded (Maxwell or Burgers, tau = 10 ms),
    the bottom one clamped, a wall on top servo-driven to 1e5 Pa over the
    sphere's cross-section; Cundall damping calms the column. Returns the
    stress relative error of every step, and how far the wall went."""
    p = Particles()
    p.add(position=np.c_[np.zeros((4, 2)), 2 * R * np.arange(4)], radius=R, density=RHO)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    bonds = Bonds.from_gap(p, 1e-9, radius_ratio=0.5, young=1e8, poisson=0.3, viscosity=1e6,
                           kelvin_young=1e8, kelvin_viscosity=1e6)
    walls = Walls()
    walls.add(point=[0, 0, 7 * R], normal=[0, 0, -1])
    scene = Scene(p, bonds, walls=walls)
    dt = 2e-7
    target = 1e5
    # q = dt gain K / area = 0.5 on the wall's contact: monotone, stable
    servo = Servo(target, area=AREA, gain=0.5 * AREA / (dt * K), max_speed=1.0, wall=0)
    scene.pipeline = default_pipeline(
        scene, law=law, breakage=False, damping=0.7, servos=[servo],
        contact=LinearSpringDashpot(K, K, restitution=1.0),
        recorders=[Recorder(every(1), "walls.force", "walls.point")])
    # stepped from Python: the Python systems would break every compiled
    # stretch after one step anyway, and no new loop is compiled
    ds = scene.run(steps=steps, dt=dt, compiled=False)
    sigma = ds.wall_force.values[:, 0, 2] / AREA
    return (sigma - target) / target, 7 * R - ds.wall_point.values[:, 0, 2]


@pytest.mark.parametrize("law", [Maxwell("explicit"), Maxwell("exponential"),
                                 Maxwell("trapezoidal"), Burgers("exponential")], ids=repr)
def test_servo_holds_a_creeping_maxwell_sample_at_its_stress(law):
    steps = 2000
    error, travel = column(law, steps)
    # settled after ~1000 steps (0.2 ms: the column's transient damped);
    # what is left is the proportional servo's lag behind the creep,
    # v / (gain target) ~ 1e-4 (the Servo docstring)
    late = slice(steps // 2, None)
    assert np.abs(error[late]).max() < 1e-3
    # and the sample creeps: the wall goes on advancing
    assert travel[-1] > travel[steps // 2] > 0
