"""critical_timestep: an estimate of leapfrog's stable step for a bonded scene.

Method (SPEC.md "Time step", REFERENCE.md "Stability")
-----------------------------------------------------
Linearised about the current state, the intact bonds give the stiffness
matrix K = sum_b K_b of the integrated degrees of freedom q = (x_p, theta_p)
(per bond, u = x_j - x_i + [r_c]x (theta_i + theta_j) / 2 and
phi = theta_i - theta_j carry k_a |u_n|^2 + k_s |u_t|^2 + k_tor |phi_n|^2 +
k_b |phi_t|^2 over 2: axial, shear with the lever r_c / 2, torsion,
bending). Leapfrog is stable for dt < 2 / w_max, w_max^2 the largest
eigenvalue of A = M^-1/2 K M^-1/2 (M the masses and inertias; a fixed
translation or rotation removes its rows and columns).

*Estimate (never above the true limit).* Write each bond's mass-normalised
block as A_b = [[P, Q], [Q^T, R]] (P, R the 6 x 6 blocks of its two
particles, Q their coupling, Q = U S V^T). For any t > 0,
[[t U S U^T, -Q], [-Q^T, V S V^T / t]] is positive semi-definite, so
A_b <= diag(P + t |Q|_L, R + |Q|_R / t) in the Loewner order and A is below
the block-diagonal matrix of the per-particle 6 x 6 sums M_p of those
diagonal blocks: w_max^2 <= max_p lambda_max(M_p). This is a block
Gershgorin bound with matrix moduli: the per-particle summed translational
and rotational stiffness of every bond, with the shear-rotation lever
coupling and bending/torsion handled as 6 x 6 blocks rather than entry by
entry (plain Gershgorin on |entries| gave 0.74-0.79 of the true step on a
chain, a simple-cubic block and a random cube, 0.83-0.96 even with its
Perron-vector refinement; this bound 0.96-1.0). Every choice
t_b = w_j / w_i gives a valid bound; ``iterations`` refinements of the
particle weights (w_p <- w_p lambda_p / max lambda, levelling the
particles' bounds) keep the smallest bound seen. So the step
2 / sqrt(bound) is never above 2 / w_max, whatever the refinement does.

*Known unstable.* Every A_b is positive semi-definite, so
A >= A_b and w_max^2 >= lambda_max(A_b) for each bond: a dt above
min_b 2 / sqrt(lambda_max(A_b)) (the bond's own two-body modes, from its
12 x 12 block) is certainly unstable. That is what :meth:`Scene.run`
refuses.

*What the laws declare.* This module names no law class: each bond law
gives the instantaneous moduli (E, G) the stiffnesses are built from
(``law.moduli(bonds)``) and the viscous limits its update adds
(``law.timestep_limits(bonds)``: :class:`Relaxing` for an explicitly
updated relaxing state, :class:`Dashpot` for a dashpot on the half-step
velocity), over the live bonds' columns (:class:`LiveBonds`). The built-in
laws declare what follows; a user's law declares its own.

*Explicit relaxation* (Maxwell, Burgers with ``relaxation="explicit"``).
A mass on a relaxing spring (w0, tau) advanced by leapfrog and the
explicit update is stable only while (dt w0)^2 + 2 dt / tau < 4, i.e.
dt < 4 / (1 / tau + sqrt(1 / tau^2 + 4 w0^2)). Per bond, tau is the
smallest relaxation time among the bond's relaxing states that act on an
integrated degree of freedom: tau_n = eta / E for F_n when a bond end
translates freely, tau_t = eta / G for F_t when any end is free (it also
turns the spheres through the lever), and with ``relax_moments`` tau_n for
M_t when an end rotates freely. For the estimate w0 is the certified global
bound above (the fastest mode paired with the fastest relaxation: exact for
one bond, a pessimistic pairing otherwise, not a proof for coupled modes);
for the known-unstable bound w0^2 is the bond's axial pair value
k_a (1 / m_i + 1 / m_j) (exact for an isolated pair or a particle on a bond
to a clamp; more bonds only stiffen). Burgers uses 1 / r2, its fast
relaxation rate (normal direction), in place of tau: an estimate (checked
against runs of a particle on a bond to a clamp: 0.97-1.0 of the observed
blow-up step); for it only forward Euler's own dt r2 < 2 counts as known
unstable. A state acting on no integrated degree of freedom is
not checked: its own explicit update diverges for dt > 2 tau and the run
stops with NonFiniteError naming the bond. Exponential relaxation adds no
limit (REFERENCE.md: never tighter than the elastic one), nor does the
trapezoidal one (dt w0 < 2 for every tau: studies/stability.py).

*Kelvin-Voigt* (dashpot on the half-step velocity): a mass on a spring and
dashpot (w0, gamma = c / m) under leapfrog is stable while
(dt w0)^2 + 2 dt gamma < 4: the same formula with 1 / tau -> gamma, gamma
bounded like w0^2 from the dashpots' matrix (eta A / L_init on the midpoint
velocity); checked against runs of a particle on a bond to a clamp.

The linearisation is about the current positions without pre-stress: the
geometric stiffness of loaded bonds (of order |F| / |r_c|) is left out,
negligible at small strains. Not estimated: unbonded contacts
(HertzMindlin, LinearSpringDashpot: their stiffness depends on overlaps
that do not exist yet), local damping, external loads. A scene whose only
interactions are contacts has nothing to estimate from:
:func:`critical_timestep` raises ValueError (give dt).
"""

from __future__ import annotations

import math

import numpy as np

from viscobond.engine.table import TableError

#: bonds per chunk (12 x 12 blocks of ~1.2 kB each for the estimate; some
#: 100 B each for the streamed refusal check)
CHUNK = 65_536


class CriticalStep(float):
    """The estimated critical step [s], a float usable as ``dt``, with details.

    Attributes
    ----------
    branch : str
        What limits it: "translational", "rotational" (the elastic bound's
        limiting row) or "viscous" (explicit relaxation / dashpot).
    bond, particle : int
        The limiting bond (the largest contributor to the limiting row, or the
        bond of the viscous limit) and particle (-1 where not defined).
    elastic, viscous : float
        The elastic step 2 / sqrt(bound) and the viscous one (inf if none).
    unstable_above : float
        A step above this is certainly unstable (see the module docstring).
    unstable_bond, unstable_branch : int, str
        The bond and branch that give ``unstable_above``.
    w_max_bound : float
        The certified upper bound of w_max [rad/s].
    """

    def __new__(cls, value, **info):
        self = super().__new__(cls, value)
        self.__dict__.update(info)
        return self

    def describe(self) -> str:
        return (f"critical step {float(self):.6g} s ({self.branch} branch, bond {self.bond}, "
                f"particle {self.particle}); certainly unstable above "
                f"{self.unstable_above:.6g} s ({self.unstable_branch} branch, bond "
                f"{self.unstable_bond})")

    def __repr__(self):
        return f"CriticalStep({float(self)!r}, {self.branch}, bond {self.bond})"


class Relaxing:
    """A bond law's explicitly updated relaxing state, for the time-step
    estimate (returned by ``law.timestep_limits(bonds)``).

    Parameters
    ----------
    rate : ndarray (nb,)
        1 / tau [1/s] per live bond of the fastest relaxation acting on an
        integrated degree of freedom (0 where none acts).
    w2_known : ndarray (nb,) or float
        w0^2 [rad^2/s^2] of the mode the state relaxes, for the known-unstable
        bound: (dt w0)^2 + 2 dt rate < 4 is certainly violated above the
        step it gives; 0 where only the update's own dt rate < 2 is known.
    """

    def __init__(self, rate, w2_known=0.0):
        self.rate, self.w2_known = np.asarray(rate, dtype=float), w2_known


class Dashpot:
    """A bond law's dashpot on the half-step velocity (axial and shear, no
    rotational part), for the time-step estimate.

    Parameters
    ----------
    coefficient : ndarray (nb,)
        c [N s/m] per live bond.
    """

    def __init__(self, coefficient):
        self.coefficient = np.asarray(coefficient, dtype=float)


def _skews(v):
    s = np.zeros((len(v), 3, 3))
    s[:, 0, 1], s[:, 0, 2], s[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    s[:, 1, 0], s[:, 2, 0], s[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return s


def bond_blocks(rc, k_a, k_s, k_b, k_tor, scale):
    """Mass-normalised 12 x 12 stiffness blocks of bonds, dofs
    (x_i, theta_i, x_j, theta_j), ``scale`` (nb, 12) the 1 / sqrt(mass or
    inertia) of each dof (0 where fixed). Returns (nb, 12, 12)."""
    nb = len(rc)
    n = rc / np.linalg.norm(rc, axis=1)[:, None]
    along = n[:, :, None] * n[:, None, :]
    across = np.eye(3) - along
    D = np.zeros((nb, 6, 12))
    eye = np.eye(3)
    half = 0.5 * _skews(rc)
    D[:, :3, 0:3], D[:, :3, 6:9] = -eye, eye
    D[:, :3, 3:6] = D[:, :3, 9:12] = half
    D[:, 3:, 3:6], D[:, 3:, 9:12] = eye, -eye
    C = np.zeros((nb, 6, 6))
    C[:, :3, :3] = k_a[:, None, None] * along + k_s[:, None, None] * across
    C[:, 3:, 3:] = k_tor[:, None, None] * along + k_b[:, None, None] * across
    DS = D * scale[:, None, :]
    return np.matmul(DS.transpose(0, 2, 1), np.matmul(C, DS))


def _polar(blocks):
    """The matrix moduli |Q|_L = U S U^T, |Q|_R = V S V^T of each block's
    coupling Q = A_b[:6, 6:] = U S V^T."""
    U, sv, Vt = np.linalg.svd(blocks[:, :6, 6:])
    return (np.einsum("bik,bk,bjk->bij", U, sv, U), np.einsum("bki,bk,bkj->bij", Vt, sv, Vt))


def block_bound(blocks, i, j, n_particles, iterations):
    """Certified upper bound of lambda_max(sum_b A_b) from the 12 x 12 blocks.

    With A_b = [[P, Q], [Q^T, R]] and Q = U S V^T, for any t > 0
    [[t U S U^T, -Q], [-Q^T, V S V^T / t]] = X X^T >= 0
    (X = [sqrt(t) U S^1/2; -V S^1/2 / sqrt(t)]), so
    A_b <= diag(P + t |Q|_L, R + |Q|_R / t) and the whole matrix is below
    the block diagonal of the per-particle 6 x 6 sums M_p: lambda_max <=
    max_p lambda_max(M_p) (a block Gershgorin bound with matrix moduli,
    exact for a free pair and for the axial modes of a long chain). Any
    t_b = w_j / w_i is valid; the weights w are refined ``iterations``
    times (w_p <- w_p lambda_p / max lambda, levelling the particles) and
    the smallest bound seen is returned with its particle, that particle's
    top eigenvector (6,) and the index of the bond contributing most to it.
    """
    QL, QR = _polar(blocks)
    w = np.ones(n_particles)
    best = (np.inf, -1, None, None)
    for _ in range(iterations + 1):
        t = np.clip(w[j] / w[i], 1e-8, 1e8)[:, None, None]
        left, right = blocks[:, :6, :6] + t * QL, blocks[:, 6:, 6:] + QR / t
        M = np.zeros((n_particles, 6, 6))
        np.add.at(M, i, left)
        np.add.at(M, j, right)
        lam = np.linalg.eigvalsh(M)[:, -1]
        top = int(np.argmax(lam))
        if lam[top] < best[0]:
            best = (float(lam[top]), top, left, right)
        if not lam[top] > 0:
            break
        w = np.maximum(w * lam / lam[top], 1e-8)
    bound, top, left, right = best
    if not bound > 0:
        return 0.0, -1, None, -1
    Mtop = np.zeros((6, 6))
    Mtop += left[i == top].sum(axis=0) + right[j == top].sum(axis=0)
    vec = np.linalg.eigh(Mtop)[1][:, -1]
    share = np.where(i == top, np.einsum("k,bkl,l->b", vec, left, vec), 0.0) + \
        np.where(j == top, np.einsum("k,bkl,l->b", vec, right, vec), 0.0)
    return bound, top, vec, int(np.argmax(share))


def _viscous_step(w2, rate):
    """Largest dt with dt^2 w2 + 2 dt rate < 4 (rate = 1 / tau or gamma;
    inf where both are 0)."""
    w2, rate = np.broadcast_arrays(np.asarray(w2, float), np.asarray(rate, float))
    with np.errstate(divide="ignore"):
        return 4.0 / (rate + np.sqrt(rate**2 + 4.0 * w2))


def bond_laws(scene):
    """The laws of the scene's BondForce systems."""
    from viscobond.systems.bond_force import BondForce

    return [s.law for s in scene.pipeline if isinstance(s, BondForce)]


def critical_timestep(scene, law=None, iterations: int = 40) -> CriticalStep:
    """Estimate leapfrog's critical step [s] of a bonded scene.

    The estimate is never above the true stability limit of the linearised
    scene (see the module docstring: a certified Collatz-Wielandt /
    Gershgorin bound of w_max with power-iteration refinement, and the
    explicit relaxation's limit (dt w0)^2 + 2 dt / tau < 4). Only the
    intact bonds count; contacts, damping and loads are not estimated.

    Parameters
    ----------
    scene : Scene
    law : bond law, optional
        The law to assume; default: those of the pipeline's BondForce systems
        (a pipeline without one and no ``law`` has nothing to estimate).
    iterations : int
        Reweighting steps refining the bound (0: the unweighted block bound).

    Returns
    -------
    CriticalStep
        A float subclass; ``.branch``, ``.bond``, ``.particle`` name the limit
        and ``.unstable_above`` the step above which the scene is certainly
        unstable.

    Raises
    ------
    ValueError
        No intact bond acting through a bond law: nothing to estimate from.

    Examples
    --------
    A sphere on a bond to a clamped one, its rotation held: the limit is
    REFERENCE.md's 2 sqrt(m / k_a), exactly.

    >>> import numpy as np
    >>> from viscobond.components import Bonds, Particles
    >>> from viscobond.engine import Scene, default_pipeline
    >>> p = Particles()
    >>> p.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
    range(0, 2)
    >>> p.fixed_translation[0] = True
    >>> p.fixed_rotation[:] = True
    >>> b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    >>> scene = Scene(p, b)
    >>> scene.pipeline = default_pipeline(scene)
    >>> dt = critical_timestep(scene)
    >>> k_a = 1e8 * np.pi * b.radius[0] ** 2 / b.length_init[0]
    >>> round(dt / (2 * np.sqrt(p.mass[1] / k_a)), 12), dt.branch, dt.bond
    (1.0, 'translational', 0)
    """
    ns = _bonded(scene, law)
    bound, particle, vec, limiting = block_bound(ns.blocks, ns.i, ns.j, ns.n_particles,
                                                 int(iterations))
    if not bound > 0:
        raise ValueError("critical_timestep: nothing to estimate from: every bonded degree of "
                         "freedom is fixed (prescribed); give dt explicitly")
    rotational = float(np.sum(vec[3:] ** 2)) > 0.5
    elastic = 2.0 / math.sqrt(bound)
    unstable, unstable_bond, unstable_branch = unstable_step(scene, law)
    viscous, viscous_bond = _viscous(ns, bound, int(iterations))
    info = dict(elastic=elastic, viscous=viscous, unstable_above=unstable,
                unstable_bond=unstable_bond, unstable_branch=unstable_branch,
                w_max_bound=math.sqrt(bound))
    if viscous < elastic:
        return CriticalStep(viscous, branch="viscous", bond=viscous_bond,
                            particle=int(scene.tables["bonds"].i[viscous_bond]), **info)
    return CriticalStep(elastic, branch="rotational" if rotational else "translational",
                        bond=int(ns.live[limiting]), particle=int(particle), **info)


def unstable_step(scene, law=None):
    """(dt, bond, branch): a step above ``dt`` is certainly unstable (the
    cheap part of :func:`critical_timestep`, what Scene.run checks).

    Streamed over chunks of :data:`CHUNK` bonds in closed form
    (:func:`~systems.kernels.timestep.pair_modes`), so its memory does not
    grow with the bonds beyond one chunk's columns."""
    from viscobond.systems.kernels.timestep import pair_modes

    laws, bonds, p, live, st, sr = _setup(scene, law)
    best = (math.inf, -1, "translational")
    for s in range(0, len(live), CHUNK):
        ns = _chunk(laws, bonds, p, live[s:s + CHUNK], st, sr)
        w2, rotational = pair_modes(p.position, ns.i, ns.j, ns.k_a, ns.k_s, ns.k_b, ns.k_tor,
                                    st, sr)
        b = int(np.argmax(w2))
        if w2[b] > 0 and 2.0 / math.sqrt(w2[b]) < best[0]:
            best = (2.0 / math.sqrt(w2[b]), int(ns.live[b]),
                    "rotational" if rotational[b] else "translational")
        known = [known for _, known in _rates(ns, None, 0)]
        if known:
            known = np.min(known, axis=0)
            b = int(np.argmin(known))
            if known[b] < best[0]:
                best = (float(known[b]), int(ns.live[b]), "viscous")
    if best[1] < 0:
        raise ValueError("critical_timestep: nothing to estimate from: every bonded degree of "
                         "freedom is fixed (prescribed); give dt explicitly")
    return best


class LiveBonds:
    """What a law's :meth:`~systems.bond_laws.base.BondLaw.moduli` and
    ``timestep_limits`` see: the intact bonds' columns by name
    (``bonds.young`` ... restricted to the live rows ``live``; lazy columns
    never set read as their defaults), their areas ``A`` [m^2] and initial
    lengths ``L`` [m], and per bond whether an end translates freely
    (``trans_free``), rotates freely (``rot_free``) and the axial pair value
    ``w2_axial`` = k_a (1 / m_i + 1 / m_j) [rad^2/s^2]."""

    def __init__(self, bonds, live):
        self._bonds, self.live = bonds, live
        self.i, self.j = bonds.i[live], bonds.j[live]
        self.L = bonds.length_init[live]

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._bonds.peek(name)[self.live]
        except TableError as err:
            raise AttributeError(f"critical_timestep: {err}") from None


def _setup(scene, law):
    """(laws, bonds, particles, live bond rows, per-particle 1 / sqrt(mass)
    and 1 / sqrt(inertia), 0 where fixed), or ValueError: nothing to
    estimate from."""
    laws = bond_laws(scene) if law is None else [law]
    bonds = scene.tables.get("bonds")
    p = scene.tables.get("particles")
    live = np.flatnonzero(bonds.intact) if bonds is not None and len(bonds) else np.zeros(0, int)
    if not laws or p is None or live.size == 0:
        raise ValueError("critical_timestep: nothing to estimate from: the scene has no intact "
                         "bonds acting through a BondForce law (contacts are not estimated); "
                         "give dt explicitly")
    for law_ in laws:
        if not callable(getattr(law_, "moduli", None)):
            raise ValueError(f"critical_timestep: the bond law {law_!r} declares no moduli() "
                             f"(see systems.bond_laws.base.BondLaw)")
    st = np.where(p.fixed_translation, 0.0, 1.0 / np.sqrt(p.mass))
    sr = np.where(p.fixed_rotation, 0.0, 1.0 / np.sqrt(p.inertia))
    return laws, bonds, p, live, st, sr


def _chunk(laws, bonds, p, live, st, sr):
    """The :class:`LiveBonds` of the rows ``live`` with their stiffnesses
    (k_a, k_s, k_b, k_tor from the laws' moduli), free ends and axial pair
    w0^2."""
    ns = LiveBonds(bonds, live)
    ns.laws, ns.n_particles, ns.st = laws, len(p), st
    i, j = ns.i, ns.j
    R = ns.radius
    ns.A = np.pi * R**2
    I2 = 0.25 * ns.A * R**2
    moduli = [law_.moduli(ns) for law_ in laws]
    E = np.max([m[0] for m in moduli], axis=0)  # several laws on one table: the stiffest
    G = np.max([m[1] for m in moduli], axis=0)
    ns.k_a, ns.k_s = E * ns.A / ns.L, G * ns.A / ns.L
    ns.k_b, ns.k_tor = E * I2 / ns.L, G * 2 * I2 / ns.L
    ns.trans_free = ~p.fixed_translation[i] | ~p.fixed_translation[j]
    ns.rot_free = ~p.fixed_rotation[i] | ~p.fixed_rotation[j]
    ns.w2_axial = ns.k_a * (st[i] ** 2 + st[j] ** 2)
    return ns


def _bonded(scene, law):
    """The intact bonds' data, scales and mass-normalised 12 x 12 blocks."""
    laws, bonds, p, live, st, sr = _setup(scene, law)
    ns = _chunk(laws, bonds, p, live, st, sr)
    i, j = ns.i, ns.j
    per_particle = np.concatenate([np.repeat(st[:, None], 3, 1), np.repeat(sr[:, None], 3, 1)], 1)
    dof = np.concatenate([6 * i[:, None] + np.arange(6), 6 * j[:, None] + np.arange(6)], 1)
    ns.scale = per_particle.reshape(-1)[dof]
    ns.rc = p.position[j] - p.position[i]
    ns.blocks = np.empty((len(live), 12, 12))
    for s in range(0, len(live), CHUNK):
        c = slice(s, s + CHUNK)
        ns.blocks[c] = bond_blocks(ns.rc[c], ns.k_a[c], ns.k_s[c], ns.k_b[c], ns.k_tor[c],
                                   ns.scale[c])
    return ns


def _rates(ns, bound, iterations):
    """Per viscous limit the laws declare (``law.timestep_limits(ns)``:
    :class:`Relaxing` or :class:`Dashpot`): (rate per bond for the estimate
    (None unless ``bound`` is given), known-unstable step per bond)."""
    i, j, st = ns.i, ns.j, ns.st
    out = []
    for law in ns.laws:
        for limit in law.timestep_limits(ns):
            if isinstance(limit, Relaxing):
                out.append((limit.rate, _viscous_step(limit.w2_known, limit.rate)))
            elif isinstance(limit, Dashpot):
                c = limit.coefficient
                gamma = None
                if bound is not None:
                    zero = np.zeros_like(c)
                    dblocks = bond_blocks(ns.rc, c, c, zero, zero, ns.scale)
                    gamma = np.full(len(c), block_bound(dblocks, i, j, ns.n_particles,
                                                        iterations)[0])
                out.append((gamma, _viscous_step(ns.w2_axial, c * (st[i] ** 2 + st[j] ** 2))))
            else:
                raise TypeError(f"critical_timestep: {law!r}.timestep_limits gave {limit!r}, "
                                f"not a Relaxing or a Dashpot")
    return out


def _viscous(ns, bound, iterations):
    """The estimate's viscous step and its bond (inf, -1 if none)."""
    rates = [rate for rate, _ in _rates(ns, bound, iterations)]
    if not rates:
        return math.inf, -1
    rate = np.max(rates, axis=0)
    steps = _viscous_step(bound, rate)
    b = int(np.argmin(steps))
    if rate[b] > 0 and steps[b] < 2.0 / math.sqrt(bound):
        return float(steps[b]), int(ns.live[b])
    return math.inf, -1
