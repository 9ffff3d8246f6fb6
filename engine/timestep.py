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

*Streamed.* Nothing is held per bond but its row, its moduli (and the
laws' viscous rates) and its place in the particles' lists of bond ends,
some 40 B: each sweep (one per refinement, plus the
first) goes particle by particle in compiled code
(systems.kernels.timestep.block_sweep), building each bond end's block in
closed form in the bond frame, where the 12 x 12 block splits into the
axial pair, the torsion pair and two mirror-image shear-bending planes of
2 x 2 blocks (|Q|_L, |Q|_R of a plane's 2 x 2 coupling as
(Q Q^T + det Q I) / sqrt(|Q|_F^2 + 2 det Q), det Q >= 0), and each
lambda_max(M_p) by a warm-started Rayleigh-Ritz certified by an L D L^T
factorisation (Newton from above on det(mu I - M_p), then LAPACK, where
that fails): the dense 12 x 12 blocks, SVDs and eigvalsh to round-off.
A sweep costs some 0.3 to 1 us of one core per bond (more where near
symmetries cluster the top eigenvalues of M_p: a lattice), so the default
refinement (:data:`ITERATIONS`) is cut where the live bonds times the
sweeps would pass :data:`SWEEP_BONDS`: in full up to 48,000 bonds, none
from 1e6 (a 70^3 block, whose bound 40 refinements leave as it is, to
4e-16: its top particle is deep inside).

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

#: the default reweighting steps of the block bound
ITERATIONS = 40
#: the most live bonds x sweeps (one more than the reweightings) the default
#: spends (a sweep costs some 0.3 to 1 us of one core per bond)
SWEEP_BONDS = 2_000_000
#: bonds per chunk of the laws' declarations (moduli, viscous limits) and of
#: the refusal check (some 100 B each)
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


#: (image, cell matrix) of a scene without a periodic cell: no bond has an image
NO_IMAGES = (np.zeros((0, 3), dtype=np.int64), np.zeros((3, 3)))


def _images(scene, bonds):
    """(the bonds' images (nb, 3), the cell matrix H) of a scene with a
    periodic cell (:class:`components.cell.Cell`: a bond's branch vector is
    x_j + H k - x_i), else :data:`NO_IMAGES`."""
    cell = scene.tables.get("cell")
    if cell is None:
        return NO_IMAGES
    return np.ascontiguousarray(bonds.peek("image"), dtype=np.int64), cell.matrix[0]


def _geometry(bonds, p, live, images):
    """The arguments the streamed kernels share (systems.kernels.timestep:
    :func:`~systems.kernels.timestep.adjacency` of the live bonds, then
    positions, the images and the cell (:func:`_images`), the bond table's
    ends, rows, radii and lengths); the per-particle lists of bond ends are
    the only per-bond array built."""
    from viscobond.systems.kernels.timestep import adjacency

    entries = np.empty(2 * len(live), np.int32 if 2 * len(live) < 2**31 else np.int64)
    offsets = adjacency(bonds.i, bonds.j, live, len(p), entries)
    return (offsets, entries, p.position, *images, bonds.i, bonds.j, live, bonds.radius,
            bonds.length_init)


def block_bound(geometry, a_coef, g_coef, mode, st, sr, iterations):
    """Certified upper bound of lambda_max(sum_b A_b), streamed particle by
    particle (:func:`~systems.kernels.timestep.block_sweep`).

    With A_b = [[P, Q], [Q^T, R]] and Q = U S V^T, for any t > 0
    [[t U S U^T, -Q], [-Q^T, V S V^T / t]] = X X^T >= 0
    (X = [sqrt(t) U S^1/2; -V S^1/2 / sqrt(t)]), so
    A_b <= diag(P + t |Q|_L, R + |Q|_R / t) and the whole matrix is below
    the block diagonal of the per-particle 6 x 6 sums M_p: lambda_max <=
    max_p lambda_max(M_p) (a block Gershgorin bound with matrix moduli,
    exact for a free pair and for the axial modes of a long chain). Any
    t_b = w_j / w_i is valid; the weights w are refined ``iterations``
    times (w_p <- w_p lambda_p / max lambda, levelling the particles) and
    the smallest bound seen is returned with its particle and the weights
    that gave it (None where the bound is 0). ``a_coef``, ``g_coef``
    (live bonds,): E and G (``mode`` 0) or dashpot coefficients (1);
    ``geometry``: :func:`_geometry`. Streamed (the module docstring): per
    particle its weight, the weights it gets and its warm-start vector
    (6,), nothing per bond.
    """
    from viscobond.systems.kernels.timestep import block_sweep

    n = len(st)
    w, w_new, lam, v = np.ones(n), np.empty(n), np.empty(n), np.zeros((n, 6))
    best, top, best_w = math.inf, -1, None
    for _ in range(iterations + 1):
        block_sweep(*geometry, a_coef, g_coef, mode, st, sr, w, v, lam, w_new)
        k = int(np.argmax(lam))
        if lam[k] < best:
            best, top, best_w = float(lam[k]), k, w.copy()
        if not lam[k] > 0:
            break
        np.divide(w_new, lam[k], out=w)
        np.maximum(w, 1e-8, out=w)
    if not best > 0:
        return 0.0, -1, None
    return best, top, best_w


def _limiting(geometry, a_coef, g_coef, st, sr, particle, w):
    """The top eigenvector (6,) of the limiting particle's M_p and the live
    bond that adds most to it."""
    from viscobond.systems.kernels.timestep import largest_share, particle_block

    M = particle_block(particle, *geometry, a_coef, g_coef, 0, st, sr, w)
    vec = np.ascontiguousarray(np.linalg.eigh(M)[1][:, -1])
    return vec, int(largest_share(particle, vec, *geometry, a_coef, g_coef, 0, st, sr, w))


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


def critical_timestep(scene, law=None, iterations: int | None = None) -> CriticalStep:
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
    iterations : int, optional
        Reweighting steps refining the bound (0: the unweighted block bound).
        Default: :data:`ITERATIONS`, fewer where the live bonds times the
        sweeps (one more) would pass :data:`SWEEP_BONDS`.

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
    laws, bonds, p, live, st, sr = _setup(scene, law)
    if iterations is None:
        iterations = min(ITERATIONS, max(0, SWEEP_BONDS // len(live) - 1))
    images = _images(scene, bonds)
    moduli, viscous_limits, unstable = _declared(laws, bonds, p, live, st, sr, images)
    geometry = _geometry(bonds, p, live, images)
    bound, particle, w = block_bound(geometry, *moduli, 0, st, sr, int(iterations))
    if not bound > 0:
        raise ValueError("critical_timestep: nothing to estimate from: every bonded degree of "
                         "freedom is fixed (prescribed); give dt explicitly")
    vec, limiting = _limiting(geometry, *moduli, st, sr, particle, w)
    rotational = float(np.sum(vec[3:] ** 2)) > 0.5
    elastic = 2.0 / math.sqrt(bound)
    unstable, unstable_bond, unstable_branch = _checked(unstable)
    viscous, viscous_bond = _viscous(viscous_limits, geometry, st, sr, live, bound,
                                     int(iterations))
    info = dict(elastic=elastic, viscous=viscous, unstable_above=unstable,
                unstable_bond=unstable_bond, unstable_branch=unstable_branch,
                w_max_bound=math.sqrt(bound))
    if viscous < elastic:
        return CriticalStep(viscous, branch="viscous", bond=viscous_bond,
                            particle=int(bonds.i[viscous_bond]), **info)
    return CriticalStep(elastic, branch="rotational" if rotational else "translational",
                        bond=int(live[limiting]), particle=int(particle), **info)


def unstable_step(scene, law=None):
    """(dt, bond, branch): a step above ``dt`` is certainly unstable (the
    cheap part of :func:`critical_timestep`, what Scene.run checks).

    Streamed over chunks of :data:`CHUNK` bonds in closed form
    (:func:`~systems.kernels.timestep.pair_modes`), so its memory does not
    grow with the bonds beyond one chunk's columns."""
    laws, bonds, p, live, st, sr = _setup(scene, law)
    images = _images(scene, bonds)
    best = (math.inf, -1, "translational")
    for s in range(0, len(live), CHUNK):
        ns = _chunk(laws, bonds, p, live[s:s + CHUNK], st, sr, images)
        best = _unstable(ns, p, st, sr, _limits(ns), best)
    return _checked(best)


def _unstable(ns, p, st, sr, limits, best):
    """``best`` (dt, bond, branch) of :func:`unstable_step` updated with the
    chunk ``ns`` and its :func:`_limits`."""
    from viscobond.systems.kernels.timestep import pair_modes

    w2, rotational = pair_modes(p.position, ns.image, ns.cell, ns.i, ns.j, ns.k_a, ns.k_s,
                                ns.k_b, ns.k_tor, st, sr)
    b = int(np.argmax(w2))
    if w2[b] > 0 and 2.0 / math.sqrt(w2[b]) < best[0]:
        best = (2.0 / math.sqrt(w2[b]), int(ns.live[b]),
                "rotational" if rotational[b] else "translational")
    known = [known for _, _, known in limits]
    if known:
        known = np.min(known, axis=0)
        b = int(np.argmin(known))
        if known[b] < best[0]:
            best = (float(known[b]), int(ns.live[b]), "viscous")
    return best


def _checked(best):
    """``best`` of :func:`unstable_step`, or ValueError where no bond gave one."""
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


def _chunk(laws, bonds, p, live, st, sr, images=NO_IMAGES):
    """The :class:`LiveBonds` of the rows ``live`` with their stiffnesses
    (k_a, k_s, k_b, k_tor from the laws' moduli), free ends, axial pair
    w0^2, and their images and the cell matrix (``image``, ``cell``:
    :func:`_images`)."""
    ns = LiveBonds(bonds, live)
    ns.laws, ns.n_particles, ns.st = laws, len(p), st
    ns.image, ns.cell = (images[0][live] if len(images[0]) else images[0]), images[1]
    i, j = ns.i, ns.j
    R = ns.radius
    ns.A = np.pi * R**2
    I2 = 0.25 * ns.A * R**2
    moduli = [law_.moduli(ns) for law_ in laws]
    E = np.max([m[0] for m in moduli], axis=0)  # several laws on one table: the stiffest
    G = np.max([m[1] for m in moduli], axis=0)
    ns.E, ns.G = E, G
    ns.k_a, ns.k_s = E * ns.A / ns.L, G * ns.A / ns.L
    ns.k_b, ns.k_tor = E * I2 / ns.L, G * 2 * I2 / ns.L
    ns.trans_free = ~p.fixed_translation[i] | ~p.fixed_translation[j]
    ns.rot_free = ~p.fixed_rotation[i] | ~p.fixed_rotation[j]
    ns.w2_axial = ns.k_a * (st[i] ** 2 + st[j] ** 2)
    return ns


def _declared(laws, bonds, p, live, st, sr, images=NO_IMAGES):
    """What the laws declare over the live bonds, chunk by chunk: ((E, G)
    (live bonds,) [Pa], the stiffest where several laws share the table),
    (the largest Relaxing rate (live bonds,) [1/s] or None, the Dashpot
    coefficients [N s/m], one (live bonds,) array per dashpot), and on the
    way :func:`unstable_step`'s (dt, bond, branch)."""
    E, G = np.empty(len(live)), np.empty(len(live))
    rate, dashpots = None, None
    unstable = (math.inf, -1, "translational")
    for s in range(0, len(live), CHUNK):
        c = slice(s, s + CHUNK)
        ns = _chunk(laws, bonds, p, live[c], st, sr, images)
        E[c], G[c] = ns.E, ns.G
        limits = _limits(ns)
        unstable = _unstable(ns, p, st, sr, limits, unstable)
        rates = [values for kind, values, _ in limits if kind is Relaxing]
        coefficients = [values for kind, values, _ in limits if kind is Dashpot]
        if dashpots is None:
            rate = np.empty(len(live)) if rates else None
            dashpots = [np.empty(len(live)) for _ in coefficients]
        if len(coefficients) != len(dashpots) or (rate is None) != (not rates):
            raise TypeError("critical_timestep: the laws' timestep_limits changed from one "
                            "chunk of bonds to the next")
        if rates:
            rate[c] = np.max([np.broadcast_to(r, (len(ns.live),)) for r in rates], axis=0)
        for d, values in zip(dashpots, coefficients):
            d[c] = values
    return (E, G), (rate, dashpots), unstable


def _limits(ns):
    """Per viscous limit the laws declare over the chunk ``ns``
    (``law.timestep_limits(ns)``): (Relaxing or Dashpot, its rate [1/s] or
    coefficient [N s/m] per bond, the known-unstable step per bond [s])."""
    i, j, st = ns.i, ns.j, ns.st
    out = []
    for law in ns.laws:
        for limit in law.timestep_limits(ns):
            if isinstance(limit, Relaxing):
                out.append((Relaxing, limit.rate, _viscous_step(limit.w2_known, limit.rate)))
            elif isinstance(limit, Dashpot):
                c = limit.coefficient
                out.append((Dashpot, c, _viscous_step(ns.w2_axial,
                                                      c * (st[i] ** 2 + st[j] ** 2))))
            else:
                raise TypeError(f"critical_timestep: {law!r}.timestep_limits gave {limit!r}, "
                                f"not a Relaxing or a Dashpot")
    return out


def _viscous(limits, geometry, st, sr, live, bound, iterations):
    """The estimate's viscous step and its bond (inf, -1 if none): per bond
    the fastest of the Relaxing rates and the dashpots' gamma (each the
    certified block bound of its dashpot matrix, one value for all bonds),
    paired with the elastic ``bound``."""
    rate, dashpots = limits
    if rate is None and not dashpots:
        return math.inf, -1
    gamma = max((block_bound(geometry, c, c, 1, st, sr, iterations)[0] for c in dashpots),
                default=0.0)
    best, bond, best_rate = math.inf, -1, 0.0
    for s in range(0, len(live), CHUNK):
        c = slice(s, s + CHUNK)
        r = np.full(len(live[c]), gamma) if rate is None else (
            np.maximum(rate[c], gamma) if dashpots else rate[c])
        steps = _viscous_step(bound, r)
        b = int(np.argmin(steps))
        if steps[b] < best:
            best, bond, best_rate = float(steps[b]), s + b, float(r[b])
    if best_rate > 0 and best < 2.0 / math.sqrt(bound):
        return best, int(live[bond])
    return math.inf, -1
