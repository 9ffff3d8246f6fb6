"""The Burgers solid bond: a Maxwell arm in series with a Kelvin-Voigt arm."""

from __future__ import annotations

import numpy as np

from viscobond.engine.pipeline import flag
from viscobond.systems.bond_laws.base import (KINEMATICS, MATERIAL, STATE, BondKernel, BondLaw,
                                              explicit_relaxation, relaxation_mode)
from viscobond.systems.kernels.bond_laws.burgers import (burgers, burgers_coefficients,
                                                         burgers_moment_coefficients,
                                                         burgers_moment_state, burgers_state)

#: The Kelvin arm's deformations (the state beyond STATE), and its rotations
#: with ``relax_moments``.
KELVIN = ("bonds.kelvin_normal", "bonds.kelvin_tangential")
KELVIN_MOMENTS = ("bonds.kelvin_twist", "bonds.kelvin_bend")
#: the coefficients' columns
_MATERIAL = ("radius", "young", "poisson", "viscosity", "kelvin_young", "kelvin_viscosity",
             "length_init")
#: the per-bond updates: elastic moments, and moments relaxing (relax_moments)
KERNEL = BondKernel(burgers_coefficients, burgers_state, _MATERIAL, (True, False) * 3)
MOMENT_KERNEL = BondKernel(burgers_moment_coefficients, burgers_moment_state, _MATERIAL,
                           (True, False) * 4)
#: (0, 3) stand-ins for the Kelvin rotations the kernel does not read
_NO_ROTATION = np.zeros((0, 3))


class Burgers(BondLaw):
    """The Burgers (four-parameter) solid bond: the Maxwell bond of
    :class:`~systems.bond_laws.Maxwell` in series with a Kelvin-Voigt element.

    Parameters (bond columns): the Maxwell arm's E, eta (``young``,
    ``viscosity``), the Kelvin arm's E_K, eta_K (``kelvin_young``,
    ``kelvin_viscosity``), one Poisson ratio nu for both. Per direction,
    normal (moduli k = E, k_K = E_K) and tangential (k = G = E / (2 (1 + nu)),
    k_K = G_K = E_K / (2 (1 + nu))), the bond's springs and dashpots are
    (A, L_init of SPEC.md)::

        K_M = k A / L_init,  K_K = k_K A / L_init,
        C_M = eta A / L_init,  C_K = eta_K A / L_init

    The same force F passes both arms and the deformation rate v = dd / dt
    of the step (SPEC.md's increments) splits between them; the Kelvin arm's
    deformation x_K (``kelvin_normal``, ``kelvin_tangential``, metres) is
    state::

        d x_K / dt = (F - K_K x_K) / C_K
        d F / dt   = K_M (v - d x_K / dt) - (K_M / C_M) F

    F and x_K are vectors (along n, or in the tangent plane), turned with the
    bond frame T and re-projected before the update, like Maxwell's F. So
    tau_n = eta / E, tau_t = eta / G as for Maxwell, and the Kelvin arm
    retards with eta_K / E_K (normal) and eta_K / G_K (tangential).

    Moments. By default Maxwell's (elastic, incremental: M_n <- T M_n -
    k_t J / L_init dphi_n, M_t <- T M_t - k_n I / L_init dphi_t).
    ``relax_moments=True``: each moment is carried by its own Burgers
    element, the bending moment M_t by the normal direction's moduli and
    viscosities (E, eta, E_K, eta_K) on the second moment I, the torsional
    moment M_n by the tangential ones (G, eta, G_K, eta_K) on J = 2 I::

        bending:  K_M = E I / L_init,  K_K = E_K I / L_init,
                  C_M = eta I / L_init,  C_K = eta_K I / L_init
        torsion:  K_M = G J / L_init,  K_K = G_K J / L_init,
                  C_M = eta J / L_init,  C_K = eta_K J / L_init

    with the Kelvin arm's rotation theta_K (``kelvin_bend``,
    ``kelvin_twist``, radians, vectors off n and along n, turned with T like
    x_K) as state, and the element's moment m = -M (the moment on particle i
    restores, as Maxwell's does) driven by the relative rotation rate
    w = dphi / dt of the step::

        d theta_K / dt = (m - K_K theta_K) / C_K
        d m / dt       = K_M (w - d theta_K / dt) - (K_M / C_M) m

    The rates K_M / C_M, K_K / C_K, K_M / C_K are those of F_n (bending) and
    F_t (torsion): the same step matrices, so the moments relax and creep
    with the same times as the forces (Maxwell's ``relax_moments``: M_t with
    tau_n, M_n with tau_t, and the Kelvin arm's retardations likewise). The
    creep of a bond under a constant bending moment M_0 is
    phi(t) = M_0 (1 / K_M + t / C_M + (1 - e^{-t K_K / C_K}) / K_K), the
    relaxation of a held bend the two exponentials below with these
    constants.

    Closed forms (from rest, per direction; Findley, Lai and Onaran 1976,
    ch. 5, with E1 = K_M, eta1 = C_M, E2 = K_K, eta2 = C_K)::

        creep under F = P:  x(t) = P / K_M + P t / C_M
                                   + P / K_K (1 - exp(-t K_K / C_K))
        relaxation, x = x0 held:  F(t) = x0 [(q1 - q2 r1) e^{-r1 t}
                                             - (q1 - q2 r2) e^{-r2 t}] / D
        p1 = C_M / K_M + C_M / K_K + C_K / K_K,  p2 = C_M C_K / (K_M K_K),
        q1 = C_M,  q2 = C_M C_K / K_K,  D = sqrt(p1^2 - 4 p2),
        r1,2 = (p1 -+ D) / (2 p2)   (real: the two relaxation rates)

    ``relaxation="explicit"`` (default): forward Euler of the ODE, first
    order; with a rigid Kelvin arm it is Maxwell's explicit update. Stable
    only while dt r2 < 2 (r2 the fast rate, larger than each of E / eta,
    E_K / eta_K, E / eta_K), and tighter still with inertia.
    ``"exponential"``: the exact solution for v constant over the step,
    y <- e^{A dt} y + int_0^dt e^{As} ds b v with y = (F, x_K), stable for
    any dt, from a 2 x 2 closed form (Newton divided-difference form;
    divided differences of exp as in McCurdy, Ng and Parlett, Math. Comp. 43,
    1984) accurate to round-off entry by entry, also for near-equal rates,
    dt -> 0 and the limits below; the kernel's docstring has the formulas.

    Limits. ``kelvin_young = inf`` or ``kelvin_viscosity = inf``: the Kelvin
    arm is rigid (an infinitely stiff spring, or a spring locked by a rigid
    dashpot), x_K (and theta_K) is carried unchanged and F and M follow
    :class:`Maxwell` with the same ``relax_moments`` to the bit in both
    modes. ``viscosity = inf``: the
    standard linear solid (spring K_M in series with the Kelvin arm). All of
    them inf: Maxwell's elastic limit. Nearly rigid Kelvin arms (E_K or
    eta_K large but finite) approach Maxwell continuously through the
    general formula (forward Euler needs dt E_K / eta_K < 2, though).

    Source: the Burgers model (Burgers 1935; Findley, Lai and Onaran, Creep
    and Relaxation of Nonlinear Viscoelastic Materials, 1976, ch. 5) on the
    bond of SPEC.md (its kinematics, T, loads and conventions: F on
    particle i, resisting the relative motion). No public DEM code has it
    for bonds; this is the reference implementation.

    >>> Burgers(relaxation="exponential")
    Burgers(relaxation='exponential', relax_moments=False)
    >>> Burgers(relax_moments=True).state[-2:]
    ('bonds.kelvin_twist', 'bonds.kelvin_bend')
    """

    reads = (*MATERIAL, "bonds.viscosity", "bonds.kelvin_young", "bonds.kelvin_viscosity",
             *KINEMATICS)
    state = (*STATE, *KELVIN)
    options = ("relaxation", "relax_moments")
    #: the default (also for a Burgers pickled before the option existed)
    relax_moments = False

    def __init__(self, relaxation: str = "explicit", relax_moments: bool = False):
        self._mode = relaxation_mode("Burgers", relaxation)
        self.relaxation = relaxation
        self.relax_moments = flag("Burgers.relax_moments", relax_moments)
        if self.relax_moments:  # else the Kelvin rotations take no memory
            self.state = (*STATE, *KELVIN, *KELVIN_MOMENTS)

    def timestep_limits(self, bonds):
        """Explicit relaxation: the fast rate r2 of the element (normal: E,
        eta, E_K, eta_K; tangential: the shear moduli), an estimate; only
        forward Euler's own dt r2 < 2 is known to be unstable. With
        ``relax_moments`` the bending moment relaxes at the normal rate where
        an end rotates freely (the torsional moment's tangential rate counts
        already: where any end is free)."""
        if self.relaxation != "explicit":
            return ()
        E, G = self.moduli(bonds)
        shear = 1 / (2 * (1 + bonds.poisson))
        rn = fast_rate(E, bonds.viscosity, bonds.kelvin_young, bonds.kelvin_viscosity)
        rt = fast_rate(G, bonds.viscosity, bonds.kelvin_young * shear, bonds.kelvin_viscosity)
        return (explicit_relaxation(bonds, rn, rt, self.relax_moments, known=False),)

    @property
    def kernel(self):
        return MOMENT_KERNEL if self.relax_moments else KERNEL

    def kernel_options(self):
        return (self._mode,)

    def update(self, view) -> int:
        """The hand-written unfused kernel (the reference the fused pass is checked against)."""
        b = view.bonds
        if self.relax_moments:
            twist, bend = b.kelvin_twist, b.kelvin_bend
        else:
            twist = bend = _NO_ROTATION
        return burgers(b.radius, b.young, b.poisson, b.viscosity, b.kelvin_young,
                       b.kelvin_viscosity, b.length_init, b.intact, b.normal, b.frame_rotation,
                       b.increment_normal, b.increment_tangential, b.increment_twist,
                       b.increment_bend, b.force_normal, b.force_tangential, b.moment_normal,
                       b.moment_tangential, b.kelvin_normal, b.kelvin_tangential, twist, bend,
                       view.last_dt, self._mode, self.relax_moments)

    def check(self, bonds):
        """A Kelvin arm with an infinitely stiff spring cannot be deformed
        (its force would be infinite), and the Kelvin arm's rates
        kelvin_young / kelvin_viscosity and young / kelvin_viscosity must be
        finite numbers."""
        # peek: a lazy column not yet used reads as its default, and is not allocated here
        read = (lambda name: bonds.peek(name)) if hasattr(bonds, "peek") else (
            lambda name: getattr(bonds, name))
        rigid = np.isinf(read("kelvin_young"))
        names = [c.split(".")[1] for c in self.state if c in (*KELVIN, *KELVIN_MOMENTS)]
        for name in names:
            value = read(name)
            bad = np.flatnonzero(rigid & np.any(value != 0, axis=1))
            if bad.size:
                raise ValueError(f"Burgers: bonds.{name} must be zero where bonds.kelvin_young "
                                 f"is inf (a rigid Kelvin spring does not deform); bond "
                                 f"{bad[0]} has {value[bad[0]].tolist()}")
        eta = read("kelvin_viscosity")
        live = ~rigid & np.isfinite(eta)
        for name in ("kelvin_young", "young"):
            with np.errstate(over="ignore", invalid="ignore"):
                rate = read(name) / eta
            bad = np.flatnonzero(live & ~np.isfinite(rate))
            if bad.size:
                b = bad[0]
                raise ValueError(f"Burgers: bonds.kelvin_viscosity = {eta[b]} on bond {b} makes "
                                 f"the rate {name} / kelvin_viscosity overflow "
                                 f"({read(name)[b]} / {eta[b]})")

def fast_rate(E, eta, EK, etaK):
    """Fast relaxation rate r2 [1/s] of the Burgers element (Maxwell's
    E / eta for a rigid Kelvin arm): the larger root of
    r^2 - (E / eta + E / eta_K + E_K / eta_K) r + E E_K / (eta eta_K)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b, c = E / eta, E / etaK, EK / etaK
        tr = a + b + c
        det = a * c
        r2 = 0.5 * tr + np.sqrt(np.maximum(0.25 * tr**2 - det, 0.0))
    return np.where(np.isinf(EK), a, r2)
