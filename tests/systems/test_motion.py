"""Specimen ends (systems/motion.py): PrescribedMotion puts the listed
particles on their path at every step (to round-off), compiled and from
Python alike, the other particles integrated as by Leapfrog; EndDamper is a
linear dashpot to the ground; bad input is refused before any step."""

import math

import numpy as np
import pytest

import viscobond as vb
from viscobond.systems.motion import EndDamper, PrescribedMotion, PrescribedPath


def pair(prescribed=True, viscosity=1e3):
    """Two spheres along x and a Maxwell bond; sphere 0 clamped, sphere 1
    prescribed (or free)."""
    held = dict(prescribed_velocity=[0.0, 0, 0], prescribed_angular_velocity=[0.0, 0, 0])
    p = vb.Particles()
    p.add(position=[0.0, 0, 0], radius=1e-3, density=2500.0, **held)
    p.add(position=[2e-3, 0, 0], radius=1e-3, density=2500.0, **(held if prescribed else {}))
    b = vb.Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3,
                            viscosity=viscosity)
    return p, b


def run(motion, steps=400, dt=1e-6, compiled=True, every=1):
    p, b = pair()
    scene = vb.Scene(p, b)
    scene.pipeline = vb.default_pipeline(scene, law=vb.Maxwell(relaxation="exponential"),
                                         breakage=False,
                                         recorders=[vb.Recorder(vb.every(every), "position")])
    scene.pipeline[-1] = motion
    return scene.run(steps=steps, dt=dt, progress=False, compiled=compiled), scene


def test_sine_path_at_every_step_compiled_and_python():
    amplitude, f = 1e-7, 2e3
    motion = PrescribedMotion([1], amplitude=(amplitude, 0, 0), frequency=f)
    ds, scene = run(motion, every=7)
    t = ds.time.values
    x = ds.position.values[:, 1, 0] - 2e-3
    # the velocity of each step is the path's difference quotient, so the
    # position is x0 + u(t) up to the round-off of the sums (|x| ~ 2e-3 m)
    assert np.abs(x - amplitude * np.sin(2 * np.pi * f * t)).max() < 1e-17
    assert scene.run_counts["stretches"] >= 1            # the compiled step ran
    slow, _ = run(PrescribedMotion([1], amplitude=(amplitude, 0, 0), frequency=f),
                  compiled=False, every=7)
    assert np.array_equal(ds.position.values, slow.position.values)
    # the same path given as a Python callable: the same velocities, to round-off
    path, _ = run(PrescribedPath([1], lambda t: (amplitude * math.sin(2 * math.pi * f * t),
                                                 0.0, 0.0)), every=7)
    assert np.abs(path.position.values - ds.position.values).max() < 1e-18


def test_ramp_holds_and_step():
    ds, _ = run(PrescribedMotion([1], amplitude=(0, 2e-8, 0), ramp=1e-4), steps=300)
    y = ds.position.values[:, 1, 1]
    t = ds.time.values
    assert np.abs(y - 2e-8 * np.minimum(t / 1e-4, 1.0)).max() < 1e-22
    ds, _ = run(PrescribedMotion([1], amplitude=(0, 2e-8, 0), ramp=0.0), steps=5)
    assert ds.position.values[0, 1, 1] == 0 and np.all(ds.position.values[1:, 1, 1] == 2e-8)


def test_free_particles_integrated_as_leapfrog():
    """A chain's free middle sphere moves exactly as under Leapfrog when the
    prescribed end holds still (amplitude 0)."""
    def chain(integrator):
        p = vb.Particles()
        p.add(position=np.c_[np.arange(3) * 2e-3, np.zeros((3, 2))], radius=1e-3,
              density=2500.0)
        p.velocity[1] = (0.01, 0.002, 0)
        p.fixed_translation[[0, 2]] = p.fixed_rotation[[0, 2]] = True
        b = vb.Bonds.from_pairs(p, [(0, 1), (1, 2)], radius_ratio=0.5, young=1e8,
                                poisson=0.3, viscosity=1e3)
        scene = vb.Scene(p, b)
        scene.pipeline = vb.default_pipeline(scene, law=vb.Maxwell(), breakage=False)
        scene.pipeline[-1] = integrator
        scene.run(steps=200, dt=1e-7, progress=False)
        return p.position.copy()

    assert np.array_equal(chain(vb.Leapfrog()),
                          chain(PrescribedMotion([2], amplitude=(0, 0, 0), frequency=1.0)))


def test_end_damper_is_a_linear_dashpot():
    """One free sphere, no bond: leapfrog with F = -c v gives v_k = v_0 (1 -
    c dt / m)^k after the half kick (1 - c dt / (2 m)), exactly."""
    p = vb.Particles()
    p.add(position=[[0.0, 0, 0]], radius=1e-3, density=2500.0, velocity=[1.0, 0, 0])
    scene = vb.Scene(p)
    c, dt = 1e-3, 1e-4
    scene.pipeline = [EndDamper([0], c), vb.Leapfrog()]
    scene.run(steps=50, dt=dt, progress=False)
    m = p.mass[0]
    expected = (1 - c * dt / (2 * m)) * (1 - c * dt / m) ** 49
    assert abs(p.velocity[0, 0] / expected - 1) < 1e-12


@pytest.mark.parametrize("kwargs, message", [
    (dict(particles=[1], amplitude=(1, 0, 0)), "give one of frequency= or ramp=, got neither"),
    (dict(particles=[1], amplitude=(1, 0, 0), frequency=1.0, ramp=1.0), "got both"),
    (dict(particles=[1], amplitude=(1, 0, 0), frequency=-2.0), "frequency"),
    (dict(particles=[1], amplitude=(1, 0, 0), ramp=math.nan), "ramp"),
    (dict(particles=[1.5], amplitude=(1, 0, 0), ramp=1.0), "particles"),
    (dict(particles=[1], amplitude=(1, 0), ramp=1.0), "amplitude"),
])
def test_bad_motion_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PrescribedMotion(**kwargs)


def test_unprescribed_or_missing_particle_refused_before_the_run():
    p, b = pair(prescribed=False)
    scene = vb.Scene(p, b)
    scene.pipeline = vb.default_pipeline(scene, breakage=False)
    scene.pipeline[-1] = PrescribedMotion([1], amplitude=(1e-8, 0, 0), ramp=1e-5)
    with pytest.raises(ValueError, match="particle 1 is not fixed_translation"):
        scene.run(steps=1, dt=1e-7, progress=False)
    scene.pipeline[-1] = PrescribedMotion([5], amplitude=(1e-8, 0, 0), ramp=1e-5)
    with pytest.raises(ValueError, match=r"\[5\] outside 0..1"):
        scene.run(steps=1, dt=1e-7, progress=False)
    assert scene.step == 0
    with pytest.raises(ValueError, match="coefficient"):
        EndDamper([0], -1.0)
    with pytest.raises(ValueError, match="PrescribedPath.displacement: expected a callable"):
        PrescribedPath([1], 3.0)
