"""The run guard (engine/guard.py, Scene.run(guard=...)): an unstable run stops
within ``every`` steps of going wrong, before it goes non-finite, with the step,
the bond or particle and the likely cause in the message; the Recorder's file
holds what was recorded until then."""

import re

import numpy as np
import pytest
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import (Guard, NonFiniteError, RunawayError, Scene, System, critical_timestep,
                    default_pipeline, every)
from viscobond.systems import Gravity, Leapfrog, PointLoad, Recorder
from viscobond.systems.bond_laws import Maxwell


def chain(relaxation="exponential", viscosity=np.inf, n=6, path=None):
    """n touching spheres on a line, the first clamped, a side load on the last."""
    p = Particles()
    p.add(position=np.c_[np.arange(n) * 2e-3, np.zeros((n, 2))], radius=1e-3, density=2500.0)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    b = Bonds.from_gap(p, tolerance=1e-6, radius_ratio=0.5, young=1e8, poisson=0.3,
                       viscosity=viscosity)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(
        scene, law=Maxwell(relaxation), loads=[PointLoad([n - 1], force=(0, 1e-3, 0))],
        recorders=[Recorder(every(5), "position", "force_normal", path=path)])
    return scene


def first_non_finite_step(scene, dt):
    """The step at which the kernels, which check every step, find a bond or
    particle gone non-finite (no guard)."""
    with pytest.raises(NonFiniteError) as err:
        scene.run(steps=10_000, dt=dt, insist=True, guard=None, progress=False)
    assert not isinstance(err.value, RunawayError)
    return err.value.step, str(err.value)


def test_dt_above_the_critical_step_is_caught_before_it_goes_non_finite(tmp_path):
    dt = 3 * critical_timestep(chain())
    nan_step, message = first_non_finite_step(chain(), dt)
    assert re.search(r"BondStep: bond \d+ went non-finite .* at step \d+, t = .* s; likely "
                     r"cause: dt = \S+ s is 3 times the estimated critical step \S+ s "
                     r"\(rotational branch, bond 1; certainly unstable above \S+ s\): use "
                     r"dt <= \S+ s or dt='auto'", message), message

    path = tmp_path / "unstable.nc"
    scene = chain(path=path)
    with pytest.raises(RunawayError) as err:
        scene.run(steps=10_000, dt=dt, insist=True, guard=Guard(every=10, max_strain=1.0),
                  progress=False)
    e = err.value
    assert e.step % 10 == 0 and e.step < nan_step  # caught before it overflows
    assert e.table == "bonds" and 0 <= e.row < len(scene.bonds)
    since = (f"the check at step {e.step - 10} passed" if e.step > 10
             else "no check since the run started at step 0")
    assert re.fullmatch(
        rf"Guard: bond {e.row} \(particles {e.row}-{e.row + 1}\) ran away: elastic strain "
        rf"\|F_n\| / \(E A\) = \S+, \|F_t\| / \(G A\) = \S+, above max_strain = 1 at step "
        rf"{e.step}, t = \S+ s \({since}\); likely cause: dt = "
        rf"\S+ s is 3 times the estimated critical step .*", str(e)), str(e)
    # the record is complete up to the error, in memory and on disk
    assert e.dataset.step.values.tolist() == list(range(0, e.step, 5))
    with xr.open_dataset(path) as disk:
        xr.testing.assert_identical(disk.load(), e.dataset)


def test_explicit_relaxation_with_dt_above_tau_is_named_with_its_bond():
    tau = 1e-8  # dt = 3 tau, below the elastic limit: explicit relaxation diverges
    scene = chain("explicit", viscosity=1e8 * tau)
    with pytest.raises(RunawayError) as err:
        scene.run(steps=10_000, dt=3 * tau, insist=True, guard=Guard(every=10, max_strain=1.0),
                  progress=False)
    e = err.value
    assert e.table == "bonds"
    assert (f"likely cause: bond {e.row} relaxes explicitly (Maxwell(relaxation='explicit', "
            f"relax_moments=False)) with tau = eta / E = 1e-08 s and dt = 3e-08 s = 3 tau: the "
            f"explicit update F <- (1 - dt / tau) F + ... grows once dt > 2 tau") in str(e)
    assert "use relaxation='exponential'" in str(e)


class Euler(System):
    """An integrator that checks nothing (the guard has to)."""

    requires = ("particles",)
    reads = ("particles.force", "particles.mass")
    writes = ("particles.position", "particles.velocity")
    advances_time = True

    def run(self, view):
        p = view.particles
        p.velocity += p.force / p.mass[:, None] * view.dt
        p.position += p.velocity * view.dt


class Spoil(System):
    """Puts a nan into particle 3's force at step 37."""

    requires = ("particles",)
    accumulates = ("particles.force",)

    def run(self, view):
        if view.step == 37:
            view.particles.force[3, 1] = np.nan


def falling(n=5):
    p = Particles()
    p.add(position=np.c_[np.arange(n), np.zeros((n, 2))], radius=0.1, density=1000.0)
    scene = Scene(p)
    scene.pipeline = [Gravity((0, 0, -10.0)), Spoil(), Euler()]
    return scene


def test_guard_catches_what_no_kernel_checks_within_every_steps():
    with pytest.raises(NonFiniteError) as err:
        falling().run(steps=100, dt=0.01, guard=10)
    e = err.value
    assert (e.step, e.table, e.row) == (40, "particles", 3)
    assert re.fullmatch(r"Guard: particle 3 went non-finite \(position \[3.0, nan, -?\S+\]\) at "
                        r"step 40, t = 0.4 s \(the check at step 30 passed\); likely cause: no "
                        r"critical step to compare dt = 0.01 s with \(critical_timestep: "
                        r"nothing to estimate from: .*\)", str(e)), str(e)
    # without the guard the nan goes through unseen
    scene = falling()
    scene.run(steps=100, dt=0.01, guard=None)
    assert np.isnan(scene.particles.position[3, 1])


def test_a_speed_bound_stops_a_runaway_particle_but_not_a_prescribed_one():
    p = Particles()
    p.add(position=[[0, 0, 0], [1, 0, 0]], radius=0.1, density=1000.0)
    p.add(position=[[2, 0, 0]], radius=0.1, density=1000.0, prescribed_velocity=[100, 0, 0])
    scene = Scene(p)
    scene.pipeline = [Gravity((0, 0, -10.0)), Leapfrog()]
    with pytest.raises(RunawayError) as err:  # |v| = 10 dt (k - 1/2) after step k
        scene.run(steps=100, dt=0.01, guard=Guard(every=5, max_speed=1.0))
    e = err.value
    assert (e.step, e.table, e.row) == (15, "particles", 0)
    assert str(e).startswith("Guard: particle 0 ran away: speed 1.45 m/s above max_speed = "
                             "1 m/s at step 15, t = 0.15 s (the check at step 10 passed)")


def test_a_sound_run_goes_through_the_strain_bound():
    scene = chain("exponential", viscosity=1e8 * 1e-3)
    scene.run(steps=500, dt=0.5 * critical_timestep(scene), progress=False,
              guard=Guard(every=1, max_strain=1e-3))
    assert scene.step == 500


def test_the_default_guard_checks_finiteness_only():
    assert Guard() == Guard(every=100, max_strain=np.inf, max_speed=np.inf)
    dt = 3 * critical_timestep(chain())
    nan_step, _ = first_non_finite_step(chain(), dt)
    with pytest.raises(NonFiniteError) as err:  # the kernels find it first, diagnosed
        chain().run(steps=10_000, dt=dt, insist=True, progress=False)
    assert err.value.step == nan_step and "likely cause: dt = " in str(err.value)


@pytest.mark.parametrize("options, message", [
    (dict(every=0), "Guard.every: must be an integer >= 1"),
    (dict(every=2.5), "Guard.every: must be an integer >= 1"),
    (dict(max_strain=0.0), "Guard.max_strain: must be > 0"),
    (dict(max_speed=-1.0), "Guard.max_speed: must be > 0"),
])
def test_bad_guards(options, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Guard(**options)


def test_bad_guard_argument():
    with pytest.raises(ValueError, match="guard must be a Guard, an integer"):
        falling().run(steps=1, dt=0.01, guard="often")
