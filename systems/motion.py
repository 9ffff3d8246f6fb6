"""Specimen ends: PrescribedMotion and PrescribedPath (leapfrog with some
particles on a prescribed path, the held or oscillating ends of a
specimen) and EndDamper (a dashpot from some particles to the ground)."""

from __future__ import annotations

import math

import numpy as np

from viscobond.systems.kernels.leapfrog import leapfrog_step
from viscobond.systems.kernels.motion import RAMP, SINE, damper_step, motion_step
from viscobond.systems.leapfrog import PARALLEL_MIN, Leapfrog
from viscobond.engine.system import System
from viscobond.systems.loads import _vector


class _Prescribed(Leapfrog):
    """Leapfrog with the listed particles on a prescribed path (the checks
    both kinds share)."""

    def __init__(self, particles):
        super().__init__()
        index = np.atleast_1d(np.asarray(particles))
        if index.ndim != 1 or index.size == 0 or index.dtype.kind not in "iu":
            raise ValueError(f"{self.name}.particles: expected a non-empty list of "
                             f"particle indices (integers), got {particles!r}")
        self.particles = index.astype(np.int64)

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        if reason is None:
            p = tables["particles"]
            n = len(p)
            outside = self.particles[(self.particles < 0) | (self.particles >= n)]
            if outside.size:
                raise ValueError(f"{self.name}.particles: {outside.tolist()} outside "
                                 f"0..{n - 1}")
            free = self.particles[~p.fixed_translation[self.particles]]
            if free.size:
                raise ValueError(f"{self.name}.particles: particle {int(free[0])} is not "
                                 f"fixed_translation; prescribe it (Particles.add(..., "
                                 f"prescribed_velocity=0) or fixed_translation[p] = True)")
        return reason


class PrescribedMotion(_Prescribed):
    """The leapfrog integrator (it takes Leapfrog's place in the pipeline) in
    which the listed particles follow a prescribed displacement u(t) from
    where they are, u(0) = 0::

        u(t) = amplitude * min(t / ramp, 1)                               ramp=
        u(t) = amplitude * (sin(2 pi frequency t + phase) - sin(phase))   frequency=

    Over the step from t to t + dt the listed particles move at the
    velocity (u(t + dt) - u(t)) / dt, so their positions are x(0) + u(t) at
    every step (to round-off), and the bonds see the increments u(t + dt) -
    u(t): an update exact for constant velocity over the step (Maxwell's and
    Burgers' "exponential") then gives the law's exact response to the
    piecewise-linear path through the samples u(k dt). ``ramp=0`` is a step:
    the whole amplitude on the first step. The other particles are
    integrated as by :class:`Leapfrog`. The step is compiled
    (:meth:`engine.System.step_kernel`); :class:`PrescribedPath` takes any
    u(t), from Python.

    The listed particles must have ``fixed_translation`` (their velocity is
    prescribed, so forces do not move them; ``Particles.add(...,
    prescribed_velocity=0)``): ValueError before the run otherwise.

    Parameters
    ----------
    particles : sequence of int
        The prescribed particles (they all move alike).
    amplitude : 3-vector [m]
        The displacement's direction and size.
    frequency : float [Hz], optional
        The sine profile.
    phase : float [rad]
        Of the sine profile (default 0).
    ramp : float [s], optional
        The ramp-and-hold profile.

    Examples
    --------
    >>> PrescribedMotion([1], amplitude=(1e-6, 0, 0), frequency=50.0)
    PrescribedMotion([1], amplitude=(1e-06, 0.0, 0.0), frequency=50.0, phase=0.0)
    >>> PrescribedMotion([1], amplitude=(1e-6, 0, 0), ramp=1e-3)
    PrescribedMotion([1], amplitude=(1e-06, 0.0, 0.0), ramp=0.001)
    """

    def __init__(self, particles, amplitude, *, frequency=None, phase=0.0, ramp=None):
        super().__init__(particles)
        if (frequency is None) == (ramp is None):
            raise ValueError("PrescribedMotion: give one of frequency= or ramp=, got "
                             + ("both" if frequency is not None else "neither"))
        self.amplitude = _vector("PrescribedMotion.amplitude", amplitude)
        self.frequency, self.phase, self.ramp = frequency, float(phase), ramp
        if frequency is not None and not (math.isfinite(frequency) and frequency > 0):
            raise ValueError(f"PrescribedMotion.frequency: expected a finite frequency > 0 "
                             f"[Hz], got {frequency!r}")
        if not math.isfinite(self.phase):
            raise ValueError(f"PrescribedMotion.phase: expected a finite angle, got {phase!r}")
        if ramp is not None and not (math.isfinite(ramp) and ramp >= 0):
            raise ValueError(f"PrescribedMotion.ramp: expected a finite time >= 0 [s], "
                             f"got {ramp!r}")

    def step_kernel(self, view):
        if self.frequency is not None:
            profile = (SINE, float(self.frequency), self.phase, 0.0)
        else:
            profile = (RAMP, 0.0, 0.0, float(self.ramp))
        leapfrog = super().step_kernel(view)[1]
        return motion_step, (*leapfrog, self.particles, self.amplitude, *profile)

    def __repr__(self):
        head = (f"PrescribedMotion({self.particles.tolist()}, "
                f"amplitude={tuple(self.amplitude.tolist())}")
        if self.frequency is not None:
            return f"{head}, frequency={self.frequency!r}, phase={self.phase!r})"
        return f"{head}, ramp={self.ramp!r})"


class PrescribedPath(_Prescribed):
    """:class:`PrescribedMotion` along any path ``displacement(t) -> 3-vector``
    [m] (displacement(0) = 0), run from Python on every step.

    >>> PrescribedPath([1], displacement=abs)  # doctest: +ELLIPSIS
    PrescribedPath([1], displacement=<built-in function abs>)
    """

    #: no compiled step: the path is a Python callable
    step_kernel = System.step_kernel

    def __init__(self, particles, displacement):
        super().__init__(particles)
        if not callable(displacement):
            raise ValueError(f"PrescribedPath.displacement: expected a callable u(t), got "
                             f"{displacement!r}")
        self.displacement = displacement

    def run(self, view):
        t, dt = view.time, view.dt
        u0, u1 = (_vector("PrescribedPath.displacement(t)", self.displacement(s))
                  for s in (t, t + dt))
        p = view.particles
        p.velocity[self.particles] = (u1 - u0) / dt
        status = leapfrog_step(view.step, t, dt, view.last_dt, len(p.mass) >= PARALLEL_MIN,
                               p.position, p.velocity, p.angular_velocity, p.force, p.torque,
                               p.mass, p.inertia, p.fixed_translation, p.fixed_rotation)
        if status >= 0:
            self.kernel_failed(view, status)

    def __repr__(self):
        return f"PrescribedPath({self.particles.tolist()}, displacement={self.displacement!r})"


class EndDamper(System):
    """A linear dashpot from each listed particle to the ground: F -= c v.

    A creep test uses it to take the ring of the masses on the bond
    springs out of the curve (critical damping of the end's mode) at the
    price of a force c v against the creep.

    >>> EndDamper([1], 0.5)
    EndDamper([1], coefficient=0.5)
    """

    requires = ("particles",)
    reads = ("particles.velocity",)
    accumulates = ("particles.force",)

    def __init__(self, particles, coefficient, trigger=None):
        super().__init__(trigger)
        index = np.atleast_1d(np.asarray(particles))
        if index.ndim != 1 or index.size == 0 or index.dtype.kind not in "iu":
            raise ValueError(f"EndDamper.particles: expected a non-empty list of particle "
                             f"indices (integers), got {particles!r}")
        self.particles = index.astype(np.int64)
        try:
            self.coefficient = float(coefficient)
        except (TypeError, ValueError):
            self.coefficient = math.nan
        if not (math.isfinite(self.coefficient) and self.coefficient >= 0):
            raise ValueError(f"EndDamper.coefficient: expected a finite number >= 0 [N s/m], "
                             f"got {coefficient!r}")

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        n = len(tables["particles"]) if reason is None else 0
        if reason is None and np.any((self.particles < 0) | (self.particles >= n)):
            raise ValueError(f"EndDamper.particles: {self.particles.tolist()} has an index "
                             f"outside 0..{n - 1}")
        return reason

    def step_kernel(self, view):
        return damper_step, (view.particles.force, view.particles.velocity, self.particles,
                             self.coefficient)

    def __repr__(self):
        return f"EndDamper({self.particles.tolist()}, coefficient={self.coefficient!r})"
