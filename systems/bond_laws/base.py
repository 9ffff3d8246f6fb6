"""What every bond law shares: its contract with BondForce."""

from __future__ import annotations

import numpy as np

from viscobond.engine.timestep import Relaxing

#: Bond columns written by BondKinematics that the laws read.
KINEMATICS = ("bonds.intact", "bonds.normal", "bonds.frame_rotation", "bonds.increment_normal",
              "bonds.increment_tangential", "bonds.increment_twist", "bonds.increment_bend")
#: Material columns every law reads.
MATERIAL = ("bonds.radius", "bonds.young", "bonds.poisson", "bonds.length_init")
#: The state every law writes: the bond's action on particle i.
STATE = ("bonds.force_normal", "bonds.force_tangential", "bonds.moment_normal",
         "bonds.moment_tangential")
#: Relaxation updates of every law that has the option.
RELAXATION = {"explicit": 0, "exponential": 1}
#: Maxwell's: those and the trapezoidal rule (kernel codes of
#: systems/kernels/bond_laws/maxwell.py).
MAXWELL_RELAXATION = {**RELAXATION, "trapezoidal": 2}


class BondLaw:
    """A bond law: options only, plus a numba kernel that :meth:`update` calls.

    Subclasses set ``reads`` (the columns the kernel reads) and ``state`` (the
    columns it writes), implement ``update(view) -> int``, which advances every
    intact bond over ``view.last_dt`` (the span of the step's increments) and
    returns the first bond gone non-finite, or -1, and list their options in
    ``options``.
    """

    reads: tuple[str, ...] = ()
    state: tuple[str, ...] = STATE
    options: tuple[str, ...] = ()

    def __init__(self):
        """A law without options takes none (``Elastic(relaxation=...)`` is
        a TypeError naming the keyword)."""

    def update(self, view) -> int:
        raise NotImplementedError

    def check(self, bonds) -> None:
        """Raise ValueError for bond data the law cannot use (before step 0)."""

    def moduli(self, bonds):
        """(E, G) [Pa] per live bond: the instantaneous axial and shear moduli
        a fast deformation meets, from which :func:`engine.critical_timestep`
        builds the bond stiffnesses (k_a = E A / L_init, k_s = G A / L_init,
        bending E I / L_init, torsion G J / L_init). ``bonds`` is the
        :class:`engine.timestep.LiveBonds` of the intact bonds (columns by
        name). Default: ``young`` and ``young / (2 (1 + poisson))``."""
        return bonds.young, bonds.young / (2 * (1 + bonds.poisson))

    def timestep_limits(self, bonds) -> tuple:
        """The viscous limits the law's update adds to leapfrog's elastic one,
        as :class:`engine.timestep.Relaxing` (an explicitly updated relaxing
        state) or :class:`engine.timestep.Dashpot` (a dashpot on the
        half-step velocity) objects over ``bonds`` (as for :meth:`moduli`).
        Default: none (an exact or unconditionally stable update)."""
        return ()

    def parameters(self) -> dict:
        """The law's options by name (recorded in Dataset attrs by studies)."""
        return {name: getattr(self, name) for name in self.options}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}({args})"


def relaxation_mode(law: str, value: str, modes: dict = RELAXATION) -> int:
    """The kernel code of the relaxation update ``value`` among ``modes``
    (ValueError naming the law and the choices otherwise)."""
    if not isinstance(value, str) or value not in modes:
        names = [repr(m) for m in modes]
        raise ValueError(f"{law}.relaxation: expected {', '.join(names[:-1])} or {names[-1]}, "
                         f"got {value!r}")
    return modes[value]


def explicit_relaxation(bonds, rate_normal, rate_tangential, relax_moments=False, known=True):
    """The :class:`engine.timestep.Relaxing` limit of an explicit update with
    the normal and tangential relaxation rates (nb,) [1/s]: F_n relaxes an
    integrated degree of freedom where a bond end translates freely, F_t
    where any end is free (it also turns the spheres through the lever),
    and with ``relax_moments`` M_t (at the normal rate) where an end rotates
    freely. ``known``: the mass-on-a-relaxing-spring bound (axial pair w0^2)
    is known to be violated above its step; otherwise only dt rate < 2."""
    any_free = bonds.trans_free | bonds.rot_free
    rate = np.maximum(np.where(bonds.trans_free, rate_normal, 0.0),
                      np.where(any_free, rate_tangential, 0.0))
    if relax_moments:
        rate = np.maximum(rate, np.where(bonds.rot_free, rate_normal, 0.0))
    return Relaxing(rate, np.where(bonds.trans_free, bonds.w2_axial, 0.0) if known else 0.0)
