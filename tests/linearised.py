"""The bonded scene linearised about its initial state: an exact reference
for stability limits, built from SPEC.md independently of the kernels (tests only).

With the generalised coordinates q = (x_i, theta_i) per particle, a bond sees
the relative displacement of its midpoint u = x_j - x_i + [r_c]x (theta_i +
theta_j) / 2 and the relative rotation phi = theta_i - theta_j; its energy
(k_a |u_n|^2 + k_s |u_t|^2 + k_tor |phi_n|^2 + k_b |phi_t|^2) / 2 gives
K = B^T C B, whose gradient is exactly SPEC's loads (shear lever (r_c / 2) x F_t
on both particles, restoring moments). The angular frequencies are the square
roots of the eigenvalues of M^-1/2 K M^-1/2, M = diag(m, m, m, I_p, I_p, I_p, ...).
"""

import numpy as np

from viscobond.studies.analysis import bond_stiffness


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def stiffness(p, b):
    """K (6n, 6n) over (x_i, theta_i) of every particle [N/m, N, N m]."""
    k = bond_stiffness(b)
    n = len(p)
    K = np.zeros((6 * n, 6 * n))
    for e, (i, j) in enumerate(zip(b.i, b.j)):
        rc = p.position[j] - p.position[i]
        along = np.outer(rc, rc) / (rc @ rc)
        B_u, B_phi = np.zeros((3, 6 * n)), np.zeros((3, 6 * n))
        B_u[:, 6 * j:6 * j + 3] += np.eye(3)
        B_u[:, 6 * i:6 * i + 3] -= np.eye(3)
        B_u[:, 6 * i + 3:6 * i + 6] += _skew(rc) / 2
        B_u[:, 6 * j + 3:6 * j + 6] += _skew(rc) / 2
        B_phi[:, 6 * i + 3:6 * i + 6] += np.eye(3)
        B_phi[:, 6 * j + 3:6 * j + 6] -= np.eye(3)
        C_u = k["k_a"][e] * along + k["k_s"][e] * (np.eye(3) - along)
        C_phi = k["k_tor"][e] * along + k["k_b"][e] * (np.eye(3) - along)
        K += B_u.T @ C_u @ B_u + B_phi.T @ C_phi @ B_phi
    return K


def modes(p, b, keep_fixed=False):
    """(w^2 ascending, eigenvectors, rotational mask) of M^-1/2 K M^-1/2,
    over the free degrees of freedom (all of them with ``keep_fixed``)."""
    n = len(p)
    mass = np.repeat(np.stack([p.mass, p.inertia], 1), 3, axis=1).ravel()
    free = np.ones(6 * n, dtype=bool) if keep_fixed else ~np.repeat(
        np.stack([p.fixed_translation, p.fixed_rotation], 1), 3, axis=1).ravel()
    s = 1 / np.sqrt(mass[free])
    w2, vec = np.linalg.eigh(s[:, None] * stiffness(p, b)[np.ix_(free, free)] * s[None, :])
    return w2, vec, np.tile([False] * 3 + [True] * 3, n)[free]
