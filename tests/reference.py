"""Plain-numpy twins of the kernels: independent references for the tests.

The bond kernels' twins (kinematics, Maxwell, loads, stresses) live in
studies/numpy_reference.py, where the benchmark study's numpy step uses them
too; they are re-exported here. Written vectorised from the formulas of
SPEC.md, not translated from the kernels.
"""

import numpy as np

from viscobond.studies.numpy_reference import bond_loads, kinematics, maxwell, stresses  # noqa: F401


def local_damping(force, velocity, mass, coefficient, dt):
    """Cundall's local damping of one (n, 3) force or torque array."""
    return force * (1 - coefficient * np.sign(force * (velocity + 0.5 * dt * force
                                                      / mass[:, None])))


def burgers(state, kelvin, T, n, increments, radius, young, poisson, viscosity, kelvin_young,
            kelvin_viscosity, length_init, dt, exponential=False):
    """One Burgers update. state = (F_n, F_t, M_n, M_t), kelvin = (x_n, x_t) (the Kelvin
    arm's deformation), (nb, 3) each; returns (new state, new kelvin).

    Per direction, y = (F, k_M x_K, k_M dd) obeys y' = M y / dt over the step with
    M = [[-(a + c), b, 1], [c, -b, 0], [0, 0, 0]], a = dt k / eta, b = dt k_K / eta_K,
    c = dt k / eta_K (k, k_K = E, E_K normal, G, G_K tangential; k_M = k A / L_init):
    y <- expm(M) y (scipy's Pade scaling and squaring of the augmented matrix, exact for
    constant velocity), or (I + M) y (forward Euler). A rigid Kelvin arm (E_K or eta_K
    inf) is b = c = 0. Moments as Maxwell's (no relaxation)."""
    from scipy.linalg import expm

    rotate = lambda s: np.einsum("bij,bj->bi", T, s)
    along = lambda u: n * np.sum(n * u, axis=1, keepdims=True)
    F_n, F_t, M_n, M_t = (rotate(s) for s in state)
    x_n, x_t = (rotate(s) for s in kelvin)
    F_n, M_n, x_n = along(F_n), along(M_n), along(x_n)
    F_t, M_t, x_t = F_t - along(F_t), M_t - along(M_t), x_t - along(x_t)
    dd_n, dd_t, dphi_n, dphi_t = increments
    A, I = np.pi * radius**2, np.pi * radius**4 / 4
    J = 2 * I
    shear = 1 / (2 * (1 + poisson))
    rigid = np.isinf(kelvin_young) | np.isinf(kelvin_viscosity)

    def direction(F, x, dd, k, k_K):
        k_M = (k * A / length_init)[:, None]
        M = np.zeros((len(F), 3, 3))
        with np.errstate(invalid="ignore"):
            b = np.where(rigid, 0.0, dt * k_K / kelvin_viscosity)
            c = np.where(rigid, 0.0, dt * k / kelvin_viscosity)
        M[:, 0, 0], M[:, 0, 1], M[:, 0, 2] = -(dt * k / viscosity + c), b, 1.0
        M[:, 1, 0], M[:, 1, 1] = c, -b
        step = expm(M) if exponential else np.eye(3) + M
        y = np.einsum("bij,bjd->bid", step, np.stack([F, k_M * x, k_M * dd], axis=1))
        return y[:, 0], y[:, 1] / k_M

    F_n, x_n = direction(F_n, x_n, dd_n, young, kelvin_young)
    F_t, x_t = direction(F_t, x_t, dd_t, young * shear, kelvin_young * shear)
    c = lambda k: (k / length_init)[:, None]
    return ((F_n, F_t, M_n - c(young * shear * J) * dphi_n, M_t - c(young * I) * dphi_t),
            (x_n, x_t))
