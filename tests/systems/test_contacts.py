"""Validation of the unbonded contacts (NeighbourSearch, ContactForce, the
Hertz-Mindlin and linear spring-dashpot laws, walls) against closed forms.

Every expected value is computed here from the formulas of the docstrings of
systems/contact_laws.py and from contact mechanics (Johnson 1985), never from
the implementation: E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)),
G = E / (2 (1 + nu)), R* = r1 r2 / (r1 + r2), m* = m1 m2 / (m1 + m2) (walls:
R* = r, m* = m), F_n = 4/3 E* sqrt(R*) d^1.5 (Hertz) or k_n d (linear), the
contact stiffnesses S_n = 2 E* sqrt(R* d), S_t = 8 G* sqrt(R* d) and the
dashpots c sqrt(m* S), c = law.damping.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from viscobond.components import Bonds, Particles, Walls
from viscobond.engine import Scene, default_pipeline, every
from viscobond.systems import ContactForce, Gravity, Leapfrog, NeighbourSearch, PointLoad, Recorder
from viscobond.systems.contact_laws import HertzMindlin, LinearSpringDashpot

YOUNG, POISSON = 1e7, 0.3
G = 9.81


def e_star(young=YOUNG, poisson=POISSON):
    return young / (2 * (1 - poisson**2))


def g_star(young=YOUNG, poisson=POISSON):
    return young / (2 * (1 + poisson)) / (2 * (2 - poisson))


def hertz(r_eff, d):
    """Hertz force 4/3 E* sqrt(R*) d^1.5 [N]."""
    return 4.0 / 3.0 * e_star() * math.sqrt(r_eff) * d**1.5


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def sphere_mass(r, rho):
    return rho * 4.0 / 3.0 * math.pi * r**3


def law_of(kind, restitution=0.5, friction=0.5):
    if kind == "hertz":
        return HertzMindlin(YOUNG, POISSON, restitution=restitution, friction=friction)
    return LinearSpringDashpot(3e3, 2e3, restitution=restitution, friction=friction)


def elastic(law, r_eff, d):
    """(normal elastic force, S_n, S_t) of the law from the docstring formulas."""
    if isinstance(law, HertzMindlin):
        return (hertz(r_eff, d), 2 * e_star() * math.sqrt(r_eff * d),
                8 * g_star() * math.sqrt(r_eff * d))
    return law.k_n * d, law.k_n, law.k_t


# oblique, mutually orthogonal unit vectors (normal and tangent)
U = unit([2.0, -1.0, 2.0])
T = unit([1.0, 2.0, 0.0])
assert abs(U @ T) < 1e-15

PAIRS = {  # r1, r2, densities, line of centres
    "axis-equal": (1e-3, 1e-3, (2500.0, 2500.0), np.array([1.0, 0.0, 0.0])),
    "oblique-unequal": (0.8e-3, 1.7e-3, (2500.0, 1300.0), U),
}
#: a free particle far from everything: keeps ContactForce in the plan
#: (it drops out when every particle is fixed) without touching anything
SPECTATOR = np.array([0.5, 0.5, 0.5])


def test_laws_take_the_docstring_moduli():
    law = law_of("hertz")
    assert law.k_n == pytest.approx(e_star(), rel=1e-15)
    assert law.k_t == pytest.approx(g_star(), rel=1e-15)


# -- 1. forces at a prescribed overlap ------------------------------------------

def pair_scene(case, law, gap, velocity=((0, 0, 0), (0, 0, 0))):
    """Two translation-fixed spheres (prescribed velocities) with surface gap
    ``gap`` (negative: overlap) along the case's line of centres, plus a free
    spectator far away."""
    r1, r2, rho, u = PAIRS[case]
    x1 = np.array([1e-4, -2e-4, 3e-4])
    x2 = x1 + (r1 + r2 + gap) * u
    p = Particles()
    p.add(position=[x1, x2], radius=[r1, r2], density=list(rho),
          prescribed_velocity=np.asarray(velocity, dtype=float),
          prescribed_angular_velocity=np.zeros((2, 3)))
    p.add(position=SPECTATOR, radius=1e-3, density=2500.0)
    scene = Scene(p)
    scene.pipeline = default_pipeline(scene, contact=law)
    return scene


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(PAIRS))
def test_normal_force_at_prescribed_overlap(case, kind):
    r1, r2, _, u = PAIRS[case]
    r_eff = r1 * r2 / (r1 + r2)
    law = law_of(kind)
    for d in (2e-5, 1e-6):
        scene = pair_scene(case, law, -d)
        x0 = scene.particles.position.copy()
        scene.run(steps=3, dt=1e-5)  # at rest: neither spring nor dashpot acts
        c, p = scene.contacts, scene.particles
        assert len(c) == 1 and (c.i[0], c.j[0]) == (0, 1)
        np.testing.assert_array_equal(p.position, x0)
        assert c.overlap[0] == pytest.approx(d, rel=1e-10)
        expected = hertz(r_eff, d) if kind == "hertz" else law.k_n * d
        f = c.force[0]
        assert np.linalg.norm(f) == pytest.approx(expected, rel=1e-12)
        # repulsive, along the line of centres: the force on i points from j to i
        np.testing.assert_allclose(f / np.linalg.norm(f), -u, rtol=0, atol=1e-13)
        np.testing.assert_array_equal(p.force[0], f)
        np.testing.assert_array_equal(p.force[1], -f)
        np.testing.assert_array_equal(p.force[2], 0.0)
        np.testing.assert_array_equal(p.torque, 0.0)
        np.testing.assert_array_equal(c.spring, 0.0)


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(PAIRS))
def test_no_force_when_not_touching(case, kind):
    scene = pair_scene(case, law_of(kind), 1e-6)  # within the skin: listed
    scene.run(steps=3, dt=1e-5)
    c, p = scene.contacts, scene.particles
    assert len(c) == 1
    assert c.overlap[0] == pytest.approx(-1e-6, rel=1e-8)
    np.testing.assert_array_equal(c.force, 0.0)
    np.testing.assert_array_equal(p.force, 0.0)
    np.testing.assert_array_equal(p.torque, 0.0)


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(PAIRS))
def test_dashpots_and_tangential_spring_over_one_step(case, kind):
    """Sphere 2 slides past sphere 1 and approaches it. Step 0 (last_dt = 0)
    has only the dashpots; step 1 adds the tangential spring S_t v_t dt."""
    r1, r2, rho, u = PAIRS[case]
    r_eff = r1 * r2 / (r1 + r2)
    m1, m2 = sphere_mass(r1, rho[0]), sphere_mass(r2, rho[1])
    m_eff = m1 * m2 / (m1 + m2)
    t = T if case == "oblique-unequal" else np.array([0.0, 0.0, 1.0])
    v2 = -1e-3 * u + 2e-3 * t
    law = law_of(kind, restitution=0.4, friction=0.9)
    c_ = law.damping
    dt = 2e-5
    scene = pair_scene(case, law, -1e-5, velocity=((0, 0, 0), v2))
    x = scene.particles.position[:2].copy()
    for step in (0, 1):
        scene.run(steps=1, dt=dt)
        # the geometry the force of this step was computed at
        xi, xj = x[0], x[1] + step * dt * v2
        n = unit(xj - xi)
        d = r1 + r2 - np.linalg.norm(xj - xi)
        f_el, s_n, s_t = elastic(law, r_eff, d)
        vn = v2 @ n
        vt = v2 - vn * n
        f_n = f_el - c_ * math.sqrt(m_eff * s_n) * vn
        spring = s_t * vt * dt * step
        assert np.linalg.norm(spring) < law.friction * f_n  # no sliding
        f_t = spring + c_ * math.sqrt(m_eff * s_t) * vt
        expected = -f_n * n + f_t
        got = scene.contacts.force[0]
        assert np.linalg.norm(got - expected) <= 1e-12 * np.linalg.norm(expected)
        assert np.linalg.norm(scene.contacts.spring[0] - spring) <= 1e-12 * (
            np.linalg.norm(spring) + 1e-300)
        np.testing.assert_array_equal(scene.particles.force[1], -got)
        # torques of the tangential force at the contact point, levers r - d/2
        np.testing.assert_allclose(scene.particles.torque[0], (r1 - d / 2) * np.cross(n, f_t),
                                   rtol=1e-12, atol=0)
        np.testing.assert_allclose(scene.particles.torque[1], (r2 - d / 2) * np.cross(n, f_t),
                                   rtol=1e-12, atol=0)


WALLS = {  # point, normal (not normalised), in-plane offset of the sphere
    "axis": ([0.0, 0.0, -1e-3], [0.0, 0.0, 1.0], [3e-4, -1e-4, 0.0]),
    "oblique": ([1e-3, -2e-3, 5e-4], [2.0, -1.0, 2.0], 4e-4 * T),
}


def wall_scene(case, law, gap, velocity=(0, 0, 0), wall_velocity=(0, 0, 0), radius=1.2e-3):
    point, normal, offset = WALLS[case]
    nw = unit(normal)
    x = np.asarray(point) + np.asarray(offset) + (radius + gap) * nw
    p = Particles()
    p.add(position=x, radius=radius, density=2500.0, prescribed_velocity=velocity,
          prescribed_angular_velocity=[0, 0, 0])
    p.add(position=SPECTATOR, radius=1e-3, density=2500.0)
    w = Walls()
    w.add(point=point, normal=normal, velocity=wall_velocity)
    scene = Scene(p, walls=w)
    scene.pipeline = default_pipeline(scene, contact=law)
    return scene, x, nw


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(WALLS))
def test_sphere_wall_normal_force(case, kind):
    law = law_of(kind)
    r = 1.2e-3
    for d in (2e-5, 1e-6):
        scene, _, nw = wall_scene(case, law, -d, radius=r)
        scene.run(steps=3, dt=1e-5)
        wc, p = scene.wall_contacts, scene.particles
        assert len(wc) == 1 and (wc.wall[0], wc.particle[0]) == (0, 0)
        assert wc.overlap[0] == pytest.approx(d, rel=1e-10)
        expected = hertz(r, d) if kind == "hertz" else law.k_n * d  # R* = r
        f = wc.force[0]
        assert np.linalg.norm(f) == pytest.approx(expected, rel=1e-12)
        np.testing.assert_allclose(f / np.linalg.norm(f), nw, rtol=0, atol=1e-13)
        np.testing.assert_array_equal(p.force[0], f)
        np.testing.assert_array_equal(scene.walls.force[0], -f)  # the reaction
        np.testing.assert_array_equal(p.torque, 0.0)
    scene, _, _ = wall_scene(case, law, 1e-6)
    scene.run(steps=3, dt=1e-5)
    assert len(scene.wall_contacts) == 1
    np.testing.assert_array_equal(scene.wall_contacts.force, 0.0)
    np.testing.assert_array_equal(scene.walls.force, 0.0)
    np.testing.assert_array_equal(scene.particles.force, 0.0)


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(WALLS))
def test_sphere_wall_dashpots_and_spring_with_a_moving_wall(case, kind):
    """The wall slides in its plane under a sphere that approaches it:
    v_rel = v_wall - v_sphere, m* = m."""
    point, normal, _ = WALLS[case]
    nw = unit(normal)
    t = T if case == "oblique" else np.array([1.0, 0.0, 0.0])
    r, dt = 1.2e-3, 2e-5
    m = sphere_mass(r, 2500.0)
    law = law_of(kind, restitution=0.4, friction=0.9)
    c_ = law.damping
    v, vw = -1e-3 * nw + 1e-3 * t, -1.5e-3 * t
    scene, x0, _ = wall_scene(case, law, -1e-5, velocity=v, wall_velocity=vw, radius=r)
    for step in (0, 1):
        scene.run(steps=1, dt=dt)
        x = x0 + step * dt * v
        d = r - (x - np.asarray(point) - step * dt * vw) @ nw
        f_el, s_n, s_t = elastic(law, r, d)
        v_rel = vw - v  # of the wall's contact point relative to the sphere's
        n = -nw  # from the sphere towards the wall
        vn = v_rel @ n
        vt = v_rel - vn * n
        f_n = f_el - c_ * math.sqrt(m * s_n) * vn
        spring = s_t * vt * dt * step
        assert np.linalg.norm(spring) < law.friction * f_n
        f_t = spring + c_ * math.sqrt(m * s_t) * vt
        expected = -f_n * n + f_t
        got = scene.wall_contacts.force[0]
        assert np.linalg.norm(got - expected) <= 1e-12 * np.linalg.norm(expected)
        np.testing.assert_array_equal(scene.walls.force[0], -got)
        np.testing.assert_allclose(scene.particles.torque[0], (r - d / 2) * np.cross(n, f_t),
                                   rtol=1e-12, atol=0)


# -- 2. restitution ---------------------------------------------------------------


def clamped_linear_restitution(c):
    """Exact restitution of x'' + c x' + x = 0, x(0) = 0, x'(0) = 1, parting
    when the force x + c x' first vanishes (not when x returns to 0)."""
    z = c / 2
    assert z < 1
    w = math.sqrt(1 - z * z)
    # x + c x' = e^(-z t) ((1 - 2 z^2) sin(w t) / w + 2 z cos(w t))
    t = (math.pi - math.atan2(2 * z * w, 1 - 2 * z * z)) / w
    return -math.exp(-z * t) * (math.cos(w * t) - z * math.sin(w * t) / w)


def clamped_hertz_restitution(c):
    """Restitution of x'' = -max(0, x^1.5 + c sqrt(1.5) x^0.25 x'), x(0) = 0,
    x'(0) = 1 (m = K = 1, dashpot c sqrt(m S), S = 1.5 x^0.5), by scipy
    to rtol 1e-12 (converged: Radau and DOP853 agree to 1e-11)."""

    def force(x, u):
        x = max(x, 0.0)
        return x**1.5 + c * math.sqrt(1.5) * x**0.25 * u

    def rhs(_, y):
        return [y[1], -max(0.0, force(y[0], y[1]))]

    def parted(_, y):  # the clamped force vanishes on the way out
        return force(y[0], y[1]) if y[1] < 0 else 1.0

    parted.terminal, parted.direction = True, -1
    sol = solve_ivp(rhs, (0, 100), [0.0, 1.0], events=parted, method="DOP853",
                    rtol=1e-12, atol=1e-14, max_step=1e-2)
    assert sol.status == 1
    return -sol.y_events[0][0][1]


def test_exact_clamped_restitution_references():
    # no damping: elastic; the linear reference agrees with the ODE solve
    assert clamped_linear_restitution(0.0) == pytest.approx(1.0, rel=1e-15)
    assert clamped_hertz_restitution(0.0) == pytest.approx(1.0, rel=1e-10)
    c = 0.5

    def parted(_, y):
        return (y[0] + c * y[1]) if y[1] < 0 else 1.0

    parted.terminal, parted.direction = True, -1
    sol = solve_ivp(lambda _, y: [y[1], -max(0.0, y[0] + c * y[1])], (0, 100), [0.0, 1.0],
                    events=parted, rtol=1e-12, atol=1e-14, method="DOP853", max_step=1e-2)
    assert sol.status == 1
    assert -sol.y_events[0][0][1] == pytest.approx(clamped_linear_restitution(c), rel=1e-9)


@pytest.mark.parametrize("kind, e", [(kind, e) for kind in ("hertz", "linear")
                                     for e in (0.3, 0.6, 0.9)])
def test_damping_gives_the_restitution_of_the_clamped_impact(kind, e):
    """law.damping is "the dashpot that gives the set restitution exactly":
    checked against the exact clamped impact (independent of the DEM)."""
    law = law_of(kind, restitution=e)
    exact = (clamped_hertz_restitution if kind == "hertz" else clamped_linear_restitution)
    assert exact(law.damping) == pytest.approx(e, rel=1e-8)


def collide(law, speed, resolution=400):
    """Two free spheres (unequal radii and masses) meet head-on along an
    oblique line of centres; returns (e measured, scene, initial momentum)."""
    r1, r2, rho1, rho2 = 1e-3, 1.6e-3, 2500.0, 1200.0
    m1, m2 = sphere_mass(r1, rho1), sphere_mass(r2, rho2)
    m_eff, r_eff = m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2)
    if isinstance(law, HertzMindlin):
        duration = 2.87 * (m_eff**2 / (r_eff * e_star() ** 2 * speed)) ** 0.2
    else:
        duration = math.pi * math.sqrt(m_eff / law.k_n)
    dt = duration / resolution
    skin = 2e-5
    gap = 3 * skin  # the contact is found by a rebuild
    x1 = np.array([1e-4, 2e-4, -3e-4])
    p = Particles()
    v1, v2 = 0.7 * speed * U, -0.3 * speed * U
    p.add(position=[x1, x1 + (r1 + r2 + gap) * U], radius=[r1, r2], density=[rho1, rho2],
          velocity=[v1, v2])
    momentum = m1 * v1 + m2 * v2
    scene = Scene(p)
    scene.pipeline = default_pipeline(scene, contact=law, skin=skin)
    scene.run(until=gap / speed + 1.5 * duration, dt=dt)
    assert scene.contacts.build["count"] >= 2
    v_rel = (p.velocity[1] - p.velocity[0]) @ U
    return -v_rel / -speed, scene, momentum


@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("e", [0.3, 0.6, 0.9])
def test_head_on_collision_restitution(kind, e):
    law = law_of(kind, restitution=e)
    measured = []
    for speed in (0.1, 1.0):
        got, scene, momentum = collide(law, speed)
        p = scene.particles
        # apart, flying along the line of centres, momentum kept, no spin
        line = p.position[1] - p.position[0]
        assert np.linalg.norm(line) > p.radius.sum()
        np.testing.assert_allclose(unit(line), U, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.mass @ p.velocity, momentum, rtol=0,
                                   atol=1e-13 * np.linalg.norm(p.mass) * speed)
        # no spin beyond the round-off of the line of centres (tangential
        # round-off in v_rel loads the tangential spring at 1e-16 relative)
        assert np.abs(p.angular_velocity * p.radius[:, None]).max() <= 1e-12 * speed
        np.testing.assert_allclose(p.velocity - (p.velocity @ U)[:, None] * U, 0.0,
                                   rtol=0, atol=1e-13 * speed)
        assert got == pytest.approx(e, rel=1e-2), (speed, got)
        measured.append(got)
    # the model's restitution does not depend on the impact speed
    assert measured[0] == pytest.approx(measured[1], rel=1e-2)


# -- 3. a sphere resting on a wall ----------------------------------------------

@pytest.mark.parametrize("kind", ["hertz", "linear"])
@pytest.mark.parametrize("case", list(WALLS))
def test_sphere_settles_on_a_wall_to_the_static_overlap(case, kind):
    point, normal, offset = WALLS[case]
    nw = unit(normal)
    r, rho = 1e-3, 2500.0
    m = sphere_mass(r, rho)
    law = law_of(kind, restitution=0.3)
    if kind == "hertz":
        d_static = (m * G / (4.0 / 3.0 * e_star() * math.sqrt(r))) ** (2.0 / 3.0)
        s_n = 1.5 * m * G / d_static
    else:
        d_static = m * G / law.k_n
        s_n = law.k_n
    period = 2 * math.pi * math.sqrt(m / s_n)
    p = Particles()
    p.add(position=np.asarray(point) + offset + r * nw, radius=r, density=rho)  # touching
    w = Walls()
    w.add(point=point, normal=normal)
    scene = Scene(p, walls=w)
    scene.pipeline = default_pipeline(
        scene, contact=law, gravity=-G * nw, damping=0.3,
        recorders=[Recorder(every(10), "position", "velocity", "walls.force")])
    ds = scene.run(steps=2000, dt=period / 50)  # 40 periods
    h = (ds.position.values[:, 0] - point) @ nw
    overlap = r - h
    # at rest the balance K d^1.5 = m g is exact (and dt-free): 1e-6, well
    # inside the 1e-3 asked for
    assert overlap[-1] == pytest.approx(d_static, rel=1e-6)
    assert scene.wall_contacts.overlap[0] == pytest.approx(d_static, rel=1e-6)
    # it has come to rest: the last tenth of the run
    late = slice(-len(overlap) // 10, None)
    assert np.ptp(overlap[late]) <= 1e-4 * d_static
    assert np.abs(ds.velocity.values[late]).max() <= 1e-4 * d_static / period
    # the reaction: the weight, pressing on the wall along -normal
    reaction = ds.wall_force.values[-1, 0]
    assert np.linalg.norm(reaction - m * G * -nw) <= 1e-6 * m * G
    np.testing.assert_allclose(scene.walls.force[0], m * G * -nw, rtol=0, atol=1e-6 * m * G)


# -- 4. the inclined plane ----------------------------------------------------------

def incline(theta, friction, rotating, duration, kind="hertz", samples=200):
    """A sphere resting at its static overlap on the oblique plane of
    WALLS["oblique"], gravity tilted by ``theta`` from -normal towards T."""
    point, normal, offset = WALLS["oblique"]
    nw = unit(normal)
    r, rho = 1e-3, 2500.0
    m = sphere_mass(r, rho)
    law = law_of(kind, restitution=0.3, friction=friction)
    g = G * (-math.cos(theta) * nw + math.sin(theta) * T)
    weight_n = m * G * math.cos(theta)
    if kind == "hertz":
        d = (weight_n / (4.0 / 3.0 * e_star() * math.sqrt(r))) ** (2.0 / 3.0)
        s_t = 8 * g_star() * math.sqrt(r * d)
    else:
        d, s_t = weight_n / law.k_n, law.k_t
    period = 2 * math.pi * math.sqrt(m / s_t)
    dt = period / 50
    steps = round(duration / dt)
    x0 = np.asarray(point) + offset + (r - d) * nw
    p = Particles()
    p.add(position=x0, radius=r, density=rho, fixed_rotation=not rotating)
    w = Walls()
    w.add(point=point, normal=normal)
    scene = Scene(p, walls=w)
    scene.pipeline = default_pipeline(
        scene, contact=law, gravity=g,
        recorders=[Recorder(every(max(1, steps // samples)), "position", "velocity",
                            "angular_velocity")])
    ds = scene.run(steps=steps, dt=dt)
    # velocities are half-step values: their time is half a step earlier
    return {"ds": ds, "x0": x0, "m": m, "d": d, "s_t": s_t, "dt": dt, "r": r, "nw": nw,
            "scene": scene, "t_v": ds.time.values - 0.5 * dt, "period": period}


def slope(t, y):
    return np.polyfit(t, y, 1)[0]


@pytest.mark.parametrize("kind", ["hertz", "linear"])
def test_sphere_sticks_below_the_friction_angle(kind):
    theta, mu = math.radians(15.0), 0.5  # tan 15 deg = 0.27 < 0.5
    run = incline(theta, mu, rotating=False, duration=0.02, kind=kind)
    ds = run["ds"]
    along = (ds.position.values[:, 0] - run["x0"]) @ T
    v = ds.velocity.values[:, 0]
    late = slice(len(along) // 2, None)
    # bounded, at rest: the tangential spring holds m g sin(theta) ...
    f_t = run["m"] * G * math.sin(theta)
    assert np.abs(along).max() < 3 * f_t / run["s_t"]
    assert np.ptp(along[late]) <= 1e-6 * f_t / run["s_t"]
    assert np.abs(v[late]).max() <= 1e-6 * f_t / run["s_t"] / run["period"]
    # ... with the displacement of the Mindlin (or linear) spring, S_t u = F_t
    assert along[-1] == pytest.approx(f_t / run["s_t"], rel=1e-6)
    spring = run["scene"].wall_contacts.spring[0]
    np.testing.assert_allclose(spring, -f_t * T, rtol=0, atol=1e-6 * f_t)


@pytest.mark.parametrize("kind", ["hertz", "linear"])
def test_sphere_slides_above_the_friction_angle(kind):
    theta, mu = math.radians(35.0), 0.5  # tan 35 deg = 0.70 > 0.5
    run = incline(theta, mu, rotating=False, duration=0.05, kind=kind)
    ds, nw = run["ds"], run["nw"]
    t = run["t_v"]
    v = ds.velocity.values[:, 0]
    after = t > 10 * run["period"]
    a = slope(t[after], v[after] @ T)
    expected = G * (math.sin(theta) - mu * math.cos(theta))
    # the forces are constant once it slides and leapfrog integrates constant
    # forces exactly: far tighter than the few percent asked for
    assert a == pytest.approx(expected, rel=1e-6), a
    # it stays on the plane, slides straight down it, does not spin
    np.testing.assert_allclose(v[after] @ nw, 0.0, atol=1e-9 * expected * t[-1])
    side = unit(np.cross(nw, T))
    np.testing.assert_allclose(v[after] @ side, 0.0, atol=1e-9 * expected * t[-1])
    np.testing.assert_array_equal(ds.angular_velocity.values, 0.0)


def test_free_sphere_rolls_without_slipping_below_seven_halves_mu():
    theta, mu = math.radians(25.0), 0.2  # tan = 0.47 < 3.5 mu = 0.7 (and > mu)
    run = incline(theta, mu, rotating=True, duration=0.05)
    ds, nw, r, d = run["ds"], run["nw"], run["r"], run["d"]
    t = run["t_v"]
    v, w = ds.velocity.values[:, 0], ds.angular_velocity.values[:, 0]
    after = t > 10 * run["period"]
    a = slope(t[after], v[after] @ T)
    # rolling about the contact point: lever r - d/2, I = 2/5 m r^2
    lever = r - d / 2
    expected = G * math.sin(theta) / (1 + 0.4 * r**2 / lever**2)
    assert expected == pytest.approx(5 / 7 * G * math.sin(theta), rel=1e-3)
    assert a == pytest.approx(expected, rel=1e-6), a
    # no slip: the contact point's velocity v + w x (-lever n) stays ~ 0
    slip = v + np.cross(w, -lever * nw)
    assert np.abs(slip[after]).max() <= 1e-6 * np.abs(v[after]).max()


def test_free_sphere_slips_and_spins_up_above_seven_halves_mu():
    theta, mu = math.radians(30.0), 0.1  # tan = 0.58 > 3.5 mu = 0.35
    run = incline(theta, mu, rotating=True, duration=0.05)
    ds, nw, r, d = run["ds"], run["nw"], run["r"], run["d"]
    t = run["t_v"]
    v, w = ds.velocity.values[:, 0], ds.angular_velocity.values[:, 0]
    after = t > 10 * run["period"]
    a = slope(t[after], v[after] @ T)
    assert a == pytest.approx(G * (math.sin(theta) - mu * math.cos(theta)), rel=1e-6), a
    # the friction torque mu m g cos(theta) (r - d/2) about the axis n x T
    axis = unit(np.cross(nw, T))
    alpha = slope(t[after], w[after] @ axis)
    m, lever = run["m"], r - d / 2
    expected = mu * m * G * math.cos(theta) * lever / (0.4 * m * r**2)
    assert alpha == pytest.approx(expected, rel=1e-6), alpha


# -- 5. contact history across rebuilds --------------------------------------------

def sheared_pair(skin):
    """Sphere 1 (free, non-rotating) pressed onto sphere 0 by a load along the
    oblique line of centres and held back by a tangential load below
    friction while sphere 0 is driven slowly along the tangent."""
    r0, r1 = 1.2e-3, 0.9e-3
    law = HertzMindlin(YOUNG, POISSON, restitution=0.5, friction=0.5)
    normal_load = 1e-3
    d = (normal_load / (4 / 3 * e_star() * math.sqrt(r0 * r1 / (r0 + r1)))) ** (2 / 3)
    x0 = np.array([2e-4, -1e-4, 3e-4])
    p = Particles()
    p.add(position=x0, radius=r0, density=2500.0, prescribed_velocity=2e-3 * T,
          prescribed_angular_velocity=[0, 0, 0])
    p.add(position=x0 + (r0 + r1 - d) * U, radius=r1, density=2500.0, fixed_rotation=True)
    scene = Scene(p)
    load = PointLoad([1], force=-normal_load * U - 0.3 * normal_load * T)
    rec = Recorder(every(1), "position", "velocity", "force")
    scene.pipeline = default_pipeline(scene, contact=law, skin=skin, loads=[load],
                                      recorders=[rec])
    return scene


def pressed_on_moving_wall(skin):
    """A non-rotating sphere on a wall that slides up its (oblique) plane,
    gravity tilted by 15 degrees: the stuck sphere rides along, its spring
    holding the downhill pull."""
    point, normal, offset = WALLS["oblique"]
    nw = unit(normal)
    r, rho = 1e-3, 2500.0
    m = sphere_mass(r, rho)
    d = (m * G / (4 / 3 * e_star() * math.sqrt(r))) ** (2 / 3)
    law = HertzMindlin(YOUNG, POISSON, restitution=0.5, friction=0.5)
    tilt = 0.26  # rad; tan = 0.27 < friction
    p = Particles()
    p.add(position=np.asarray(point) + offset + (r - d) * nw, radius=r, density=rho,
          fixed_rotation=True)
    w = Walls()
    w.add(point=point, normal=normal, velocity=2e-3 * T)
    scene = Scene(p, walls=w)
    scene.pipeline = default_pipeline(
        scene, contact=law, skin=skin, gravity=G * (-math.cos(tilt) * nw - math.sin(tilt) * T),
        recorders=[Recorder(every(1), "position", "velocity", "force"),
                   Recorder(every(1), "walls.force")])
    return scene


@pytest.mark.parametrize("make, table", [(sheared_pair, "contacts"),
                                         (pressed_on_moving_wall, "wall_contacts")])
def test_tangential_history_survives_neighbour_list_rebuilds(make, table):
    dt, chunks, per = 2e-5, 25, 20
    runs = {}
    for skin in (1e-6, 1.0):  # the driven body moves 1e-6 m in 25 steps
        scene = make(skin)
        if skin < 1.0:
            # the bodies move together (a common translation, or along the
            # wall's plane), which rebuilds nothing: check=False rebuilds
            # every step, so the history must survive hundreds of rebuilds
            forced_rebuilds(scene, skin)
        springs, counts, results = [], [], []
        for _ in range(chunks):
            results = scene.run(steps=per, dt=dt)
            springs.append(getattr(scene, table).spring.copy())
            counts.append(scene.contacts.build["count"])
        runs[skin] = (scene, np.array(springs), counts, results)
    small, huge = runs[1e-6], runs[1.0]
    assert huge[2][-1] == 1  # never rebuilt
    assert small[2][-1] >= 10  # rebuilt many times, while in contact
    assert np.all(np.diff(small[2]) > 0)
    # the contact was there throughout, its spring built up and kept
    assert small[1].shape == (chunks, 1, 3) and huge[1].shape == (chunks, 1, 3)
    size = np.linalg.norm(small[1][:, 0], axis=1)
    assert size[-1] > 0.1 * size.max() > 0
    # identical to the run that never rebuilt, to round-off
    scale = np.abs(huge[1]).max()
    np.testing.assert_allclose(small[1], huge[1], rtol=0, atol=1e-14 * scale)
    res_s = small[3] if isinstance(small[3], list) else [small[3]]
    res_h = huge[3] if isinstance(huge[3], list) else [huge[3]]
    for a, b in zip(res_s, res_h):
        for name in a.data_vars:
            ref = b[name].values
            np.testing.assert_allclose(a[name].values, ref, rtol=0,
                                       atol=1e-13 * (np.abs(ref).max() + 1e-300))


def forced_rebuilds(scene, skin):
    """The scene's NeighbourSearch replaced by one that rebuilds every step."""
    at = [k for k, s in enumerate(scene.pipeline) if isinstance(s, NeighbourSearch)]
    assert len(at) == 1
    scene.pipeline[at[0]] = NeighbourSearch(skin, check=False)


def test_sheared_pair_is_carried_along_by_its_spring():
    scene = sheared_pair(1e-6)
    forced_rebuilds(scene, 1e-6)
    scene.run(steps=2000, dt=2e-5)  # 0.04 s: the tangential transient has died
    p, c = scene.particles, scene.contacts
    load = -1e-3 * U - 0.3e-3 * T
    # sphere 1 moves with sphere 0 at constant velocity (stuck): the contact
    # force on it balances the load, so the one on sphere 0 equals the load
    np.testing.assert_allclose(p.velocity[1], 2e-3 * T, rtol=0, atol=1e-6 * 2e-3)
    np.testing.assert_allclose(c.force[0], load, rtol=0, atol=1e-6 * np.linalg.norm(load))
    # the spring lies in the current tangent plane, below the Coulomb limit
    n = unit(p.position[1] - p.position[0])
    spring = c.spring[0]
    assert abs(spring @ n) <= 1e-12 * np.linalg.norm(spring)
    assert np.linalg.norm(spring) < 0.5 * (-c.force[0] @ n)
    assert np.linalg.norm(spring) == pytest.approx(np.linalg.norm(load - (load @ n) * n),
                                                   rel=1e-6)
    assert c.build["count"] > 50


# -- 6. what the plan skips ---------------------------------------------------------

def test_bonded_only_pipeline_has_no_contact_systems():
    p = Particles()
    p.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
    scene = Scene(p, Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3))
    kinds = [type(s) for s in default_pipeline(scene)]
    assert NeighbourSearch not in kinds and ContactForce not in kinds
    plan = scene.plan(show=False)
    assert not any(isinstance(s, (NeighbourSearch, ContactForce)) for s in plan.active)
    assert "contacts" not in scene.tables


def test_all_fixed_particles_skip_the_contact_systems(capsys):
    p = Particles()
    p.add(position=[[0, 0, 0], [1.9e-3, 0, 0]], radius=1e-3, density=2500.0,
          prescribed_velocity=[0, 0, 0], prescribed_angular_velocity=[0, 0, 0])
    scene = Scene(p)
    scene.pipeline = default_pipeline(scene, contact=law_of("hertz"), gravity=(0, 0, -G))
    plan = scene.plan()
    printed = capsys.readouterr().out
    rows = {type(r.system): r for r in plan.rows}
    assert not rows[ContactForce].runs
    assert rows[ContactForce].reason == "all particles are fixed"
    assert not rows[NeighbourSearch].runs
    assert rows[NeighbourSearch].reason == "nothing later in the pipeline reads its output"
    assert "skipped: all particles are fixed" in printed
    assert "skipped: nothing later in the pipeline reads its output" in printed
    assert rows[Leapfrog].runs and rows[Gravity].runs
    scene.run(steps=5, dt=1e-5)
    assert scene.contacts.build is None and len(scene.contacts) == 0
    # the spheres overlap by 0.1 mm along x: no contact force was computed
    np.testing.assert_array_equal(scene.particles.force[:, :2], 0.0)
    # one free particle brings both back
    scene.particles.fixed_translation[1] = False
    plan = scene.plan(show=False)
    assert NeighbourSearch in map(type, plan.active) and ContactForce in map(type, plan.active)
