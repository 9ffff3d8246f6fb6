import numpy as np

from viscobond.engine import every
from viscobond.studies.ballistic import G, exact
from viscobond.systems import Gravity, Leapfrog, PointLoad, Recorder


def round_off(steps, x, v, dt, g=0.0):
    """A bound on the rounding of ``steps`` leapfrog steps of one coordinate
    (|x| <= x, |v| <= v), from the kernel's operations: each kick
    v += (m g) (h / m) rounds by 3 eps/2 |g| dt + eps/2 |v|, and a velocity
    error made at kick k is carried by every later drift; each drift
    x += v dt rounds by eps/2 (|x| + |v| dt). So after N steps
    N eps/2 (x + v dt) + N (N + 1) / 2 dt eps (v / 2 + 3 |g| dt / 2), plus
    4 eps x for the reference's own rounding (x0 + v0 t + g t^2 / 2). The
    rounding of x += v dt with a slowly varying v dt repeats from step to
    step, so the error does grow linearly in N, not as a random walk: the
    parabola's error after 3500 steps was N eps |x| / 18, 0.6 of the former
    tolerance (1e-13 times the first run's largest |x|, N eps |x| / 10)."""
    eps = np.finfo(float).eps
    return (steps * eps / 2 * (x + v * dt) + steps * (steps + 1) / 2 * dt * eps
            * (v / 2 + 1.5 * abs(g) * dt) + 4 * eps * x)


def test_gravity_parabola_to_round_off(free_particles):
    scene = free_particles(8)
    scene.particles.fixed_rotation[:] = True
    x0, v0 = scene.particles.position.copy(), scene.particles.velocity.copy()
    scene.pipeline = [Gravity(G), Recorder(every(7), "position"), Leapfrog()]
    dt = 1e-3
    ds = scene.run(steps=3000, dt=dt)
    ref = exact(x0, v0, ds.time.values)
    g = np.abs(G).max()
    speed = lambda steps: np.abs(v0).max() + g * steps * dt
    bound = round_off(3000, np.abs(ref).max(), speed(3000), dt, g)
    assert np.abs(ds.position.values - ref).max() <= bound
    # and the state after the last step, continued in a second run
    scene.run(steps=500, dt=dt)
    ref = exact(x0, v0, [3500 * dt])[0]
    bound = round_off(3500, np.abs(ref).max(), speed(3500), dt, g)
    assert np.abs(scene.particles.position - ref).max() <= bound
    # not vacuous: far below any error of the scheme (its half-step start
    # alone, if missed, would be g dt t / 2 ~ 2e-2 m)
    assert bound < 1e-10


def test_fixed_particles_never_move_and_prescribed_ones_keep_velocity(free_particles):
    scene = free_particles(5)
    p = scene.particles
    p.velocity[0] = 0.0
    p.fixed_translation[[0, 1]] = True
    p.fixed_rotation[[0, 1]] = True
    x0, v1, w1 = p.position.copy(), p.velocity[1].copy(), p.angular_velocity[1].copy()
    scene.pipeline = [Gravity(G), PointLoad([0, 1, 2], force=(1, 2, 3), torque=(3, 2, 1)),
                      Leapfrog()]
    scene.run(steps=200, dt=1e-3)
    assert np.all(p.position[0] == x0[0])
    assert np.all(p.velocity[1] == v1) and np.all(p.angular_velocity[1] == w1)
    # 200 drifts x += v dt of a prescribed (constant) velocity: round_off's bound
    bound = round_off(200, max(np.abs(p.position[1]).max(), np.abs(x0[1]).max()),
                      np.abs(v1).max(), 1e-3)
    np.testing.assert_allclose(p.position[1], x0[1] + 200 * 1e-3 * v1, rtol=0, atol=bound)
    assert np.all(p.position[2:] != x0[2:])


def test_torque_spins_up_at_constant_rate(free_particles):
    scene = free_particles(2)
    p = scene.particles
    w0 = p.angular_velocity.copy()
    scene.pipeline = [PointLoad([1], torque=(0, 0, 2.0)), Leapfrog()]
    scene.run(steps=100, dt=0.01)
    # half-step value after 100 steps: w0 + M/I (100 - 1/2) dt
    np.testing.assert_allclose(p.angular_velocity[1], w0[1] + [0, 0, 2.0 / p.inertia[1] * 0.995],
                               rtol=1e-13)
    np.testing.assert_array_equal(p.angular_velocity[0], w0[0])
