"""The run guard: a cheap check for non-finite or runaway values every few steps,
and the likely cause of a run that went non-finite.

The fused bond pass and the leapfrog already stop a run on the step a bond's
state or a particle's position goes non-finite. The guard is the backstop for
everything else and catches a divergence before it reaches inf: every
``every`` steps, between two steps, it checks

- that every column a running system writes and whose schema requires finite
  values (positions, velocities, bond state vectors, bond normals, wall
  points, ...) is finite;
- that no intact bond's elastic strain, the larger of |F_n| / (E A) and
  |F_t| / (G A) (A = pi R_b^2, G = E / (2 (1 + nu)): stress over modulus),
  exceeds ``max_strain``. Creep, the dashpot's share of the strain, does not
  count, so a Maxwell bond may creep as far as it likes; a diverging bond
  (dt above the critical step, explicit relaxation with dt > 2 tau) crosses
  any bound within a few steps, long before it overflows. ``max_strain=1``
  (a bond stressed to its own modulus, far outside the small-strain bond
  model) suits any bonded scene;
- that no free particle is faster than ``max_speed`` [m/s].

Both bounds are off (inf) by default: a run then stops when a kernel or the
check finds a value that overflowed, with the same diagnosis; give them to
stop a diverging run early, at a finite state.

A failed check raises :class:`~engine.NonFiniteError` (a runaway:
:class:`RunawayError`, its subclass) naming the particle or bond, the column
and value, the step and the last check that passed; :meth:`Scene.run
<engine.Scene.run>` then appends the likely cause (:func:`likely_cause`) to
the message of every NonFiniteError, the kernels' included.

Cost: a few vectorised passes over the checked columns. Measured on the
bonded block of the benchmark (11,520 and 78,300 bonds, fused Maxwell pass,
one thread): the finiteness check takes 0.06 of a step, the strain bound
0.2 more, so the default ``every=100`` costs 0.06 % of the run (0.3 % with
``max_strain``). The checks run on one thread: at many threads their share
grows with the speed-up of the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viscobond.engine.system import NonFiniteError, entity


class RunawayError(NonFiniteError):
    """A run diverged: a value is still finite but beyond a :class:`Guard` bound."""


@dataclass(frozen=True)
class Guard:
    """What :meth:`Scene.run <engine.Scene.run>` checks every ``every`` steps
    (the module docstring has the checks).

    Parameters
    ----------
    every : int
        Steps between checks: a state is checked when its step index is a
        multiple of ``every`` (so a run split into many calls costs the
        same), and before it is checkpointed.
    max_strain : float
        Bound of an intact bond's elastic strain (inf, the default: off).
    max_speed : float
        Bound of a free particle's speed [m/s] (inf, the default: off).

    Examples
    --------
    >>> Guard(every=50, max_strain=1.0)
    Guard(every=50, max_strain=1.0, max_speed=inf)
    """

    every: int = 100
    max_strain: float = math.inf
    max_speed: float = math.inf

    def __post_init__(self):
        if not (isinstance(self.every, (int, np.integer)) and self.every >= 1):
            raise ValueError(f"Guard.every: must be an integer >= 1, got {self.every!r}")
        for name in ("max_strain", "max_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"Guard.{name}: must be > 0 (inf: off), got {value!r}")

    @classmethod
    def of(cls, guard) -> Guard | None:
        """The Guard that ``Scene.run(guard=...)`` means: a Guard, True (the
        default Guard), an int (``every``, default bounds), or None / False /
        0 (no guard)."""
        if guard is None or guard is False or (isinstance(guard, int) and guard == 0):
            return None
        if guard is True:
            return cls()
        if isinstance(guard, Guard):
            return guard
        if isinstance(guard, (int, np.integer)) and not isinstance(guard, bool):
            return cls(every=int(guard))
        raise ValueError(f"Scene.run: guard must be a Guard, an integer (steps between checks) "
                         f"or None, got {guard!r}")

    def columns(self, active, tables) -> list[tuple[str, str]]:
        """(table, column) of the finite-valued columns the running systems write."""
        refs = dict.fromkeys(ref for s in active for ref in (*s.writes, *s.accumulates))
        out = []
        for ref in refs:
            table, _, name = ref.partition(".")
            if table in tables and tables[table].column(name).check == "finite":
                out.append((table, name))
        return out

    def check(self, tables, columns, strained, clock, since: str) -> None:
        """Raise NonFiniteError or RunawayError if the state fails a check.

        ``columns`` as :meth:`columns` gives; ``strained`` whether bond laws
        run (the strain check); ``since`` what the message says of the state
        before, as "the check at step 200 passed"."""
        when = f"at step {clock.step}, t = {clock.time:.6g} s ({since})"
        with np.errstate(all="ignore"):
            for table, name in columns:
                a = tables[table]._data[name]
                if not math.isfinite(a.sum()):  # a sum that overflows is checked in full
                    bad = ~np.isfinite(a.reshape(len(a), -1)).all(axis=1)
                    if bad.any():
                        row = int(np.argmax(bad))
                        raise NonFiniteError(
                            f"Guard: {entity(table)} {row} went non-finite ({name} "
                            f"{a[row].tolist()}) {when}", step=clock.step, table=table,
                            row=row)
            if strained and math.isfinite(self.max_strain):
                b = tables["bonds"]
                strain, normal, shear = elastic_strain(b)
                row = int(np.argmax(strain))
                if strain[row] > self.max_strain:
                    raise RunawayError(
                        f"Guard: bond {row} (particles {b.i[row]}-{b.j[row]}) ran away: elastic "
                        f"strain |F_n| / (E A) = {normal[row]:.3g}, |F_t| / (G A) = "
                        f"{shear[row]:.3g}, above max_strain = {self.max_strain:g} {when}",
                        step=clock.step, table="bonds", row=row)
            if math.isfinite(self.max_speed) and "particles" in tables:
                p = tables["particles"]
                v = p.velocity
                speed2 = np.where(p.fixed_translation, 0.0, np.einsum("ij,ij->i", v, v))
                if len(speed2):
                    row = int(np.argmax(speed2))
                    if speed2[row] > self.max_speed**2:
                        raise RunawayError(
                            f"Guard: particle {row} ran away: speed {math.sqrt(speed2[row]):.3g}"
                            f" m/s above max_speed = {self.max_speed:g} m/s {when}",
                            step=clock.step, table="particles", row=row)


def elastic_strain(bonds):
    """Per bond: (max of the two, |F_n| / (E A), |F_t| / (G A)), 0 where broken."""
    area = np.pi * bonds.radius**2
    normal = np.sqrt(np.einsum("ij,ij->i", bonds.force_normal, bonds.force_normal))
    normal = np.where(bonds.intact, normal / (bonds.young * area), 0.0)
    shear = np.sqrt(np.einsum("ij,ij->i", bonds.force_tangential, bonds.force_tangential))
    shear = np.where(bonds.intact, shear * (2 * (1 + bonds.poisson)) / (bonds.young * area), 0.0)
    return np.maximum(normal, shear), normal, shear


def likely_cause(scene, dt: float, positions, table=None, row=None) -> str:
    """The likely cause of a run with step ``dt`` going non-finite at ``row``
    of ``table`` (either may be None), as a phrase for the error message.

    Two causes are looked for: explicit relaxation (a Maxwell or Burgers law
    with ``relaxation="explicit"``) with dt > tau = eta / E for the bond
    named (for a particle, the bond of it with the shortest tau; otherwise
    the scene's shortest tau), whose update F <- (1 - dt / tau) F + ...
    grows once dt > 2 tau (with the bond's oscillation, sooner); and dt above
    :func:`engine.critical_timestep`, estimated at ``positions`` (the
    particle positions where the run started, which are finite). Neither
    found, it says so, and what the estimate leaves out.
    """
    from viscobond.engine.timestep import bond_laws, critical_timestep

    causes = []
    bonds = scene.tables.get("bonds")
    laws = [law for law in bond_laws(scene) if getattr(law, "relaxation", None) == "explicit"]
    if laws and bonds is not None and len(bonds):
        if table == "bonds" and row is not None:
            candidates = np.array([row])
        elif table == "particles" and row is not None:
            candidates = np.flatnonzero((bonds.i == row) | (bonds.j == row))
        else:
            candidates = np.flatnonzero(bonds.intact)
        if len(candidates):
            with np.errstate(divide="ignore", invalid="ignore"):
                tau = bonds.viscosity[candidates] / bonds.young[candidates]
            k = int(np.argmin(tau))
            b, tau = int(candidates[k]), float(tau[k])
            if dt > tau:
                causes.append(
                    f"bond {b} relaxes explicitly ({laws[0]!r}) with tau = eta / E = {tau:.3g} s "
                    f"and dt = {dt:.3g} s = {dt / tau:.3g} tau: the explicit update "
                    f"F <- (1 - dt / tau) F + ... grows once dt > 2 tau (with the bond's "
                    f"oscillation, sooner); use relaxation='exponential' or dt well below tau")
    particles = scene.tables.get("particles")
    try:
        if particles is None or positions is None:
            raise ValueError("the scene has no particles")
        store = particles._data
        now, store["position"] = store["position"], positions
        try:
            estimate = critical_timestep(scene)
        finally:
            store["position"] = now
    except Exception as exc:  # the run's error comes first; say why there is no estimate
        if not causes:
            causes.append(f"no critical step to compare dt = {dt:.6g} s with ({exc})")
        return "; ".join(causes)
    where = f"{estimate.branch} branch, bond {estimate.bond}"
    if dt > estimate:
        certain = (f"; certainly unstable above {estimate.unstable_above:.6g} s"
                   if dt > estimate.unstable_above else "")
        causes.append(f"dt = {dt:.6g} s is {dt / estimate:.3g} times the estimated critical "
                      f"step {float(estimate):.6g} s ({where}{certain}): use dt <= "
                      f"{float(estimate):.3g} s or dt='auto'")
    elif not causes:
        causes.append(f"dt = {dt:.6g} s is below the estimated critical step "
                      f"{float(estimate):.6g} s ({where}), which leaves out contacts, damping "
                      f"and external loads: look at what acts on the "
                      f"{entity(table) if table else 'value'} named")
    return "; ".join(causes)
