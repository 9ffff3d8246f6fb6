"""One bonded pair, every bond law: a stretch at constant rate.

Both spheres are prescribed (no inertia): sphere 0 is held, sphere 1 moves
away along the bond at the constant speed V, so the bond elongates as
x(t) = V t. Every law reads the same Bonds table (Burgers also reads the
Kelvin arm's two columns, which the others ignore); only ``law=`` changes.
The closed forms, with K = E A / L_init, C = eta A / L_init and the Kelvin
arm's K_K, C_K:

- Elastic:       F = K V t
- Kelvin-Voigt:  F = K V t + C V                      (t > 0)
- Maxwell:       F = C V (1 - exp(-t / tau)),  tau = C / K = eta / E
- Burgers:       F = V int_0^t G(s) ds with its relaxation modulus G

The updates that are exact for a velocity constant over the step (Elastic,
Kelvin-Voigt, and the "exponential" Maxwell and Burgers updates) meet them
to round-off; "explicit" is first order in dt / tau, "trapezoidal" second.
"""

import numpy as np

import viscobond as vb

RADIUS, RATIO = 1e-3, 0.5           # sphere radius [m], bond radius / sphere radius
YOUNG, POISSON = 1e8, 0.3           # [Pa], [1]
TAU = 1e-3                          # Maxwell relaxation time eta / E [s]
KELVIN_YOUNG, KELVIN_VISCOSITY = YOUNG, 2 * YOUNG * TAU     # the Burgers Kelvin arm
STEPS_PER_TAU, END = 200, 4.0       # dt = TAU / STEPS_PER_TAU; run to END * TAU
LAWS = [vb.Elastic(), vb.KelvinVoigt(), vb.Maxwell("explicit"), vb.Maxwell("exponential"),
        vb.Maxwell("trapezoidal"), vb.Burgers("explicit"), vb.Burgers("exponential")]


def build(law):
    """The pair with ``law``; both spheres prescribed, sphere 1 at speed V."""
    held = dict(prescribed_angular_velocity=[0.0, 0.0, 0.0])
    particles = vb.Particles()
    particles.add(position=[0.0, 0.0, 0.0], radius=RADIUS, density=2500.0,
                  prescribed_velocity=[0.0, 0.0, 0.0], **held)
    particles.add(position=[2 * RADIUS, 0.0, 0.0], radius=RADIUS, density=2500.0,
                  prescribed_velocity=[0.0, 0.0, 0.0], **held)
    bonds = vb.Bonds.from_pairs(particles, [(0, 1)], radius_ratio=RATIO, young=YOUNG,
                                poisson=POISSON, viscosity=YOUNG * TAU,
                                kelvin_young=KELVIN_YOUNG, kelvin_viscosity=KELVIN_VISCOSITY)
    speed = 1e-2 * bonds.length_init[0] / (END * TAU)        # 1 % strain at the end
    particles.velocity[1] = (speed, 0.0, 0.0)
    scene = vb.Scene(particles, bonds, seed=0)
    scene.pipeline = vb.default_pipeline(scene, law=law, breakage=False,
                                         recorders=[vb.Recorder(vb.every(10), "force_normal")])
    return scene, speed


def closed_form(law, bonds, speed, t):
    """The force on sphere 0 along x [N] at times t of the stretch at ``speed``."""
    area, length = np.pi * bonds.radius[0] ** 2, bonds.length_init[0]
    K, C = YOUNG * area / length, YOUNG * TAU * area / length
    if isinstance(law, vb.Elastic):
        return K * speed * t
    if isinstance(law, vb.KelvinVoigt):
        return K * speed * t + np.where(t > 0, C * speed, 0.0)
    if isinstance(law, vb.Maxwell):
        return C * speed * -np.expm1(-t / TAU)
    # Burgers: Maxwell (K, C) in series with Kelvin-Voigt (KK, CK)
    KK, CK = KELVIN_YOUNG * area / length, KELVIN_VISCOSITY * area / length
    p1, p2 = C / K + C / KK + CK / KK, C * CK / (K * KK)
    q1, q2 = C, C * CK / KK
    D = np.sqrt(p1**2 - 4 * p2)
    r1, r2 = (p1 - D) / (2 * p2), (p1 + D) / (2 * p2)
    return speed * ((q1 - q2 * r1) * -np.expm1(-r1 * t) / r1
                    - (q1 - q2 * r2) * -np.expm1(-r2 * t) / r2) / D


def main():
    dt = TAU / STEPS_PER_TAU
    errors = {}
    print(f"{'law':<55} {'F(end) [N]':>12} {'closed form':>12} {'max error':>10}")
    for law in LAWS:
        scene, speed = build(law)
        ds = scene.run(steps=int(END * STEPS_PER_TAU), dt=dt)
        t = ds.time.values
        force = ds.force_normal.isel(bond=0, xyz=0).values       # on sphere 0, tension > 0
        exact = closed_form(law, scene.bonds, speed, t)
        errors[repr(law)] = np.max(np.abs(force - exact)) / np.max(np.abs(exact))
        print(f"{law!r:<55} {force[-1]:12.5e} {exact[-1]:12.5e} {errors[repr(law)]:10.2e}")
    return errors


if __name__ == "__main__":
    main()
