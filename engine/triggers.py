"""Triggers: values that say on which steps a system runs.

A trigger is called with the step index and the time of the state a system
sees and answers True or False. Triggers combine with ``&`` and ``|``.

Examples
--------
>>> t = every(10) | at_steps(3)
>>> [k for k in range(25) if t(k, 0.0, 1.0)]
[0, 3, 10, 20]
>>> [k for k in range(8) if every_time(2.5)(k, k * 1.0, 1.0)]
[0, 3, 5]
"""

from __future__ import annotations

import math


class Trigger:
    """Base class: subclasses implement ``__call__(step, time, dt) -> bool``."""

    def __call__(self, step: int, time: float, dt: float) -> bool:
        raise NotImplementedError

    def __and__(self, other: "Trigger") -> "Trigger":
        return _Combined(self, other, all, "&")

    def __or__(self, other: "Trigger") -> "Trigger":
        return _Combined(self, other, any, "|")


class _Combined(Trigger):
    def __init__(self, a, b, how, symbol):
        self.a, self.b, self.how, self.symbol = a, b, how, symbol

    def __call__(self, step, time, dt):
        return self.how((self.a(step, time, dt), self.b(step, time, dt)))

    def __repr__(self):
        return f"({self.a!r} {self.symbol} {self.b!r})"


class every(Trigger):
    """Every ``n``-th step, starting with step 0."""

    def __init__(self, n: int):
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"every: n must be an integer >= 1, got {n!r}")
        self.n = n

    def __call__(self, step, time, dt):
        return step % self.n == 0

    def __repr__(self):
        return f"every({self.n})"


class every_time(Trigger):
    """The first step at or after each multiple of ``interval`` seconds."""

    def __init__(self, interval: float):
        if not (interval > 0 and math.isfinite(interval)):
            raise ValueError(f"every_time: interval must be finite and > 0, got {interval!r}")
        self.interval = interval

    def __call__(self, step, time, dt):
        # a multiple k * interval lies in (time - dt, time]; the relative slack
        # absorbs round-off in time = step * dt
        slack = 1e-9 * dt
        return step == 0 or math.floor((time + slack) / self.interval) > math.floor(
            (time - dt + slack) / self.interval
        )

    def __repr__(self):
        return f"every_time({self.interval!r})"


class at_steps(Trigger):
    """Exactly the listed steps."""

    def __init__(self, *steps: int):
        self.steps = frozenset(int(s) for s in steps)

    def __call__(self, step, time, dt):
        return step in self.steps

    def __repr__(self):
        return f"at_steps({', '.join(map(str, sorted(self.steps)))})"


class _Always(Trigger):
    def __call__(self, step, time, dt):
        return True

    def __repr__(self):
        return "always"


#: The trigger of systems that run on every step.
always = _Always()
