"""The Scheduler: runs a checked plan's systems step by step, or many steps in
one compiled call where nothing needs Python.

One :meth:`Scheduler.run`, exactly::

    for system in plan.active: system.start(scene, plan)
    k = 0
    while k < steps:
        m = steps to the next event needing Python (at least 0): a Python
            system firing, a checkpoint, a guard check with strain or speed bounds
        if compiled and m > 0:
            stretch(m)                      # engine.stretch: the steps k+1 .. k+m in
            k += m                          # one call, the same bits; it checks the
                                            # finite values every guard.every steps;
                                            # a kernel may hand its step to Python
                                            # (kernel_failed True): that step goes on
                                            # from Python and the stretch ends there
        else:
            k += 1; python_step(k)          # the reference path
        if step % guard.every == 0: guard.check(state)
        if step % checkpoint_every == 0: guard.check(state); save(checkpoint)
    if checkpoint: guard.check(state)
    for system in plan.active: system.stop(scene)   # also on errors
    if checkpoint: save(checkpoint)

where ``python_step(k)`` is one pass of the body of the loop that
:meth:`engine.Scene.run`'s docstring writes out: zero the accumulators, run in
list order the systems whose triggers fire (rebuilding the views after a table
changed size), advance the clock at the integrator. A stretch is that body
compiled over the systems' step kernels (:meth:`engine.System.step_kernel`) and
looped. It needs every running system to be either compiled with the trigger
``always`` or a Python system whose trigger does not fire in the stretch (a
Recorder between its samples); a running Python system with the trigger
``always``, ``compiled=False`` or ``profile=True`` leaves every step to
``python_step``.
"""

from __future__ import annotations

import math
import sys
from time import perf_counter

from tqdm.auto import tqdm

from viscobond.engine.guard import likely_cause
from viscobond.engine.stretch import compose
from viscobond.engine.system import NonFiniteError, System, View
from viscobond.engine.triggers import always

#: the most steps one stretch runs (the progress bar moves between them)
STRETCH_MAX = 100_000


def has_kernel(system) -> bool:
    """Whether the system offers a compiled step: its class does, and the
    scene does not rule it out (``compiled_step`` False, which a system sets
    in ``skip_reason`` where its compiled step does not cover the scene)."""
    return (type(system).step_kernel is not System.step_kernel
            and getattr(system, "compiled_step", True))


class Scheduler:
    """The run loop of :meth:`engine.Scene.run` (see the module docstring)."""

    def __init__(self, scene, plan, dt, guard, checkpoint, checkpoint_every, profile,
                 progress, compiled):
        self.scene, self.active, self.plan = scene, plan.active, plan
        self.dt, self.guard, self.checkpoint = dt, guard, checkpoint
        self.saves = checkpoint_every or 0
        self.every = guard.every if guard is not None else 0
        self.profile, self.progress = profile, progress
        self.tables = list(scene.tables.values())
        self.clock = scene.clock
        self.spent = [0.0] * (len(self.active) + 1)
        #: what the run did: compiled calls, the steps they ran, steps run from Python
        self.counts = {"stretches": 0, "compiled_steps": 0, "python_steps": 0}
        self.bind()
        compiled_ok = compiled and not profile
        # systems with a compiled step running on every step; the others run from Python
        self.kernels = [compiled_ok and s.trigger is always and has_kernel(s)
                        for s in self.active]
        # the guard's finite check runs inside the loop; its bounds need Python
        self.guard_inside = guard is not None and not (
            math.isfinite(guard.max_strain) or math.isfinite(guard.max_speed))
        python = [s for s, k in zip(self.active, self.kernels) if not k]
        self.compiled = compiled_ok and all(s.trigger is not always and not s.advances_time
                                            for s in python)
        advancing = [s.advances_time for s in self.active]
        # the step index each system sees in loop iteration k: s0 + k - 1 before the
        # first integrator, s0 + k after it
        first = advancing.index(True) if any(advancing) else len(self.active)
        self.after = [n > first for n in range(len(self.active))]

    def bind(self, changed=None):
        """Views, accumulator arrays and table versions of the tables as they
        are; ``changed``: only the tables of these names changed since the
        last bind (the views take those afresh)."""
        if changed is None:
            self.views = [View(s, self.scene.tables, self.clock) for s in self.active]
        else:
            for v in self.views:
                v.rebind(self.scene.tables, changed)
        self.accumulators = [t._data[c.name] for t in self.tables for c in t.schema
                             if c.accumulator]
        self.versions = [t.version for t in self.tables]
        self.guarded = ([self.scene.tables[t]._data[c]
                         for t, c in self.guard.columns(self.active, self.scene.tables)]
                        if self.guard is not None else [])
        self._stretch = None

    def advance(self, step):
        clock = self.clock
        clock.step, clock.time, clock.last_dt = (
            step, clock.origin_time + (step - clock.origin_step) * self.dt, self.dt)

    # -- the reference path ------------------------------------------------------------
    def python_step(self, start=0):
        """One step from Python; ``start`` > 0: the rest of a step whose
        systems before ``start`` ran compiled (in a stretch, the accumulators
        zeroed and the clock advanced if an integrator was among them)."""
        clock, dt, profile, spent = self.clock, self.dt, self.profile, self.spent
        if profile:
            tick = perf_counter()
        if start == 0:
            for a in self.accumulators:
                a.fill(0.0)
        if profile:
            spent[0] += perf_counter() - tick
        moved = any(s.advances_time for s in self.active[:start])
        for n, s in enumerate(self.active[start:], start):
            if s.trigger(clock.step, clock.time, dt):
                if profile:
                    tick = perf_counter()
                s.run(self.views[n])
                if profile:
                    spent[n + 1] += perf_counter() - tick
                if s.restructures and [t.version for t in self.tables] != self.versions:
                    self.bind({name for name, t, v in zip(self.scene.tables, self.tables,
                                                          self.versions) if t.version != v})
            if s.advances_time and not moved:
                self.advance(clock.step + 1)
                moved = True
        if not moved:
            self.advance(clock.step + 1)

    # -- stretches ---------------------------------------------------------------------
    def stretch_length(self, left):
        """Steps from the next one on that run with no Python system firing,
        ending at the first checkpoint (or guard check, when the guard's
        bounds need Python), at most ``left``."""
        s0, dt, clock = self.clock.step, self.dt, self.clock
        limit = min(left, STRETCH_MAX)
        for boundary in (0 if self.guard_inside else self.every, self.saves):
            if boundary:
                limit = min(limit, boundary - s0 % boundary)
        python = [(s.trigger, 0 if after else 1)
                  for s, compiled, after in zip(self.active, self.kernels, self.after)
                  if not compiled]
        if not python:
            return limit
        origin, t0 = clock.origin_step, clock.origin_time
        for k in range(1, limit + 1):  # iteration k sees step s0 + k (after) or s0 + k - 1
            for trigger, before in python:
                seen = s0 + k - before
                if trigger(seen, t0 + (seen - origin) * dt, dt):
                    return k - 1
        return limit

    def run_stretch(self, m):
        """Steps the next ``m`` steps in one compiled call."""
        if self._stretch is None:
            kernels, args = [], []
            for s, v, compiled in zip(self.active, self.views, self.kernels):
                if compiled:
                    kernel, a = s.step_kernel(v)
                    kernels.append((kernel, len(a), s.advances_time))
                    args += a
            guarded = self.guarded if self.guard_inside else []
            function = compose([k for k, _, _ in kernels], [c for _, c, _ in kernels],
                               [a for _, _, a in kernels], len(self.accumulators),
                               len(guarded))
            owners = [n for n, c in enumerate(self.kernels) if c]
            self._stretch = (function, (self.every if self.guard_inside else 0,
                                        *self.accumulators, *guarded, *args), owners)
        function, args, owners = self._stretch
        clock = self.clock
        done, failed, status, step, time, last_dt = function(
            m, clock.step, clock.origin_step, clock.origin_time, clock.time, self.dt,
            clock.last_dt, *args)
        clock.step, clock.time, clock.last_dt = int(step), float(time), float(last_dt)
        self.counts["stretches"] += 1
        self.counts["compiled_steps"] += int(done)
        if failed == -2:  # the guard's finite check failed: it says where
            self.inspect()
        if failed >= 0:
            n = owners[failed]
            if self.active[n].kernel_failed(self.views[n], int(status)):
                # the system asks for its Python run() on this step: the step goes
                # on from Python, and the next stretch takes the tables afresh
                self.python_step(start=n)
                self.counts["python_steps"] += 1
                self._stretch = None
                return int(done) + 1
        return int(done)

    # -- the run -----------------------------------------------------------------------
    def run(self, steps):
        scene, clock = self.scene, self.clock
        bar = tqdm(total=steps, disable=(not sys.stderr.isatty() or steps < 10_000)
                   if self.progress is None else not self.progress, unit="step", leave=False)
        particles = scene.tables.get("particles")
        started_at = None if particles is None else particles.position.copy()  # a diagnosis
        inspect = self.inspect
        self.start_step = clock.step
        if self.guard is not None:
            self.guard_columns = self.guard.columns(self.active, scene.tables)
            self.strained = "bonds" in scene.tables and any(
                ref.startswith("bonds.force_") for s in self.active for ref in s.writes)
        started = []
        try:
            for s in self.active:
                s.start(scene, self.plan)
                started.append(s)
            if self.compiled:  # start() may have built what the kernels take
                self._stretch = None
            k = shown = 0
            chunk = max(1, steps // 200)
            while k < steps:
                m = self.stretch_length(steps - k) if self.compiled else 0
                if m > 0:
                    k += self.run_stretch(m)
                else:
                    k += 1
                    self.python_step()
                    self.counts["python_steps"] += 1
                if self.every and clock.step % self.every == 0:
                    inspect()
                if self.saves and clock.step % self.saves == 0 and k < steps:
                    if not (self.every and clock.step % self.every == 0):
                        inspect()
                    scene.save(self.checkpoint)
                if k - shown >= chunk or k == steps:
                    bar.update(k - shown)
                    shown = k
            if self.checkpoint is not None and not (self.every and clock.step % self.every == 0):
                inspect()  # the state of the final checkpoint
        except NonFiniteError as err:
            for s in started:
                s.stop(scene)
            started = []
            err.dataset = scene._results(self.active)
            err.args = (f"{err}; likely cause: "
                        f"{likely_cause(scene, self.dt, started_at, err.table, err.row)}",
                        *err.args[1:])
            raise
        finally:
            for s in started:
                s.stop(scene)
            bar.close()
            scene.run_counts = dict(self.counts)
            if self.profile:
                scene.timings = dict(zip(["accumulators", *map(repr, self.active)], self.spent))
        if self.checkpoint is not None:
            scene.save(self.checkpoint)
        return scene._results(self.active)

    def inspect(self):
        """The guard's check of the state (a no-op without a guard)."""
        guard, scene, clock = self.guard, self.scene, self.clock
        if guard is None:
            return
        guard.check(scene.tables, self.guard_columns, self.strained, clock, self.since())

    def since(self) -> str:
        """What the guard's message says of the last check before this step:
        checks happen at the multiples of ``every`` and at checkpoints."""
        step, start = self.clock.step, self.start_step
        last = [(step - 1) // b * b for b in (self.every, self.saves) if b]
        last = max(last, default=start)
        if last <= start:
            return f"no check since the run started at step {start}"
        return f"the check at step {last} passed"
