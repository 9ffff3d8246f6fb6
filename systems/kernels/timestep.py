"""Kernels of engine.timestep: each bond's own two-body modes in closed form."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def pair_modes(position, i, j, k_a, k_s, k_b, k_tor, st, sr):
    """lambda_max of each bond's mass-normalised 12 x 12 block A_b and
    whether its top mode is mostly rotation, in closed form.

    A_b = (D S)^T C (D S) (engine.timestep.bond_blocks) shares its non-zero
    eigenvalues with the 6 x 6 M = C^1/2 D S^2 D^T C^1/2. In the bond frame
    (e1 along r_c, l = |r_c|, H = [r_c]x / 2), with S_t = s_ti^2 + s_tj^2,
    S_r = s_ri^2 + s_rj^2, Delta = s_ri^2 - s_rj^2 (s = 1 / sqrt(m or I),
    0 where fixed), D S^2 D^T = [[S_t + S_r H H^T, Delta H], [Delta H^T,
    S_r]] and C = diag(k_a, k_s, k_s, k_tor, k_b, k_b), so M splits into the
    axial mode k_a S_t, the torsion mode k_tor S_r and twice the 2 x 2
    [[k_s (S_t + S_r l^2 / 4), -Delta l / 2 sqrt(k_s k_b)], [., k_b S_r]]
    (shear coupled to bending). A mode w of M is the mode
    v = (D S)^T C^1/2 w of A_b; ``rotational`` is its rotation share > 1/2.

    position (n, 3) float64 [m]; i, j (nb,) int64; k_a, k_s [N/m], k_b,
    k_tor [N m] (nb,) float64; st, sr (n,) float64 [kg^-1/2, (kg m^2)^-1/2].
    Returns (w2 (nb,) float64 [rad^2/s^2], rotational (nb,) bool).
    """
    nb = i.shape[0]
    w2 = np.empty(nb)
    rotational = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        a, c = i[b], j[b]
        l2 = 0.0
        for d in range(3):
            l2 += (position[c, d] - position[a, d]) ** 2
        sti, stj, sri, srj = st[a] ** 2, st[c] ** 2, sr[a] ** 2, sr[c] ** 2
        St, Sr, delta = sti + stj, sri + srj, sri - srj
        axial, torsion = k_a[b] * St, k_tor[b] * Sr
        p = k_s[b] * (St + 0.25 * Sr * l2)
        r = k_b[b] * Sr
        q = -0.5 * math.sqrt(l2) * delta * math.sqrt(k_s[b] * k_b[b])
        mean, half = 0.5 * (p + r), 0.5 * (p - r)
        root = math.sqrt(half * half + q * q)
        coupled = mean + root
        top = max(axial, torsion, coupled)
        w2[b] = top
        if top == axial:
            continue  # pure translation
        if top == torsion:
            rotational[b] = True
            continue
        # the 2 x 2's top eigenvector (w_u, w_phi), then v's two shares
        if root == 0.0:
            wu, wp = 1.0, 0.0
        elif half >= 0.0:
            wu, wp = half + root, q
        else:
            wu, wp = q, root - half
        alpha = 0.5 * math.sqrt(l2 * k_s[b]) * wu
        beta = math.sqrt(k_b[b]) * wp
        trans = k_s[b] * wu * wu * St
        rot = sri * (beta - alpha) ** 2 + srj * (alpha + beta) ** 2
        rotational[b] = rot > trans
    return w2, rotational
