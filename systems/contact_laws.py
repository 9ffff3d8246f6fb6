"""Unbonded contact laws: small option objects for ContactForce."""

from __future__ import annotations

import functools
import math

from viscobond.engine.pipeline import number
from viscobond.systems.kernels.contact_laws import impact_damping

# solving the impact takes a fraction of a second; laws are built often
_impact_damping = functools.lru_cache(maxsize=256)(impact_damping)

HERTZ, LINEAR = 0, 1


def _coefficient(name, value, lo, hi, hi_open=False):
    x = number(name, value)
    ok = lo <= x < hi if hi_open else lo <= x <= hi
    if not (math.isfinite(x) and ok):
        bound = f"[{lo}, {hi})" if hi_open else f"[{lo}, {hi}]"
        raise ValueError(f"{name}: must be in {bound}, got {value!r}")
    return x


def _positive(name, value):
    x = number(name, value)
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name}: must be finite and > 0, got {value!r}")
    return x


class ContactLaw:
    """What the contact laws share: restitution, friction, rolling friction
    and the kernel arguments (ContactForce takes any of them)."""

    kind: int
    exponent: float

    def __init__(self, restitution, friction, rolling_friction):
        name = type(self).__name__
        self.restitution = _coefficient(f"{name}.restitution", restitution, 0.0, 1.0)
        if self.restitution == 0.0:
            raise ValueError(f"{name}.restitution: must be > 0, got 0")
        self.friction = _coefficient(f"{name}.friction", friction, 0.0, math.inf, True)
        self.rolling_friction = _coefficient(f"{name}.rolling_friction", rolling_friction,
                                             0.0, math.inf, True)
        # dashpot sqrt(m* S) times this gives the set restitution exactly
        self.damping = _impact_damping(self.restitution, self.exponent) / math.sqrt(self.exponent)

    def arguments(self):
        """(kind, k_n, k_t, damping, friction, rolling) for the kernels."""
        return (self.kind, self.k_n, self.k_t, self.damping, self.friction,
                self.rolling_friction)


class HertzMindlin(ContactLaw):
    """Hertz normal force, Mindlin tangential spring with Coulomb friction,
    viscous damping from a coefficient of restitution, optional rolling
    friction; both spheres (and walls) of one material.

    With overlap d, R* = r_i r_j / (r_i + r_j), m* = m_i m_j / (m_i + m_j),
    E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu)), G = E / (2 (1 + nu)), and
    S_n = 2 E* sqrt(R* d), S_t = 8 G* sqrt(R* d)::

        F_n = max(0, 4/3 E* sqrt(R*) d^1.5 + c sqrt(m* S_n) dd/dt)
        F_t += S_t v_t dt, rotated into the tangent plane each step;
        |F_t| <= mu F_n (sliding), else F_t + c sqrt(m* S_t) v_t
        rolling: M = -mu_r F_n r' w_rel / |w_rel| (MUSEN's model)

    c is solved from the impact of the clamped (never attracting) Hertz
    dashpot model, so a head-on collision rebounds with ``restitution``
    whatever the impact velocity (the usual closed form
    2 sqrt(5/6) ln e / sqrt(ln^2 e + pi^2) of LIGGGHTS and MUSEN misses it by
    several percent). Walls are rigid and of the same material, R* = r, m* = m.

    Sources: Johnson, Contact Mechanics (1985); Di Renzo and Di Maio, Chem.
    Eng. Sci. 59 (2004) 525; MUSEN's "Hertz-Mindlin" model sheet.

    >>> law = HertzMindlin(young=1e8, poisson=0.3, restitution=0.5, friction=0.4)
    >>> round(law.damping, 4)
    0.4661
    """

    kind = HERTZ
    exponent = 1.5

    def __init__(self, young, poisson, restitution=0.5, friction=0.5, rolling_friction=0.0):
        young = _positive("HertzMindlin.young", young)
        poisson = number("HertzMindlin.poisson", poisson)
        if not -1 < poisson < 0.5:
            raise ValueError(f"HertzMindlin.poisson: must be in (-1, 0.5), got {poisson!r}")
        self.young, self.poisson = young, poisson
        shear = young / (2 * (1 + poisson))
        self.k_n = young / (2 * (1 - poisson**2))
        self.k_t = shear / (2 * (2 - poisson))
        super().__init__(restitution, friction, rolling_friction)

    def __repr__(self):
        return (f"HertzMindlin(young={self.young!r}, poisson={self.poisson!r}, "
                f"restitution={self.restitution!r}, friction={self.friction!r}, "
                f"rolling_friction={self.rolling_friction!r})")


class LinearSpringDashpot(ContactLaw):
    """Linear spring-dashpot (Cundall and Strack 1979): F_n = max(0, k_n d +
    c sqrt(m* k_n) dd/dt), tangential spring k_t with Coulomb friction and the
    dashpot c sqrt(m* k_t); c from the restitution of the clamped linear
    impact. Stiffnesses in N/m.

    >>> LinearSpringDashpot(1e4, 5e3, restitution=0.9, friction=0.3).k_t
    5000.0
    """

    kind = LINEAR
    exponent = 1.0

    def __init__(self, normal_stiffness, tangential_stiffness, restitution=0.5, friction=0.5,
                 rolling_friction=0.0):
        self.k_n = _positive("LinearSpringDashpot.normal_stiffness", normal_stiffness)
        self.k_t = _positive("LinearSpringDashpot.tangential_stiffness", tangential_stiffness)
        super().__init__(restitution, friction, rolling_friction)

    def __repr__(self):
        return (f"LinearSpringDashpot({self.k_n!r}, {self.k_t!r}, "
                f"restitution={self.restitution!r}, friction={self.friction!r}, "
                f"rolling_friction={self.rolling_friction!r})")
