"""The Scene: tables, the pipeline, and the run loop."""

from __future__ import annotations

import math

import numpy as np

from viscobond.engine import checkpoint as _checkpoint
from viscobond.engine.guard import Guard
from viscobond.engine.pipeline import Plan, check
from viscobond.engine.scheduler import Scheduler
from viscobond.engine.system import Clock
from viscobond.engine.table import Table


class Scene:
    """A simulation: component tables, an ordered pipeline of systems, a clock.

    Parameters
    ----------
    particles, bonds : Table, optional
        The component tables; more may be given by name (``**tables``).
    pipeline : list of System
        Run in list order every step (see :meth:`run`).
    seed : int, optional
        Recorded in the metadata of every Dataset the scene writes.

    Examples
    --------
    >>> from viscobond.engine import Scene
    >>> from viscobond.components import Particles
    >>> from viscobond.systems import Gravity, Leapfrog
    >>> scene = Scene(Particles())
    >>> _ = scene.particles.add(position=[0, 0, 0], radius=0.01, density=1000.0)
    >>> scene.pipeline = [Gravity((0, 0, -10.0)), Leapfrog()]
    >>> scene.run(steps=10, dt=0.01)
    >>> scene.particles.position[0].round(6).tolist()
    [0.0, 0.0, -0.05]
    """

    def __init__(self, particles: Table | None = None, bonds: Table | None = None,
                 pipeline=(), seed: int | None = None, **tables: Table):
        self.tables: dict[str, Table] = {}
        for table in (particles, bonds, *tables.values()):
            if table is not None:
                self.add(table)
        self.pipeline = list(pipeline)
        self.seed = seed
        self.clock = Clock()
        self._unstable = None  # (key, unstable_step result) of the refusal check
        #: seconds per running system of the last ``run(..., profile=True)``
        self.timings: dict[str, float] = {}
        #: compiled calls and the steps they and Python ran in the last run
        self.run_counts: dict[str, int] = {}

    def add(self, table: Table) -> Table:
        """Add (or replace) a component table, keyed by its ``name``."""
        self.tables[table.name] = table
        return table

    def __getattr__(self, name):
        tables = self.__dict__.get("tables", {})
        if name in tables:
            return tables[name]
        raise AttributeError(f"Scene has no attribute or table {name!r}")

    @property
    def step(self) -> int:
        """Index of the current state (steps done since the scene was built)."""
        return self.clock.step

    @property
    def time(self) -> float:
        """Time of the current state [s]."""
        return self.clock.time

    def save(self, path) -> None:
        """Write the scene's full state to the NetCDF file ``path``, atomically:
        every stored column of every table, the clock, the seed and the
        pipeline with whatever its systems keep between runs (see
        :mod:`engine.checkpoint`). :meth:`load` gives it back; a loaded
        scene run on with the same dt continues exactly as this one would."""
        _checkpoint.save(self, path)

    @classmethod
    def load(cls, path) -> Scene:
        """The scene saved in ``path`` by :meth:`save` (or a run's checkpoint)."""
        return _checkpoint.load(path)

    def plan(self, show: bool = True) -> Plan:
        """Check the pipeline and return its :class:`~engine.pipeline.Plan`;
        print the table of systems, triggers, reads, writes and run/skipped
        unless ``show`` is False. Raises PipelineError if it cannot run."""
        for system in self.pipeline:
            for name, table in system.provides.items():
                if name not in self.tables:
                    self.add(table())
        plan = check(self.pipeline, self.tables)
        if show:
            print(plan)
        return plan

    def run(self, steps: int | None = None, until: float | None = None,
            dt: float | str | None = None, progress: bool | None = None, *,
            safety: float = 0.5, insist: bool = False, profile: bool = False,
            guard: Guard | int | None = Guard(), checkpoint=None,
            checkpoint_every: int | None = None, compiled: bool = True):
        """Advance the scene by ``steps`` steps, or until its time reaches
        ``until``, with time step ``dt``.

        Returns the Dataset of the pipeline's Recorder (a list of them if it
        has several, None if none). The loop, exactly (:mod:`engine.scheduler`)::

            plan = check(pipeline)                    # errors before any step
            # plan.active: the systems that run, consecutive ones that fuse (e.g.
            # BondKinematics, BondForce(Maxwell), BondBreakage) as one pass
            for system in plan.active: system.start(scene, plan)
            repeat steps times:
                zero every accumulator column (force, torque, ...)
                for system in plan.active:            # in list order
                    if system.trigger(step, time, dt):
                        system.run(view)
                        if system.restructures and a table changed size:
                            rebuild every view          # e.g. a new neighbour list
                    if system.advances_time:          # the integrator
                        step += 1; time = t0 + (step - s0) dt   # later systems see it
                if no system advances time: step += 1; time = t0 + (step - s0) dt
                if step % guard.every == 0: guard.check(state)
                if step % checkpoint_every == 0: guard.check(state); save(checkpoint)
            if checkpoint: guard.check(state)
            for system in plan.active: system.stop(scene)   # also on errors
            if checkpoint: save(checkpoint)

        ``compiled=True`` (the default) runs the steps between the events that
        need Python (a Python system firing, a guard check, a checkpoint) in
        one compiled call over the systems' step kernels
        (:meth:`engine.System.step_kernel`, :mod:`engine.stretch`): the same
        calls in the same order, so the same bits; ``compiled=False`` runs
        every step from Python (the reference path). ``scene.run_counts``
        then says how the run went: compiled calls (``stretches``), the steps
        they ran and the steps run from Python.

        (s0, t0) is the clock's origin, the state where the present dt began
        (:class:`engine.system.Clock`): a run continuing with the dt of the
        last one, or of a loaded checkpoint, takes the times one long run
        would.

        ``view.last_dt`` is the size of the step that led to the current state,
        0 at step 0: bond increments over it are zero there, and the leapfrog
        kick spans (last_dt + dt) / 2, the first half kick included.

        A progress bar shows on long runs when stderr is a terminal
        (``progress=False`` hides it, True forces it).

        ``profile=True`` times every running system (and the zeroing of the
        accumulators, as "accumulators"): ``scene.timings`` then maps each
        to its seconds in this run.

        ``guard`` (a :class:`engine.Guard`, or the number of steps between
        its checks, or None for none) checks every ``guard.every`` steps that
        the state is finite and, with its bounds set, has not run away
        (:mod:`engine.guard`; the default, every 100 steps, costs under
        0.1 % of the run). A run that
        goes non-finite, here or in a kernel, raises NonFiniteError naming
        the step, the particle or bond and, appended to the message, the
        likely cause: dt above :func:`engine.critical_timestep` (estimated at
        the positions where the run started), or explicit relaxation with
        dt > tau for the bond named. ``err.dataset`` holds what the Recorders
        recorded, and their files are complete up to it.

        ``checkpoint`` (a path) is written with :meth:`save` whenever the
        step index is a multiple of ``checkpoint_every`` (after the guard
        has checked that state) and at the end of the run, never after an
        error; each write replaces the last atomically, so a run killed at
        any moment leaves a complete checkpoint of the last one written.
        ``Scene.load(checkpoint).run(steps=..., dt=...)`` continues the run
        bit for bit (give the same dt, or none: a scene that has run, or
        was loaded, continues with its dt when ``dt`` is None).

        ``dt="auto"`` takes ``safety`` (0 < safety <= 1, default 0.5) times
        :func:`engine.timestep.critical_timestep` of the scene, an estimate
        from the intact bonds that is never above the stability limit of
        the linearised scene (contacts are not estimated; a scene without
        intact bonds acting through a BondForce raises ValueError: give dt).
        0.5 leaves room for what the estimate leaves out (contacts, bonds
        stiffening under large rotations, the lag of explicit damping).
        A number ``dt`` that the bonds make certainly unstable (above
        ``critical_timestep(scene).unstable_above``: a single bond's own
        modes, or explicit relaxation's (dt w0)^2 + 2 dt / tau < 4 for it)
        raises ValueError naming the bond, the branch and the bound, before
        any step, unless ``insist=True``. That bound is computed at the
        geometry of the first run after the tables last changed (rows added,
        a column set, a bond broken, the pipeline changed) and kept for later
        runs, so a run in many short calls pays for it once.
        """
        plan = self.plan(show=False)  # the tables are valid before anything reads them
        if isinstance(dt, str):
            if dt != "auto":
                raise ValueError(f"Scene.run: dt must be a number > 0 or 'auto', got {dt!r}")
            if not (isinstance(safety, (int, float)) and 0 < safety <= 1):
                raise ValueError(f"Scene.run: safety must be in (0, 1], got {safety!r}")
            from viscobond.engine.timestep import critical_timestep

            dt = safety * float(critical_timestep(self))
            insist = True  # below the estimate, which is below the known-unstable bound
        if dt is None and self.clock.dt > 0:
            dt = self.clock.dt  # go on with the step of the last run or the checkpoint
        if dt is None or isinstance(dt, bool) or not (
                isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"Scene.run: dt must be a finite number > 0, got {dt!r}")
        dt = float(dt)
        guard = Guard.of(guard)
        if checkpoint is None and checkpoint_every is not None:
            raise ValueError("Scene.run: checkpoint_every needs a checkpoint path")
        if checkpoint_every is not None and not (
                isinstance(checkpoint_every, (int, np.integer)) and checkpoint_every >= 1):
            raise ValueError(f"Scene.run: checkpoint_every must be an integer >= 1, "
                             f"got {checkpoint_every!r}")
        if not insist:
            self._refuse_unstable(dt)
        if (steps is None) == (until is None):
            raise ValueError("Scene.run: give exactly one of steps and until")
        if steps is None:
            if not math.isfinite(until) or until < self.time:
                raise ValueError(f"Scene.run: until must be >= the scene time "
                                 f"{self.time!r}, got {until!r}")
            steps = int(math.ceil((until - self.time) / dt * (1 - 1e-12)))
        if isinstance(steps, bool) or not (isinstance(steps, (int, np.integer)) and steps >= 0):
            raise ValueError(f"Scene.run: steps must be an integer >= 0, got {steps!r}")
        clock = self.clock
        if clock.dt != dt:
            clock.origin_step, clock.origin_time = clock.step, clock.time
        clock.dt = dt
        return Scheduler(self, plan, dt, guard, checkpoint, checkpoint_every, profile, progress,
                         compiled).run(steps)

    def _refuse_unstable(self, dt):
        """Raise ValueError if the bonds make ``dt`` certainly unstable."""
        from viscobond.engine.timestep import critical_timestep, unstable_step

        bonds = self.tables.get("bonds")
        key = (tuple((name, id(t), t.version) for name, t in self.tables.items()),
               -1 if bonds is None else int(np.count_nonzero(bonds.intact)),
               tuple(repr(s) for s in self.pipeline))
        if self._unstable is None or self._unstable[0] != key:
            try:
                self._unstable = key, unstable_step(self)
            except ValueError:
                self._unstable = key, None  # nothing known (no bonds, an unknown law)
        if self._unstable[1] is None:
            return
        bound, b, branch = self._unstable[1]
        if dt > bound:
            estimate = critical_timestep(self)
            raise ValueError(
                f"Scene.run: dt = {dt!r} s is unstable: bond {b} (particles {bonds.i[b]}-"
                f"{bonds.j[b]}) limits the step to {bound:.6g} s ({branch} branch), and the "
                f"scene's estimated critical step is {float(estimate):.6g} s ({estimate.branch} "
                f"branch, bond {estimate.bond}); use a smaller dt or dt='auto', or pass "
                f"insist=True to run anyway")

    @staticmethod
    def _results(active):
        data = [s.dataset for s in active if hasattr(s, "dataset")]
        if not data:
            return None
        return data[0] if len(data) == 1 else data
