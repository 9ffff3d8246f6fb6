"""The System contract and the views systems are handed."""

from __future__ import annotations

from viscobond.engine.records import ROWS
from viscobond.engine.triggers import Trigger, always


class NonFiniteError(FloatingPointError):
    """A run went non-finite. ``dataset`` holds what was recorded until then.

    ``step`` (the state's step index), ``table`` ("particles", "bonds", ...)
    and ``row`` say where, when known (None otherwise). :meth:`Scene.run`
    appends the likely cause to the message (see :mod:`engine.guard`).
    """

    def __init__(self, message, dataset=None, *, step=None, table=None, row=None):
        super().__init__(message)
        self.dataset = dataset
        self.step, self.table, self.row = step, table, row


class System:
    """A pluggable step of the pipeline.

    Subclasses declare their contract as class attributes (instances may
    refine it from their options) and implement :meth:`run`:

    requires : tuple of str
        Tables that must be present and non-empty, else the system is dropped.
    reads, writes, accumulates : tuple of str
        Columns as ``"table.column"``. The view hands out read-only arrays for
        ``reads`` and writable ones for ``writes`` and ``accumulates`` (+=).
    advances_time : bool
        The system moves the state on by ``dt`` (an integrator); systems after
        it in the pipeline see the new step index and time.
    restructures : tuple of str
        Tables whose rows the system may replace (``view.<table>.table``
        gives the table itself); the engine refreshes every view after it.
    provides : dict of str to Table class
        Tables the system fills, created empty when the scene lacks them.
    on_demand : bool
        The system only produces data for others: the plan drops it when no
        running system reads what it writes.

    Systems hold only their options (and a trigger), never scene data.
    A checkpoint (:meth:`engine.Scene.save`) pickles the pipeline, so what a
    system keeps between runs must pickle (a Recorder leaves its open file
    out in ``__getstate__``); what it derives in :meth:`start` is rebuilt
    there after a restart.

    Examples
    --------
    >>> class Drag(System):
    ...     requires = ("particles",)
    ...     reads = ("particles.velocity",)
    ...     accumulates = ("particles.force",)
    ...     def __init__(self, c):
    ...         super().__init__()
    ...         self.c = c
    ...     def run(self, view):
    ...         view.particles.force[:] -= self.c * view.particles.velocity
    """

    requires: tuple[str, ...] = ()
    reads: tuple[str, ...] = ()
    writes: tuple[str, ...] = ()
    accumulates: tuple[str, ...] = ()
    advances_time: bool = False
    restructures: tuple[str, ...] = ()
    provides: dict = {}
    on_demand: bool = False

    def __init__(self, trigger: Trigger | None = None):
        self.trigger = always if trigger is None else trigger

    @property
    def name(self) -> str:
        return type(self).__name__

    def fuse(self, following) -> System | None:
        """A system doing this one's work and that of ``following`` (the next
        running system) in one pass, or None (the default). The plan puts it
        in their place when both run on every step and no other running
        system reads a column the pair writes but the fused one does not."""
        return None

    def skip_reason(self, tables) -> str | None:
        """Why the system has nothing to do in a scene with these tables
        (None: it runs). The default checks ``requires``. Systems whose
        contract depends on which tables the scene has (walls or not) refine
        ``reads``/``writes`` here; the check calls it before reading them."""
        for t in self.requires:
            if t not in tables:
                return f"no {t} table"
            if len(tables[t]) == 0:
                return f"{t} table is empty"
        return None

    def start(self, scene, plan) -> None:
        """Called once before the first step of each ``Scene.run``."""

    def stop(self, scene) -> None:
        """Called once after the last step of each ``Scene.run``, also on errors."""

    def run(self, view) -> None:
        """Advance the system's work by one step. The default runs the
        compiled step of :meth:`step_kernel`; a system without one overrides
        this."""
        compiled = self.step_kernel(view)
        if compiled is None:
            raise NotImplementedError(f"{self.name}: neither run() nor step_kernel()")
        kernel, args = compiled
        status = kernel(view.step, view.time, view.dt, view.last_dt, *args)
        if status >= 0:
            self.kernel_failed(view, status)

    def step_kernel(self, view):
        """The system's compiled step, or None (the default: :meth:`run` only).

        Returns ``(kernel, args)``: ``kernel`` a numba ``njit`` function (a
        module-level one, ``cache=True``) called as ``kernel(step, time, dt,
        last_dt, *args)`` that does exactly what one :meth:`run` does and
        returns -1, or a status >= 0 that :meth:`kernel_failed` turns into the
        error :meth:`run` would raise; ``args`` the arrays and numbers it
        works on, taken from ``view`` (valid while no table changes size).
        ``step``, ``time`` are the clock's when the system runs, ``dt`` the
        step and ``last_dt`` the size of the step that led to the current
        state. The engine composes the kernels of the running systems into
        one compiled loop over many steps (:mod:`engine.stretch`) between the
        events that need Python; a system with a trigger other than
        ``always`` runs from Python on the steps it fires."""
        return None

    def kernel_failed(self, view, status) -> bool:
        """Raise the error of a compiled step that returned ``status`` >= 0
        (default: particle ``status`` went non-finite), or return True: the
        compiled step left this step to :meth:`run` (a system that is cheap to
        check compiled but whose rare work needs Python, such as the
        NeighbourSearch's rebuilds). The step then goes on from Python, this
        system's run() first; the compiled kernel must have changed nothing."""
        raise view.non_finite("particles", int(status))

    def __repr__(self):
        return f"{self.name}()"


class Clock:
    """Where the run is: the state's step index and time, the step size, and
    the size of the step that led to the current state (0 at step 0).

    ``origin_step`` and ``origin_time`` are the state from which time counts
    at the present step size: time = origin_time + (step - origin_step) dt.
    The origin moves only when ``dt`` changes, so runs split into several
    calls (or restarted from a checkpoint) take the same times, bit for bit,
    as one long run.
    """

    __slots__ = ("step", "time", "dt", "last_dt", "origin_step", "origin_time")

    def __init__(self, step=0, time=0.0, dt=0.0, last_dt=0.0, origin_step=0, origin_time=0.0):
        self.step, self.time, self.dt, self.last_dt = step, time, dt, last_dt
        self.origin_step, self.origin_time = origin_step, origin_time

    def state(self) -> dict:
        """The clock's fields by name (what a checkpoint stores)."""
        return {name: getattr(self, name) for name in self.__slots__}


class TableView:
    """The columns of one table that a system declared, as attributes."""

    def __init__(self, system_name, table, readable, writable, restructure=False):
        self._system = system_name
        self._table = table
        if restructure:
            self.table = table
        for name in readable:
            a = table._data[name].view()
            a.flags.writeable = False
            setattr(self, name, a)
        for name in writable:
            setattr(self, name, table._data[name])

    def __len__(self):
        return len(self._table)

    def __getattr__(self, name):
        raise AttributeError(
            f"{self._system} did not declare {self._table.name}.{name} in its "
            f"reads, writes or accumulates"
        )


class View:
    """What a system sees: one :class:`TableView` per table it declared, and the
    clock as ``step``, ``time``, ``dt`` and ``last_dt``."""

    def __init__(self, system: System, tables, clock: Clock):
        self._clock = clock
        self._system = system.name
        self._restructures = system.restructures
        cols: dict[str, tuple[set, set]] = {}
        for mode, refs in (("r", system.reads),
                           ("w", (*system.writes, *system.accumulates))):
            for ref in refs:
                table, column = ref.split(".")
                cols.setdefault(table, (set(), set()))[mode == "w"].add(column)
        for table in system.restructures:
            cols.setdefault(table, (set(), set()))
        self._cols = cols
        self.rebind(tables, cols)

    def rebind(self, tables, names) -> None:
        """Take the columns of the tables ``names`` afresh (after they changed size)."""
        for table in names:
            if table in self._cols:
                readable, writable = self._cols[table]
                setattr(self, table, TableView(self._system, tables[table], readable - writable,
                                               writable, table in self._restructures))

    step = property(lambda self: self._clock.step)
    time = property(lambda self: self._clock.time)
    dt = property(lambda self: self._clock.dt)
    last_dt = property(lambda self: self._clock.last_dt)

    def non_finite(self, table: str, row: int, detail: str = "") -> NonFiniteError:
        """The error to raise when row ``row`` of ``table`` went non-finite."""
        return NonFiniteError(
            f"{self._system}: {entity(table)} {row} went non-finite"
            f"{' (' + detail + ')' if detail else ''} at step {self.step}, t = {self.time:.6g} s",
            step=self.step, table=table, row=int(row))

    def __getattr__(self, name):
        raise AttributeError(f"{self._system} declared no column of a table {name!r}")


def entity(table: str) -> str:
    """What a row of ``table`` is called in messages ("particle", "bond", ...)."""
    return ROWS.get(table, table).replace("_", " ")
