"""A bond law written in a user's script: the standard linear solid (Zener), a
spring E_inf = relaxed * E in parallel with a Maxwell arm (E, eta), per
direction (normal: E, tangential: G = E / (2 (1 + nu))), with elastic moments
of the instantaneous modulus (1 + relaxed) E. It declares a per-bond kernel,
so the plan runs it in the fused, vectorised, parallel bond pass, and its
stiffness for the time-step estimate. Run it to check it: check_law's
contract, then its creep and relaxation against the closed forms (the
compare-laws study with this law added)."""

import numba

import viscobond as vb
from viscobond.systems.bond_laws.base import (KINEMATICS, MATERIAL, RELAXATION, STATE,
                                              explicit_relaxation, relaxation_mode)
from viscobond.systems.kernels.bond_laws.common import section
from viscobond.systems.kernels.bond_laws.maxwell import relaxation
from viscobond.systems.kernels.vector import add, axpy, scale, sub


@numba.njit(cache=True, inline="always")
def zener_coefficients(radius, young, poisson, viscosity, length_init, dt, mode, relaxed):
    area, bend, twist, kn, kt = section(radius, young, poisson)
    an, gn = relaxation(dt, viscosity / kn, mode)      # the arm: Maxwell's update
    at, gt = relaxation(dt, viscosity / kt, mode)
    s, inv_l = area / length_init, 1.0 / length_init
    return (an, gn * kn * s, relaxed * kn * s, at, gt * kt * s, relaxed * kt * s,
            (1.0 + relaxed) * kt * twist * inv_l, (1.0 + relaxed) * kn * bend * inv_l)


@numba.njit(cache=True, inline="always")
def zener_apply(n, dist, state, increments, c):
    fn, ft, mn, mt, arm_n, arm_t = state   # total forces, moments, the arm's forces
    dd_n, dd_t, dphi_n, dphi_t = increments
    new_n, new_t = axpy(scale(c[0], arm_n), c[1], dd_n), axpy(scale(c[3], arm_t), c[4], dd_t)
    return (add(axpy(sub(fn, arm_n), c[2], dd_n), new_n),    # spring + arm
            add(axpy(sub(ft, arm_t), c[5], dd_t), new_t),
            axpy(mn, -c[6], dphi_n), axpy(mt, -c[7], dphi_t), new_n, new_t)


class Zener(vb.BondLaw):
    reads = (*MATERIAL, "bonds.viscosity", *KINEMATICS)
    state = (*STATE, "bonds.arm_normal", "bonds.arm_tangential")
    columns = tuple(vb.Column(name, unit="N", shape=(3,), default=0.0, check="finite",
                              doc=f"{kind} force of the Maxwell arm (Zener)")
                    for name, kind in (("arm_normal", "normal"), ("arm_tangential", "tangential")))
    options = ("relaxed", "relaxation")
    kernel = vb.BondKernel(zener_coefficients, zener_apply,
                           ("radius", "young", "poisson", "viscosity", "length_init"),
                           (True, False, True, False, True, False))

    def __init__(self, relaxed=0.5, relaxation="exponential"):
        self.relaxed, self.relaxation = float(relaxed), relaxation
        self._mode = relaxation_mode("Zener", relaxation, RELAXATION)

    def kernel_options(self):
        return self._mode, self.relaxed

    def moduli(self, bonds):      # what a fast deformation meets: both springs
        E = (1.0 + self.relaxed) * bonds.young
        return E, E / (2 * (1 + bonds.poisson))

    def timestep_limits(self, bonds):
        if self.relaxation != "explicit":
            return ()
        E, G = bonds.young, bonds.young / (2 * (1 + bonds.poisson))
        return (explicit_relaxation(bonds, E / bonds.viscosity, G / bonds.viscosity),)

    def relaxation_modulus(self, k, c, k_kelvin, c_kelvin):   # for compare-laws, per elongation
        return {"stiffness": self.relaxed * k, "weights": (k,), "rates": (k / c,)}


if __name__ == "__main__":
    import math
    import sys

    from viscobond.studies import compare_laws
    from viscobond.testing import check_law, spring_energy

    law = Zener(relaxed=0.5)
    springs = lambda ds, bonds: spring_energy(ds, bonds) / (1 + law.relaxed)  # noqa: E731
    print(check_law(law, elastic_columns={"viscosity": math.inf}, stored_energy=springs))
    ds = compare_laws.run(out="zener", smoke="--smoke" in sys.argv, laws=[law], builtin=False)
    name = ds.law.values[0]
    print(f"{name}: creep error {float(ds.creep_error[0]):.3g}, "
          f"relaxation error {float(ds.relaxation_error[0]):.3g}")
