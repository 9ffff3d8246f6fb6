"""The pipeline check: what runs, in which order, and whether that is sound."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class PipelineError(ValueError):
    """The pipeline cannot run as written; raised before any step."""


@dataclass
class PlanRow:
    system: object
    runs: bool
    reason: str


class Plan:
    """The checked pipeline: every system with whether it runs and why.

    ``active`` lists the systems that run, in order; ``str(plan)`` is the table
    that :meth:`engine.Scene.plan` prints.
    """

    def __init__(self, rows: list[PlanRow]):
        self.rows = rows
        self.active = fused([r.system for r in rows if r.runs])

    def __str__(self) -> str:
        head = [("#", "system", "trigger", "status")]
        for k, r in enumerate(self.rows, 1):
            head.append((str(k), repr(r.system), repr(r.system.trigger),
                         "runs" if r.runs else f"skipped: {r.reason}"))
        widths = [max(len(row[c]) for row in head) for c in range(3)]
        lines = []
        for k, row in enumerate(head):
            lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)) + "  " + row[3])
            if k == 0:
                continue
            s = self.rows[k - 1].system
            for mode in ("reads", "writes", "accumulates"):
                refs = getattr(s, mode)
                if refs:
                    lines.append(" " * (widths[0] + 2) + f"{mode:<12}" + _grouped(refs))
        for s in self.active:
            if getattr(s, "members", None):
                lines.append(f"fused: {s!r} run as one pass ({s.name})")
        return "\n".join(lines)

    __repr__ = __str__


def fused(active):
    """``active`` with each run of consecutive systems that fuse (see
    :meth:`engine.System.fuse`) replaced by their fused system."""
    from viscobond.engine.triggers import always

    out = []
    for s in active:
        f = out[-1].fuse(s) if out and out[-1].trigger is always and s.trigger is always else None
        if f is not None:
            members = (*getattr(out[-1], "members", (out[-1],)), s)
            dropped = (set(out[-1].writes) | set(s.writes)) - set(f.writes)
            others = [o for o in active if all(o is not m for m in members)]
            if not any(ref in o.reads for o in others for ref in dropped):
                out[-1] = f
                continue
        out.append(s)
    return out


def _grouped(refs) -> str:
    tables: dict[str, list[str]] = {}
    for ref in refs:
        table, _, column = ref.partition(".")
        tables.setdefault(table, []).append(column)
    return "; ".join(f"{t}: {', '.join(c)}" for t, c in tables.items())


def flag(where: str, value) -> bool:
    """``value`` as a bool option named ``where`` ("Maxwell.relax_moments");
    TypeError for anything but True or False (``bool("no")`` is True)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{where}: expected True or False, got {value!r}")
    return bool(value)


def number(where: str, value) -> float:
    """``value`` as a float option named ``where``; TypeError for anything
    but a real number (a bool, a string, an array). Ranges are the caller's."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{where}: expected a number, got {value!r}")
    return float(value)


def check(pipeline, tables) -> Plan:
    """Check ``pipeline`` (a list of systems) against ``tables`` (name -> Table).

    Every entry must be a System instance with a Trigger (TypeError
    otherwise: a class where an instance was meant, ``BondForce`` for
    ``BondForce(law)``). Systems whose tables are absent or empty are
    dropped. Among those that run, it is an error to read a column that
    holds no value before a system writes it, to read an accumulated column
    (+=) before a later system adds into it, to have two writers of one
    column, to reference an unknown table or column, or to have two systems
    that advance time (PipelineError). Then every table a running system
    uses is validated (:meth:`engine.table.Table.validate`: TableError for a
    value changed in place past its check, a bond to a particle that no
    longer exists, ...), but those a running system rebuilds itself (a
    neighbour list). All before any step.
    """
    from viscobond.engine.system import System
    from viscobond.engine.triggers import Trigger

    for k, s in enumerate(pipeline):
        if not isinstance(s, System):
            hint = (f" (a class: did you mean {s.__name__}(...)?)"
                    if isinstance(s, type) else "")
            raise TypeError(f"pipeline[{k}]: expected a System, got {s!r}{hint}")
        if not isinstance(s.trigger, Trigger):
            raise TypeError(f"pipeline[{k}] {s!r}: trigger must be a Trigger (every(n), "
                            f"every_time(t), at_steps(...)), got {s.trigger!r}")
    rows = []
    for s in pipeline:
        reason = s.skip_reason(tables)
        rows.append(PlanRow(s, reason is None, reason or ""))
    for r in reversed(rows):  # later consumers decide whether a producer runs
        if r.runs and r.system.on_demand:
            later = [o.system for o in rows[rows.index(r) + 1:] if o.runs]
            if not any(ref in o.reads for o in later for ref in r.system.writes):
                r.runs, r.reason = False, "nothing later in the pipeline reads its output"
    active = [r.system for r in rows if r.runs]

    def column(s, ref):
        table, _, name = ref.partition(".")
        if table not in tables:
            raise PipelineError(f"{s!r} uses {ref}, but the scene has no {table} table")
        tables[table].column(name)
        return tables[table], name

    available = {(t, c) for t, tab in tables.items() for c in tab.initialised}
    available |= {(t, c.name) for t, tab in tables.items() for c in tab.schema if c.accumulator}
    writers: dict[str, object] = {}
    for k, s in enumerate(active):
        for ref in s.reads:
            table, name = column(s, ref)
            later = [o for o in active[k + 1:] if ref in o.accumulates and o is not s]
            if table.column(name).accumulator and later:
                raise PipelineError(f"{s!r} reads {ref} before {later[0]!r} adds into it; "
                                    f"move {later[0].name} earlier in the pipeline")
            if (table.name, name) not in available and ref not in s.writes:
                after = [o for o in active[k + 1:] if ref in o.writes]
                hint = (f"{after[0]!r} writes it later in the pipeline" if after
                        else "nothing in the pipeline writes it")
                raise PipelineError(f"{s!r} reads {ref}, which holds no value yet: {hint}")
        for ref in (*s.writes, *s.accumulates):
            column(s, ref)
        for ref in s.writes:
            if ref in writers and writers[ref] is not s:
                raise PipelineError(f"{ref} has two writers, {writers[ref]!r} and {s!r}")
            writers[ref] = s
            available.add(tuple(ref.split(".")))
    advancing = [s for s in active if s.advances_time]
    if len(advancing) > 1:
        raise PipelineError(f"two systems advance time: {advancing[0]!r} and {advancing[1]!r}")
    validate(active, tables)
    return Plan(rows)


def validate(active, tables) -> None:
    """Validate every table that a system of ``active`` uses (requires,
    reads, writes or accumulates), but those one of them restructures (it
    rebuilds their rows before using them), against the scene's ``tables``:
    :meth:`engine.table.Table.validate`, TableError on the first bad value."""
    used, rebuilt = set(), set()
    for s in active:
        used.update(s.requires)
        used.update(ref.partition(".")[0] for ref in (*s.reads, *s.writes, *s.accumulates))
        rebuilt.update(s.restructures)
    names = [name for name in tables if name in used - rebuilt]
    # a table indexed by others (particles) first: its own errors are the cause
    for name in sorted(names, key=lambda n: any(c.refers for c in tables[n].schema)):
        tables[name].validate(tables)
