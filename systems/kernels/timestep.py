"""Kernels of engine.timestep: each bond's own two-body modes in closed form
(the refusal check) and the streamed block bound (the estimate)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def branch(position, image, cell, a, c, row):
    """The branch vector (tuple) x_c - x_a of the bond ``row`` from particle
    a to particle c or, in a periodic cell (``image`` (nb, 3) int64, H =
    ``cell`` (3, 3)), to c's image: x_c + H image[row] - x_a (the sums of
    bond_kinematics.periodic_bond_kinematics); ``image`` (0, 3): no cell."""
    if image.shape[0] == 0:
        return (position[c, 0] - position[a, 0], position[c, 1] - position[a, 1],
                position[c, 2] - position[a, 2])
    k0, k1, k2 = image[row, 0], image[row, 1], image[row, 2]
    return (position[c, 0] + (cell[0, 0] * k0 + cell[0, 1] * k1 + cell[0, 2] * k2)
            - position[a, 0],
            position[c, 1] + (cell[1, 0] * k0 + cell[1, 1] * k1 + cell[1, 2] * k2)
            - position[a, 1],
            position[c, 2] + (cell[2, 0] * k0 + cell[2, 1] * k1 + cell[2, 2] * k2)
            - position[a, 2])


@numba.njit(cache=True)
def pair_modes(position, image, cell, i, j, k_a, k_s, k_b, k_tor, st, sr):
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

    position (n, 3) float64 [m]; image, cell: :func:`branch` (image (nb,
    3) or (0, 3)); i, j (nb,) int64; k_a, k_s [N/m], k_b,
    k_tor [N m] (nb,) float64; st, sr (n,) float64 [kg^-1/2, (kg m^2)^-1/2].
    Returns (w2 (nb,) float64 [rad^2/s^2], rotational (nb,) bool).
    """
    nb = i.shape[0]
    w2 = np.empty(nb)
    rotational = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        a, c = i[b], j[b]
        r = branch(position, image, cell, a, c, b)
        l2 = r[0] ** 2 + r[1] ** 2 + r[2] ** 2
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


# -- the streamed block bound (engine.timestep.critical_timestep) ------------------------

#: Rayleigh-Ritz steps on span(v, M v) per particle; after the cluster step,
#: Newton steps from above (each an L D L^T factorisation) before LAPACK's
#: eigh takes over (top_eigenvalue)
LANCZOS, NEWTON = 2, 40
#: relative margin of the certificate lambda_max < rho (1 + CERTIFY)
CERTIFY = 1e-13
#: two directions with no symmetry (to break one a warm start has; the
#: cluster step's other two vectors)
NUDGE = np.array([0.31, -0.27, 0.45, 0.62, -0.18, 0.51])
NUDGE2 = np.array([-0.42, 0.36, 0.21, -0.17, 0.58, 0.53])
#: particles per parallel task (one set of scratch arrays each)
TASK = 256


@numba.njit(cache=True, error_model="numpy")
def adjacency(i, j, rows, n, entries):
    """Each particle's bond ends, for the particle-by-particle passes: the
    live bond k (rows[k] its table row) enters particle p's list as
    2 k (p = i) or 2 k + 1 (p = j), its i ends first, then its j ends,
    each in bond order (the dense version's np.add.at order).

    i, j (nb_table,) int64; rows (nb,) int64; n int (particles);
    entries (2 nb,) int32 or int64, filled. Returns offsets (n + 1,) int64:
    particle p's ends are entries[offsets[p]:offsets[p + 1]]."""
    count_i = np.zeros(n, np.int64)
    count = np.zeros(n + 1, np.int64)
    for k in range(rows.shape[0]):
        count_i[i[rows[k]]] += 1
        count[j[rows[k]] + 1] += 1
    offsets = np.zeros(n + 1, np.int64)
    for p in range(n):
        offsets[p + 1] = offsets[p] + count_i[p] + count[p + 1]
    fill_i = offsets[:-1].copy()
    fill_j = offsets[:-1] + count_i
    for k in range(rows.shape[0]):
        a, c = i[rows[k]], j[rows[k]]
        entries[fill_i[a]] = 2 * k
        fill_i[a] += 1
        entries[fill_j[c]] = 2 * k + 1
        fill_j[c] += 1
    return offsets


@numba.njit(cache=True, error_model="numpy", inline="always")
def _end(code, position, image, cell, i, j, rows, radius, length, a_coef, g_coef, mode, st, sr, w):
    """One bond end's diagonal block of the bound, D = P + t |Q|_L (end i,
    t = w_j / w_i clipped to [1e-8, 1e8]) or R + |Q|_R / t (end j), in
    closed form (engine.timestep's module docstring: the bond frame splits
    the 12 x 12 block into the axial pair, the torsion pair and two
    mirror-image shear-bending planes of 2 x 2 blocks). Returns (n (3,),
    axial, torsion, xx, xt, tt): D = [[axial n n^T + xx (I - n n^T),
    -xt [n]x], [xt [n]x, torsion n n^T + tt (I - n n^T)]]."""
    k = code >> 1
    row = rows[k]
    a, c = i[row], j[row]
    r0, r1, r2 = branch(position, image, cell, a, c, row)
    l = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    inverse = 1.0 / l
    n = (r0 * inverse, r1 * inverse, r2 * inverse)
    h = 0.5 * l
    if mode == 0:  # moduli (E, G): the stiffnesses of engine.timestep._chunk
        R = radius[row]
        A = np.pi * (R * R) / length[row]
        I2 = 0.25 * A * (R * R)
        k_a, k_s = a_coef[k] * A, g_coef[k] * A
        k_b, k_tor = a_coef[k] * I2, g_coef[k] * 2 * I2
    else:  # dashpot coefficients: axial and shear, no rotational part
        k_a, k_s, k_b, k_tor = a_coef[k], g_coef[k], 0.0, 0.0
    ti, tj, ri, rj = st[a], st[c], sr[a], sr[c]
    # the plane's coupling Q = diag(ti, ri) [[-k_s, k_s h], [-k_s h, k_s h^2 - k_b]]
    # diag(tj, rj); det Q = k_s k_b ti ri tj rj >= 0
    q00, q01 = -k_s * ti * tj, k_s * h * ti * rj
    q10, q11 = -k_s * h * ri * tj, (k_s * h * h - k_b) * ri * rj
    det = k_s * k_b * ti * ri * tj * rj
    tau = math.sqrt((q00 + q11) ** 2 + (q01 - q10) ** 2)  # sqrt(|Q|_F^2 + 2 det)
    bend = k_s * h * h + k_b
    if code & 1 == 0:
        t = min(max(w[c] / w[a], 1e-8), 1e8)
        axial = k_a * ti * ti + t * (k_a * ti * tj)
        torsion = k_tor * ri * ri + t * (k_tor * ri * rj)
        xx, xt, tt = k_s * ti * ti, k_s * h * ti * ri, bend * ri * ri
        if tau > 0.0:  # |Q|_L = (Q Q^T + det I) / tau
            f = t / tau
            xx += f * (q00 * q00 + q01 * q01 + det)
            xt += f * (q00 * q10 + q01 * q11)
            tt += f * (q10 * q10 + q11 * q11 + det)
    else:
        t = min(max(w[c] / w[a], 1e-8), 1e8)
        axial = k_a * tj * tj + (k_a * ti * tj) / t
        torsion = k_tor * rj * rj + (k_tor * ri * rj) / t
        xx, xt, tt = k_s * tj * tj, -k_s * h * tj * rj, bend * rj * rj
        if tau > 0.0:  # |Q|_R = (Q^T Q + det I) / tau
            f = 1.0 / (t * tau)
            xx += f * (q00 * q00 + q10 * q10 + det)
            xt += f * (q00 * q01 + q10 * q11)
            tt += f * (q01 * q01 + q11 * q11 + det)
    return n, axial, torsion, xx, xt, tt


@numba.njit(cache=True, error_model="numpy")
def _particle_block(p, offsets, entries, position, image, cell, i, j, rows, radius, length,
                    a_coef, g_coef, mode, st, sr, w, M):
    """M (6, 6) <- particle p's sum of its bond ends' blocks (:func:`_end`)."""
    x00 = x01 = x02 = x11 = x12 = x22 = 0.0  # the xx block
    t00 = t01 = t02 = t11 = t12 = t22 = 0.0  # the theta theta block
    v0 = v1 = v2 = 0.0  # the x theta block is -[v]x
    for e in range(offsets[p], offsets[p + 1]):
        n, axial, torsion, xx, xt, tt = _end(entries[e], position, image, cell, i, j, rows, radius,
                                             length, a_coef, g_coef, mode, st, sr, w)
        n0, n1, n2 = n
        da, dt = axial - xx, torsion - tt
        x00 += da * n0 * n0 + xx
        x01 += da * n0 * n1
        x02 += da * n0 * n2
        x11 += da * n1 * n1 + xx
        x12 += da * n1 * n2
        x22 += da * n2 * n2 + xx
        t00 += dt * n0 * n0 + tt
        t01 += dt * n0 * n1
        t02 += dt * n0 * n2
        t11 += dt * n1 * n1 + tt
        t12 += dt * n1 * n2
        t22 += dt * n2 * n2 + tt
        v0 += xt * n0
        v1 += xt * n1
        v2 += xt * n2
    M[0, 0], M[0, 1], M[0, 2], M[1, 1], M[1, 2], M[2, 2] = x00, x01, x02, x11, x12, x22
    M[3, 3], M[3, 4], M[3, 5], M[4, 4], M[4, 5], M[5, 5] = t00, t01, t02, t11, t12, t22
    M[0, 3], M[0, 4], M[0, 5] = 0.0, v2, -v1  # -[v]x
    M[1, 3], M[1, 4], M[1, 5] = -v2, 0.0, v0
    M[2, 3], M[2, 4], M[2, 5] = v1, -v0, 0.0
    for r in range(6):
        for c in range(r):
            M[r, c] = M[c, r]


@numba.njit(cache=True, error_model="numpy")
def _below(M, mu, L, d):
    """True when mu I - M is positive definite (lambda_max(M) < mu, to
    round-off): its L D L^T factorisation (no square roots) has D > 0. L
    (6, 6) <- the factors (L below its diagonal, unit diagonal implied; D on
    it); d (6,): scratch."""
    for c in range(6):
        for k in range(c):
            d[k] = L[c, k] * L[k, k]
        pivot = mu - M[c, c]
        for k in range(c):
            pivot -= L[c, k] * d[k]
        if not pivot > 0.0:
            return False
        L[c, c] = pivot
        inverse = 1.0 / pivot
        for r in range(c + 1, 6):
            x = -M[r, c]
            for k in range(c):
                x -= L[r, k] * d[k]
            L[r, c] = x * inverse
    return True


@numba.njit(cache=True, error_model="numpy")
def _times(M, x, y):
    """y <- M x, returns x . y."""
    dot = 0.0
    for r in range(6):
        y[r] = 0.0
        for c in range(6):
            y[r] += M[r, c] * x[c]
        dot += x[r] * y[r]
    return dot


@numba.njit(cache=True, error_model="numpy")
def _inverse_trace(L, x):
    """tr((L D L^T)^-1) = sum_(r, c) (L^-1)_rc^2 / D_r from :func:`_below`'s
    factors; x (6,): scratch."""
    total = 0.0
    for c in range(6):  # column c of the unit lower triangular L^-1
        x[c] = 1.0
        total += 1.0 / L[c, c]
        for r in range(c + 1, 6):
            y = 0.0
            for m in range(c, r):
                y -= L[r, m] * x[m] if m > c else L[r, m]
            x[r] = y
            total += y * y / L[r, r]
    return total


@numba.njit(cache=True, error_model="numpy")
def _solve(L, v):
    """v <- (L D L^T)^-1 v (:func:`_below`'s factors), normalised."""
    for r in range(6):
        x = v[r]
        for c in range(r):
            x -= L[r, c] * v[c]
        v[r] = x
    for r in range(6):
        v[r] /= L[r, r]
    norm = 0.0
    for r in range(5, -1, -1):
        x = v[r]
        for c in range(r + 1, 6):
            x -= L[c, r] * v[c]
        v[r] = x
        norm += x * x
    norm = math.sqrt(norm)
    for r in range(6):
        v[r] /= norm


@numba.njit(cache=True, error_model="numpy")
def _orthonormal(B):
    """Rows of B (3, 6) <- an orthonormal basis of their span (modified
    Gram-Schmidt, twice); False where they are (nearly) dependent."""
    for _ in range(2):
        for r in range(3):
            for k in range(r):
                d = 0.0
                for c in range(6):
                    d += B[r, c] * B[k, c]
                for c in range(6):
                    B[r, c] -= d * B[k, c]
            norm = 0.0
            for c in range(6):
                norm += B[r, c] * B[r, c]
            if not norm > 1e-24:
                return False
            norm = math.sqrt(norm)
            for c in range(6):
                B[r, c] /= norm
    return True


@numba.njit(cache=True, error_model="numpy")
def _top3(H, V):
    """The largest eigenvalue of the symmetric H (3, 3) (overwritten) by
    cyclic Jacobi rotations; V (3, 3) <- the eigenvectors (columns).
    Returns (value, its column)."""
    for r in range(3):
        for c in range(3):
            V[r, c] = 1.0 if r == c else 0.0
    for _ in range(30):
        off = H[0, 1] ** 2 + H[0, 2] ** 2 + H[1, 2] ** 2
        if not off > 1e-36 * (H[0, 0] ** 2 + H[1, 1] ** 2 + H[2, 2] ** 2):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if H[p, q] == 0.0:
                continue
            theta = (H[q, q] - H[p, p]) / (2.0 * H[p, q])
            t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                t = -t
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # H <- J^T H J, V <- V J
                hp, hq = H[k, p], H[k, q]
                H[k, p], H[k, q] = c * hp - s * hq, s * hp + c * hq
            for k in range(3):
                hp, hq = H[p, k], H[q, k]
                H[p, k], H[q, k] = c * hp - s * hq, s * hp + c * hq
            for k in range(3):
                vp, vq = V[k, p], V[k, q]
                V[k, p], V[k, q] = c * vp - s * vq, s * vp + c * vq
    top = 0
    for r in range(1, 3):
        if H[r, r] > H[top, top]:
            top = r
    return H[top, top], top


@numba.njit(cache=True, error_model="numpy")
def top_eigenvalue(M, v, L, work):
    """lambda_max of the symmetric positive semi-definite 6 x 6 ``M``
    [rad^2/s^2], warm-started from ``v`` (6,) (overwritten with the top
    eigenvector's estimate; a zero vector: start from M's largest column).

    Rayleigh-Ritz on span(v, M v) (restarted) gives rho <= lambda_max; an
    L D L^T factorisation of rho (1 + CERTIFY) I - M with D > 0 certifies
    lambda_max < rho (1 + CERTIFY). Where it fails: a cluster of close top
    eigenvalues (a near symmetry: a lattice's isotropic sums) gets
    Rayleigh-Ritz on three vectors (v and two fixed ones) twice multiplied
    by (mu I - M)^-1, mu just above lambda_max; then (v far from the top
    eigenvector: a mode crossing, a symmetry) Newton's method on
    det(mu I - M) from above, from an upper bound mu that such a
    factorisation proves (rho + 16^k max(|M v - rho v|, 1e-10 rho)), each
    step with an inverse iteration that raises rho, until the two meet;
    LAPACK's eigh where they do not. L (6, 6), work (12, 6): scratch.
    Returns (lambda_max, how: 0 certified at once, 3 after the cluster's
    Rayleigh-Ritz, 2 after Newton, 1 by eigh).
    """
    u, q = work[0], work[1]
    trace = 0.0
    for r in range(6):
        trace += M[r, r]
    if not trace > 0.0:  # M is positive semi-definite: zero
        return 0.0, 0
    norm = 0.0
    for r in range(6):
        norm += v[r] * v[r]
    if not norm > 0.0:
        big = 0
        for r in range(6):
            if M[r, r] > M[big, big]:
                big = r
        for r in range(6):
            v[r] = M[r, big]
            norm += v[r] * v[r]
    norm = math.sqrt(norm)
    for r in range(6):
        v[r] /= norm
    alpha = _times(M, v, u)
    rho, beta = alpha, 0.0
    for _ in range(LANCZOS):
        for r in range(6):
            q[r] = u[r] - alpha * v[r]
        d = 0.0
        for r in range(6):
            d += v[r] * q[r]
        beta = 0.0
        for r in range(6):
            q[r] -= d * v[r]
            beta += q[r] * q[r]
        beta = math.sqrt(beta)
        if not beta > 1e-15 * trace:
            break
        for r in range(6):
            q[r] /= beta
        alpha2 = _times(M, q, u)
        mean, half = 0.5 * (alpha + alpha2), 0.5 * (alpha - alpha2)
        root = math.sqrt(half * half + beta * beta)
        if half >= 0.0:
            c1, c2 = half + root, beta
        else:
            c1, c2 = beta, root - half
        size = math.sqrt(c1 * c1 + c2 * c2)
        for r in range(6):
            v[r] = (c1 * v[r] + c2 * q[r]) / size
        alpha = _times(M, v, u)
        rho = max(rho, alpha, mean + root)
        if beta < 1e-7 * trace:
            break
    if _below(M, rho * (1.0 + CERTIFY), L, work[2]):
        return rho, 0
    # a cluster of close eigenvalues at the top (a near symmetry): Rayleigh-Ritz
    # on three vectors twice shifted and inverted about a mu just above it
    mu = rho + max(4.0 * beta, CERTIFY * rho)
    for _ in range(4):
        if _below(M, mu, L, work[2]):
            B, H, V = work[3:6], work[6:9, :3], work[9:12, :3]
            for r in range(6):
                B[0, r], B[1, r], B[2, r] = v[r], NUDGE[r], NUDGE2[r]
            for _ in range(2):
                for k in range(3):
                    _solve(L, B[k])
                if not _orthonormal(B):
                    break
            else:
                for k in range(3):
                    _times(M, B[k], u)
                    for c in range(k, 3):
                        d = 0.0
                        for r in range(6):
                            d += B[c, r] * u[r]
                        H[k, c] = H[c, k] = d
                theta, top = _top3(H, V)
                for r in range(6):
                    v[r] = V[0, top] * B[0, r] + V[1, top] * B[1, r] + V[2, top] * B[2, r]
                alpha = _times(M, v, u)
                rho = max(rho, min(theta, alpha))
                if _below(M, rho * (1.0 + CERTIFY), L, work[2]):
                    return rho, 3
            break
        mu = rho + 16.0 * (mu - rho)
    # a generic nudge: a symmetry can keep v orthogonal to the top eigenvector
    for r in range(6):
        v[r] += 1e-6 * NUDGE[r]
    lower, upper = rho, np.inf
    step = max(beta, 1e-10 * rho)
    mu = rho + step
    for _ in range(NEWTON):
        if _below(M, mu, L, work[2]):
            upper = mu
            newton = mu - 1.0 / _inverse_trace(L, work[2])
            lower = max(lower, mu - 6.0 * (mu - newton))  # tr (mu I - M)^-1 <= 6 / (mu - lambda)
            _solve(L, v)
            previous, alpha = alpha, _times(M, v, u)
            lower = max(lower, alpha)
            if upper - lower <= CERTIFY * upper:
                return min(max(newton, lower), upper), 2
            # v has settled (a multiple top eigenvalue slows Newton to halving)
            if abs(alpha - previous) <= CERTIFY * alpha and _below(
                    M, lower * (1.0 + CERTIFY), L, work[2]):
                return lower, 2
            mu = max(newton, lower)
        else:  # lambda_max >= mu
            lower = max(lower, mu)
            if upper < np.inf and upper - lower <= CERTIFY * upper:
                return lower, 2
            step *= 16.0
            mu = 0.5 * (lower + upper) if upper < np.inf else lower + step
    values, vectors = np.linalg.eigh(M)
    for r in range(6):
        v[r] = vectors[r, 5]
    return values[5], 1


@numba.njit(cache=True, parallel=True, error_model="numpy")
def block_sweep(offsets, entries, position, image, cell, i, j, rows, radius, length, a_coef,
                g_coef, mode, st, sr, w, v, lam, w_new):
    """One pass of engine.timestep's block bound: per particle p, lam[p] =
    lambda_max(M_p) of the sum of its bond ends' blocks at the weights w
    (:func:`_end`, :func:`top_eigenvalue`), and w_new[p] = w[p] lam[p].
    Particle by particle (parallel, each independent of the thread count),
    nothing held per bond.

    offsets, entries: :func:`adjacency`; position (n, 3) [m]; image
    (nb_table, 3) int64 or (0, 3), cell (3, 3): :func:`branch`; i, j
    (nb_table,) int64; rows (nb,) int64 the live bonds' table rows; radius,
    length (nb_table,) [m]; a_coef, g_coef (nb,) float64: E, G [Pa]
    (mode 0) or the dashpot coefficients of the axial and shear directions
    [N s/m] (mode 1); st, sr (n,) [kg^-1/2, (kg m^2)^-1/2]; w (n,) the
    weights; v (n, 6) the warm-start vectors (updated); lam, w_new (n,)
    written. Returns how many particles needed LAPACK's eigh."""
    n = offsets.shape[0] - 1
    tasks = (n + TASK - 1) // TASK
    fallbacks = np.zeros(tasks, np.int64)
    for task in numba.prange(tasks):
        M, L, work = np.empty((6, 6)), np.empty((6, 6)), np.empty((12, 6))
        for p in range(task * TASK, min(n, (task + 1) * TASK)):
            _particle_block(p, offsets, entries, position, image, cell, i, j, rows, radius, length,
                            a_coef, g_coef, mode, st, sr, w, M)
            lam[p], how = top_eigenvalue(M, v[p], L, work)
            fallbacks[task] += how == 1
            w_new[p] = w[p] * lam[p]
    return fallbacks.sum()


@numba.njit(cache=True, error_model="numpy")
def particle_block(p, offsets, entries, position, image, cell, i, j, rows, radius, length,
                   a_coef, g_coef, mode, st, sr, w):
    """Particle p's M_p (6, 6) at the weights w (arguments as :func:`block_sweep`)."""
    M = np.empty((6, 6))
    _particle_block(p, offsets, entries, position, image, cell, i, j, rows, radius, length, a_coef,
                    g_coef, mode, st, sr, w, M)
    return M


@numba.njit(cache=True, error_model="numpy")
def largest_share(p, vec, offsets, entries, position, image, cell, i, j, rows, radius,
                  length, a_coef, g_coef, mode, st, sr, w):
    """The live bond whose end block D adds most to vec^T M_p vec (vec (6,)
    unit; the first in bond order among equals), arguments as
    :func:`block_sweep`."""
    best, bond = -np.inf, -1
    x, y = vec[:3], vec[3:]
    for e in range(offsets[p], offsets[p + 1]):
        n, axial, torsion, xx, xt, tt = _end(entries[e], position, image, cell, i, j, rows, radius,
                                             length, a_coef, g_coef, mode, st, sr, w)
        nx = n[0] * x[0] + n[1] * x[1] + n[2] * x[2]
        ny = n[0] * y[0] + n[1] * y[1] + n[2] * y[2]
        cross = (x[0] * (n[1] * y[2] - n[2] * y[1]) + x[1] * (n[2] * y[0] - n[0] * y[2])
                 + x[2] * (n[0] * y[1] - n[1] * y[0]))  # x . (n x y)
        xx2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        yy2 = y[0] * y[0] + y[1] * y[1] + y[2] * y[2]
        share = (axial * nx * nx + xx * (xx2 - nx * nx) + torsion * ny * ny
                 + tt * (yy2 - ny * ny) - 2.0 * xt * cross)
        k = entries[e] >> 1
        if share > best or (share == best and k < bond):
            best, bond = share, k
    return bond
