"""Plain-numpy twins of the bond kernels: independent references for the tests only.

Written vectorised over bonds and from the formulas of SPEC.md (axis-angle
form of the rotations), not translated from the kernels.
"""

import numpy as np


def skew(v):
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def axis_angle(axis, angle):
    """Rodrigues: rotation matrices for unit axes (..., 3) and angles (...)."""
    K = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * K @ K


def kinematics(x, v, w, r, i, j, rb, n_prev, dt):
    """Returns (n, L_b, T, dd_n, dd_t, dphi_n, dphi_t) for every bond: SPEC's
    v_rel dt and w_rel dt in the mid-step geometry, the mean rotation's lever
    in Cayley form, split about the mid-step normal and turned onto the
    current one; T the mean rotation of the spheres corrected onto n."""
    rc = x[j] - x[i]
    unit = lambda u: u / np.linalg.norm(u, axis=1, keepdims=True)
    n = unit(rc)
    L = np.linalg.norm(rc, axis=1) - np.sqrt(r[i] ** 2 - rb**2) - np.sqrt(r[j] ** 2 - rb**2)
    D = (v[j] - v[i]) * dt
    mid = rc - D / 2
    m = unit(mid)
    phi = (w[i] + w[j]) * dt / 2
    a = np.linalg.norm(phi, axis=1, keepdims=True)
    g = phi * np.where(a > 0, 2 * np.tan(a / 2) / np.where(a > 0, a, 1), 1.0)
    ends = D - np.cross(g, mid)
    apply = lambda R, u: np.einsum("bij,bj->bi", R, u)
    along = lambda u: m * np.sum(m * u, axis=1, keepdims=True)
    turn = rotation_between(m, n)
    w_rel = (w[i] - w[j]) * dt
    dd_n, dphi_n = apply(turn, along(ends)), apply(turn, along(w_rel))
    dd_t, dphi_t = apply(turn, ends - along(ends)), apply(turn, w_rel - along(w_rel))
    mean = rotation_vector(phi)
    T = rotation_between(apply(mean, n_prev), n) @ mean
    return n, L, T, dd_n, dd_t, dphi_n, dphi_t


def rotation_vector(phi):
    """Rotation matrices of rotation vectors (..., 3)."""
    angle = np.linalg.norm(phi, axis=-1)
    axis = np.where(angle[..., None] > 0, phi / np.where(angle > 0, angle, 1)[..., None],
                    [1.0, 0, 0])
    return axis_angle(axis, angle)


def rotation_between(a, b):
    """Rotations about a x b taking unit vectors a onto b (axis-angle form)."""
    c = np.cross(a, b)
    s = np.linalg.norm(c, axis=1)
    angle = np.arctan2(s, np.sum(a * b, axis=1))
    axis = np.where(s[:, None] > 0, c / np.where(s > 0, s, 1)[:, None], [1.0, 0, 0])
    return axis_angle(axis, angle)


def maxwell(state, T, n, increments, radius, young, poisson, viscosity, length_init, dt,
            exponential=False, relax_moments=False):
    """One Maxwell update: state = (F_n, F_t, M_n, M_t) (nb, 3) each; returns the new one."""
    F_n, F_t, M_n, M_t = (np.einsum("bij,bj->bi", T, s) for s in state)
    dd_n, dd_t, dphi_n, dphi_t = increments
    along = lambda u: n * np.sum(n * u, axis=1, keepdims=True)
    F_n, M_n = along(F_n), along(M_n)
    F_t, M_t = F_t - along(F_t), M_t - along(M_t)
    A, I = np.pi * radius**2, np.pi * radius**4 / 4
    J = 2 * I
    kn, kt = young, young / (2 * (1 + poisson))

    def factors(tau):
        z = dt / tau
        if not exponential:
            return 1 - z, np.ones_like(z)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.exp(-z), np.where(z > 0, (1 - np.exp(-z)) / z, 1.0)

    (an, gn), (at, gt) = factors(viscosity / kn), factors(viscosity / kt)
    one = (np.ones_like(an), np.ones_like(an))
    (amt, gmt), (amn, gmn) = ((an, gn), (at, gt)) if relax_moments else (one, one)
    c = lambda k: (k / length_init)[:, None]
    return (an[:, None] * F_n + gn[:, None] * c(kn * A) * dd_n,
            at[:, None] * F_t + gt[:, None] * c(kt * A) * dd_t,
            amn[:, None] * M_n - gmn[:, None] * c(kt * J) * dphi_n,
            amt[:, None] * M_t - gmt[:, None] * c(kn * I) * dphi_t)


def bond_loads(x, i, j, state, n_particles):
    """Total force and torque on each particle from the bonds' state."""
    F_n, F_t, M_n, M_t = state
    half = (x[j] - x[i]) / 2
    force, torque = np.zeros((n_particles, 3)), np.zeros((n_particles, 3))
    np.add.at(force, i, F_n + F_t)
    np.add.at(force, j, -(F_n + F_t))
    np.add.at(torque, i, M_n + M_t + np.cross(half, F_t))
    np.add.at(torque, j, -(M_n + M_t) + np.cross(half, F_t))
    return force, torque


def stresses(state, n, radius):
    """(sigma, tau) of SPEC.md's breakage criteria."""
    F_n, F_t, M_n, M_t = state
    A, I = np.pi * radius**2, np.pi * radius**4 / 4
    sigma = np.sum(F_n * n, axis=1) / A + np.linalg.norm(M_t, axis=1) * radius / I
    tau = np.linalg.norm(F_t, axis=1) / A + np.linalg.norm(M_n, axis=1) * radius / (2 * I)
    return sigma, tau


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
