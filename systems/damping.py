"""LocalDamping: Cundall's non-viscous damping for quasi-static problems."""

from __future__ import annotations

from viscobond.engine.pipeline import number
from viscobond.engine.system import System
from viscobond.systems.kernels.damping import damping_step


class LocalDamping(System):
    """Cundall's local damping (YADE's NewtonIntegrator ``damping``): every
    force and torque component is reduced by ``coefficient`` times its size
    when it drives the motion and increased when it opposes it. It removes
    kinetic energy without changing static equilibria; it belongs after every
    force and before the integrator (the pipeline check enforces the former).

    >>> LocalDamping(0.3)
    LocalDamping(0.3)
    """

    requires = ("particles",)
    # it reads the forces it damps, so the check puts it after every adder
    reads = ("particles.force", "particles.torque", "particles.velocity",
             "particles.angular_velocity", "particles.mass", "particles.inertia")
    accumulates = ("particles.force", "particles.torque")

    def __init__(self, coefficient: float, trigger=None):
        super().__init__(trigger)
        self.coefficient = number("LocalDamping.coefficient", coefficient)
        if not 0 <= self.coefficient < 1:
            raise ValueError(f"LocalDamping.coefficient: must be in [0, 1), got {coefficient!r}")

    def step_kernel(self, view):
        p = view.particles
        return damping_step, (p.force, p.torque, p.velocity, p.angular_velocity, p.mass,
                              p.inertia, self.coefficient)

    def __repr__(self):
        return f"LocalDamping({self.coefficient})"
