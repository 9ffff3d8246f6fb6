import numpy as np

from viscobond.engine import every
from viscobond.studies.ballistic import G, exact
from viscobond.systems import Gravity, Leapfrog, PointLoad, Recorder


def test_gravity_parabola_to_round_off(free_particles):
    scene = free_particles(8)
    scene.particles.fixed_rotation[:] = True
    x0, v0 = scene.particles.position.copy(), scene.particles.velocity.copy()
    scene.pipeline = [Gravity(G), Recorder(every(7), "position"), Leapfrog()]
    dt = 1e-3
    ds = scene.run(steps=3000, dt=dt)
    ref = exact(x0, v0, ds.time.values)
    scale = np.abs(ref).max()
    assert np.abs(ds.position.values - ref).max() <= 1e-13 * scale
    # and the state after the last step, continued in a second run
    scene.run(steps=500, dt=dt)
    ref = exact(x0, v0, [3500 * dt])[0]
    assert np.abs(scene.particles.position - ref).max() <= 1e-13 * scale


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
    np.testing.assert_allclose(p.position[1], x0[1] + 200 * 1e-3 * v1, rtol=0, atol=1e-14)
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
