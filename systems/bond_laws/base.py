"""What every bond law shares: its contract with BondForce."""

from __future__ import annotations

from typing import Callable, NamedTuple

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


class BondKernel(NamedTuple):
    """A bond law's per-bond update, as the fused bond pass
    (:class:`systems.bond_step.BondStep`) and the law's unfused update call it.

    coefficients : numba function ``(*material, dt, *options) -> tuple of floats``
        one bond's update coefficients over a step of dt, from its
        ``material`` columns (scalars) and the law's :meth:`BondLaw.kernel_options`;
        computed once per step size, not per step (so put every division,
        exp and branch of the law here)
    apply : numba function ``(n, dist, state, increments, c) -> state``
        the update of one bond on register tuples: ``n`` the current unit
        normal (3-tuple), ``dist`` the centre distance [m], ``state`` the
        law's state vectors (3-tuples, in the order of ``law.state``) carried
        with the bond frame (T v, re-projected onto n or off it as ``along``
        says), ``increments`` (dd_n, dd_t, dphi_n, dphi_t) of the step, ``c``
        the tuple of coefficients; returns the new state vectors, the first
        four being the loads on particle i (F_n, F_t, M_n, M_t). Make it
        branch-free and call-free (inline helpers) and the pass vectorises it.
    material : tuple of str
        the bond columns ``coefficients`` takes, in order (names without ``bonds.``)
    along : tuple of bool or None
        per state vector of ``law.state``: carried along n (True: normal), in
        the plane normal to it (False: tangential), or not read at all (None:
        a state the update only writes, such as Elastic's F_n; apply gets
        zeros for it)
    """

    coefficients: Callable
    apply: Callable
    material: tuple
    along: tuple


class BondLaw:
    """A bond law: options only, plus its numba kernels.

    Subclasses set ``reads`` (the columns the kernel reads) and ``state`` (the
    columns it writes, the loads ``STATE`` first), list their options in
    ``options``, and give their update either as ``kernel``, a
    :class:`BondKernel` (the law then runs in the fused, vectorised, parallel
    bond pass, and :meth:`update` runs the same kernel unfused), or by
    overriding ``update(view) -> int``, which advances every intact bond over
    ``view.last_dt`` (the span of the step's increments) and returns the first
    bond gone non-finite, or -1 (the law then never fuses). A law with a
    kernel passes its options to it through :meth:`kernel_options`. State
    and material columns the Bonds table lacks are declared in ``columns``.
    """

    reads: tuple[str, ...] = ()
    state: tuple[str, ...] = STATE
    options: tuple[str, ...] = ()
    #: columns the law adds to the Bonds table (engine.table.Column: its own
    #: material and state; added when the plan first meets the table, or by
    #: ``bonds.extend(*law.columns)`` to set them before)
    columns: tuple = ()
    #: the per-bond update (None: the law overrides update and is never fused)
    kernel: BondKernel | None = None

    def __init__(self):
        """A law without options takes none (``Elastic(relaxation=...)`` is
        a TypeError naming the keyword)."""

    def kernel_options(self) -> tuple:
        """The scalars (ints, floats, bools) ``kernel.coefficients`` takes after dt."""
        return ()

    def update(self, view) -> int:
        """The unfused update: ``kernel`` over the kinematics' work columns."""
        if self.kernel is None:
            raise NotImplementedError(f"{type(self).__name__}: a bond law defines kernel or "
                                      f"update")
        from viscobond.systems.kernels.bond_step import law_pass

        k, b = self.kernel, view.bonds
        options = self.kernel_options()
        module = law_pass(k, len(options), coefficient_count(self))
        return module.law_update(
            view.particles.position, b.i, b.j, b.intact, b.normal, b.frame_rotation,
            b.increment_normal, b.increment_tangential, b.increment_twist, b.increment_bend,
            *(getattr(b, name) for name in k.material), *options, view.last_dt,
            *(getattr(b, c.split(".")[1]) for c in self.state))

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


def coefficient_count(law) -> int:
    """How many coefficients ``law.kernel.coefficients`` returns (evaluated
    once on unit inputs; ValueError if the kernel and ``law.state`` disagree)."""
    k = law.kernel
    if len(k.along) != len(law.state) or tuple(law.state[:4]) != STATE:
        raise ValueError(f"{type(law).__name__}.kernel: along has {len(k.along)} entries for "
                         f"the {len(law.state)} state columns {law.state} (the loads {STATE} "
                         f"first)")
    return len(k.coefficients(*(1.0,) * len(k.material), 1.0, *law.kernel_options()))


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
