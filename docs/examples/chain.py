"""A clamped chain of bonded spheres creeping under an end load (Maxwell bonds).

Five touching spheres on the x axis, sphere 0 clamped, a constant transverse
load P on the last centre. The bonds bend elastically (the moments do not
relax) and creep in shear: once the start-up transient has gone, every bond
carries the shear force P and the tip moves at the closed-form rate
N_b P L_init / (eta A) on top of the static deflection.
"""

import numpy as np

import viscobond as vb

N_BONDS = 4                  # bonds; N_BONDS + 1 spheres
RADIUS = 1e-3                # sphere radius [m]
RATIO = 0.5                  # bond radius / sphere radius
YOUNG, POISSON = 1e8, 0.3    # bond Young modulus [Pa], Poisson ratio
DENSITY = 2500.0             # [kg/m3]
VISCOSITY = 3.3e5            # [Pa s]: tau_t = eta / G = 8.6 ms, 5 first bending periods
LOAD = 5e-6                  # end load [N], along y
DAMPED_UNTIL = 0.010         # local damping kills the start-up transient until then [s]
FIT_FROM, END = 0.014, 0.043  # the creep rate is fitted over [FIT_FROM, END] [s]


def build():
    particles = vb.Particles()
    x = 2 * RADIUS * np.arange(N_BONDS + 1)
    particles.add(position=np.c_[x, np.zeros((N_BONDS + 1, 2))], radius=RADIUS,
                  density=DENSITY)
    particles.fixed_translation[0] = particles.fixed_rotation[0] = True     # the clamp
    bonds = vb.Bonds.from_pairs(particles, [(k, k + 1) for k in range(N_BONDS)],
                                radius_ratio=RATIO, young=YOUNG, poisson=POISSON,
                                viscosity=VISCOSITY)
    scene = vb.Scene(particles, bonds, seed=0)
    scene.pipeline = vb.default_pipeline(
        scene, law=vb.Maxwell(relaxation="exponential"), breakage=False, damping=0.7,
        loads=[vb.PointLoad([N_BONDS], force=(0.0, LOAD, 0.0))],
        recorders=[vb.Recorder(vb.every(50), "position")])
    return scene


def closed_form(bonds):
    """Static tip deflection and steady creep rate of the chain [m, m/s]."""
    rb, length = bonds.radius[0], bonds.length_init[0]
    area, inertia = np.pi * rb**2, np.pi * rb**4 / 4
    shear_modulus = YOUNG / (2 * (1 + POISSON))
    k_b, k_s = YOUNG * inertia / length, shear_modulus * area / length
    d = 2 * RADIUS
    static = LOAD * (d**2 * (N_BONDS**3 / 3 - N_BONDS / 12) / k_b + N_BONDS / k_s)
    rate = N_BONDS * LOAD * length / (VISCOSITY * area)
    return static, rate


def main():
    scene = build()
    dt = 0.2 * vb.critical_timestep(scene)
    print(f"critical step {float(vb.critical_timestep(scene)):.4g} s, dt = {dt:.4g} s")
    scene.plan()
    scene.run(until=DAMPED_UNTIL, dt=dt)                       # damped start-up
    scene.pipeline = [s for s in scene.pipeline if not isinstance(s, vb.LocalDamping)]
    ds = scene.run(until=END)                                  # undamped creep, same dt
    t = ds.time.values
    u = ds.position.isel(particle=-1, xyz=1).values            # tip deflection [m]
    window = t >= FIT_FROM
    rate, intercept = np.polyfit(t[window], u[window], 1)
    static, rate_closed = closed_form(scene.bonds)
    print(f"static deflection: closed form {static:.5e} m, fitted line at t = 0 "
          f"{intercept:.5e} m")
    print(f"creep rate: measured {rate:.5e} m/s, closed form {rate_closed:.5e} m/s, "
          f"relative error {rate / rate_closed - 1:+.2e}")
    return rate / rate_closed - 1


if __name__ == "__main__":
    main()
