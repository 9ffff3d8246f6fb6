"""Leapfrog: the kick-drift integrator for translation and rotation of spheres."""

from __future__ import annotations

from viscobond.engine.system import System
from viscobond.systems.kernels.leapfrog import leapfrog_step

#: fewer particles than this step serially (no thread start-up)
PARALLEL_MIN = 4096


class Leapfrog(System):
    """Kick-drift leapfrog (as MUSEN and YADE): v <- v + F/m h, w <- w + M/I h,
    x <- x + v dt, with h = (last_dt + dt) / 2, which is the first half kick
    dt / 2 at step 0 and dt after it.

    Velocities live at half steps: after the step, ``velocity`` is the one that
    carried the particle from x(t) to x(t + dt). Fixed particles keep their
    (prescribed) velocities. Constant forces are integrated exactly.
    """

    requires = ("particles",)
    reads = ("particles.force", "particles.torque", "particles.mass", "particles.inertia",
             "particles.fixed_translation", "particles.fixed_rotation")
    writes = ("particles.position", "particles.velocity", "particles.angular_velocity")
    advances_time = True

    def step_kernel(self, view):
        p = view.particles
        return leapfrog_step, (len(p.mass) >= PARALLEL_MIN, p.position, p.velocity,
                               p.angular_velocity, p.force, p.torque, p.mass, p.inertia,
                               p.fixed_translation, p.fixed_rotation)

    def kernel_failed(self, view, status):
        p = view.particles
        raise view.non_finite("particles", int(status), f"position {p.position[status].tolist()}, "
                              f"angular velocity {p.angular_velocity[status].tolist()}")
