"""What every bond law shares: its contract with BondForce."""

from __future__ import annotations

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
