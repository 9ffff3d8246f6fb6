"""A system of your own with a compiled step: a linear drag F -= c v on every
particle, written in this script. It joins the compiled loop of the run
(scene.run_counts shows one compiled call for the whole run) and gives the
same bits as the step-by-step reference path."""

import numba
import numpy as np

import viscobond as vb


@numba.njit(cache=True)
def drag_step(step, time, dt, last_dt, force, velocity, c):
    for p in range(force.shape[0]):
        for d in range(3):
            force[p, d] -= c * velocity[p, d]
    return -1  # no error


class LinearDrag(vb.System):
    requires = ("particles",)
    reads = ("particles.velocity",)
    accumulates = ("particles.force",)

    def __init__(self, c):
        super().__init__()
        self.c = float(c)  # [N s/m]

    def step_kernel(self, view):
        return drag_step, (view.particles.force, view.particles.velocity, self.c)


def falling_spheres(compiled, c=1e-4, steps=20_000, dt=1e-5):
    """Ten free spheres (1 mm, 2500 kg/m^3) falling under gravity with the drag."""
    particles = vb.Particles()
    particles.add(position=np.c_[np.arange(10) * 3e-3, np.zeros((10, 2))], radius=1e-3,
                  density=2500.0)
    scene = vb.Scene(particles)
    scene.pipeline = [vb.Gravity((0.0, 0.0, -9.81)), LinearDrag(c), vb.Leapfrog()]
    scene.run(steps=steps, dt=dt, guard=None, compiled=compiled, progress=False)
    return scene


if __name__ == "__main__":
    fast, slow = falling_spheres(True), falling_spheres(False)
    m = fast.particles.mass[0]
    terminal = -m * 9.81 / 1e-4  # the drag's terminal velocity [m/s]
    v = fast.particles.velocity[:, 2]
    print(f"compiled calls {fast.run_counts['stretches']}, steps compiled "
          f"{fast.run_counts['compiled_steps']}, steps from Python "
          f"{fast.run_counts['python_steps']}")
    print(f"same bits as the reference path: "
          f"{np.array_equal(fast.particles.position, slow.particles.position)}")
    t, tau = fast.time, m / 1e-4
    print(f"velocity {v[0]:.6e} m/s, closed form {terminal * -np.expm1(-t / tau):.6e} m/s")
