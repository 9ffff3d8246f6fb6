"""Servo: stress-controlled loading by a plane wall, a triangle mesh or a
periodic cell."""

from __future__ import annotations

import math

import numpy as np

from viscobond.engine.pipeline import number
from viscobond.engine.system import System

_ENTITY = {"walls": "wall", "meshes": "mesh", "cell": "cell"}


class Ramp:
    """A target that goes linearly from ``start`` to ``end`` [Pa] over
    ``duration`` [s] from time ``begin`` [s] and stays there:
    ``start + (end - start) * clip((t - begin) / duration, 0, 1)``.

    >>> Ramp(0.0, 1e5, duration=2.0)(0.5)
    25000.0
    """

    def __init__(self, start, end, duration, begin=0.0):
        self.start, self.end = _finite("Ramp.start", start), _finite("Ramp.end", end)
        self.duration = _positive("Ramp.duration", duration)
        self.begin = _finite("Ramp.begin", begin)

    def __call__(self, time):
        share = min(max((time - self.begin) / self.duration, 0.0), 1.0)
        return self.start + (self.end - self.start) * share

    def __repr__(self):
        return (f"Ramp({self.start!r}, {self.end!r}, duration={self.duration!r}"
                f"{f', begin={self.begin!r}' if self.begin else ''})")


class Servo(System):
    """Drives the velocity of plane walls (``wall=``) or meshes (``mesh=``),
    or the strain rate of a periodic cell (``cell=``), so that the stress
    they feel follows ``target``: a proportional velocity servo.

    The stress of a row is its compressive normal stress, the force of the
    particles on it (``walls.force``, ``meshes.force``) against the unit
    ``normal`` pointing from it into the sample (a wall's own normal by
    default; give it for a mesh) over ``area`` [m^2]::

        sigma = -F . normal / area                     (> 0 in compression)
        u = clip(gain (target(t) - sigma), -max_speed, max_speed)
        velocity <- velocity - (velocity . normal) normal + u normal

    so the row advances into the sample at speed u while the stress is
    short of the target, and backs off when it is above; the velocity
    components across ``normal`` are left as they are. WallMotion
    (MeshMotion) then moves the row over the step: it must run
    (``driven=True``, which :func:`engine.default_pipeline` sets when given
    ``servos=``), and the servo must come after ContactForce (the pipeline
    check says so otherwise).

    Stability. Let k [N/m] be the stiffness the row pushes against,
    dF/dx at fixed particles: the summed normal stiffness of its contacts
    (``LinearSpringDashpot``: k_n each; Hertz: 2 E* sqrt(r d) = 3/2 F / d).
    Over one step the row advances u dt, so the stress error
    e = target - sigma obeys, for a constant target and particles that do
    not move,

        e_{n+1} = e_n - (k / area) u dt = (1 - q) e_n,    q = dt gain k / area,

    which converges if and only if 0 < q < 2: ``dt gain k / area < 2``.
    For q <= 1 it converges monotonically (no overshoot), at q = 1 in one
    step; the error falls by e^-1 every -1 / ln|1 - q| steps (its settling
    time). A contact dashpot c [N s/m] feels the row's speed of the step
    before: e_{n+1} = (1 - q - b) e_n + b e_{n-1}, b = gain c / area,
    stable for q + 2 b < 2 and b < 1 (Jury's test of its characteristic
    polynomial). Where the sample's own response (its lowest period T0) is slower
    than the servo, the particles' motion drives e too: keep the servo's
    time constant dt / q well below T0 (it is, for q ~ 0.1 to 1), and damp
    the sample (LocalDamping) for a quiet stress. While the velocity is at
    its limit the row moves at ``max_speed`` and e falls linearly.
    Against a sample that creeps at speed v (a Maxwell sample under a dead
    load) the proportional servo lags by e = v / gain: choose the gain so
    that v / (gain target) is below the tolerance.

    The periodic cell (``cell=`` an axis, 0, 1, 2 or "x", "y", "z"): the
    stress is the cell's Love-Weber mean stress component sigma_aa
    (``cell.stress``, **tension positive**, written by
    :class:`systems.periodic.CellStress`, which must run before the servo;
    :func:`engine.default_pipeline` puts it there), and the servo sets the
    cell's stretching rate along the axis, the other components of the
    velocity gradient left as they are::

        L_aa = clip(gain (target(t) - sigma_aa), -max_speed, max_speed)

    (``gain`` [s-1 Pa-1], ``max_speed`` the limit of the strain rate
    [1/s]; no ``area``). PeriodicLeapfrog carries the change of L into the
    particles' velocities at once (the affine field), so a homogeneous
    sample answers in the same step: with M = d sigma_aa / d eps_aa the
    sample's instantaneous axial modulus at fixed lateral strain (a simple
    cubic bonded lattice of spacing d along a bond axis: M = E A / (L_init d),
    A the bond's section), e_{n+1} = (1 - q) e_n with q = dt gain M: stable
    for 0 < q < 2, monotone for q <= 1, settling in -1 / ln|1 - q| steps.
    Against a Maxwell sample creeping at the rate eps' = sigma / (M tau)
    (tau = eta / E) the servo lags by e = eps' / gain, the relative error
    e / sigma = 1 / (gain M tau) = dt / (q tau): keep tau / dt well above
    1 / (q tol).

    Parameters
    ----------
    target : float, callable or Ramp
        The stress [Pa]: a constant, or a function of the time [s] (a
        :class:`Ramp`; a module-level function for the pipeline to pickle
        in checkpoints).
    area : float
        [m^2], > 0 (walls and meshes; none for the cell).
    gain : float
        [m s-1 Pa-1] (the cell: [s-1 Pa-1]), > 0.
    max_speed : float
        The velocity limit [m/s] (the cell: the strain-rate limit [1/s]),
        > 0 (inf: none).
    wall, mesh : int or sequence of int
        The rows driven (one of wall, mesh and cell).
    cell : int or str
        The axis of the periodic cell driven: 0, 1, 2 or "x", "y", "z".
    normal : 3-vector, optional
        The direction from the rows into the sample (default: each wall's
        normal; required for meshes).

    >>> Servo(1e5, area=1e-4, gain=1e-6, max_speed=0.1, wall=1)
    Servo(100000.0, area=0.0001, gain=1e-06, max_speed=0.1, wall=[1])
    >>> Servo(1e5, gain=1e-3, max_speed=10.0, cell="z")
    Servo(100000.0, gain=0.001, max_speed=10.0, cell='z')
    """

    axis = None  # (instances pickled before the cell existed)

    def __init__(self, target, area=None, gain=None, max_speed=None, wall=None, mesh=None,
                 normal=None, trigger=None, cell=None):
        super().__init__(trigger)
        if callable(target):
            self.target = target
        else:
            self.target = _finite("Servo.target", target)
        if gain is None or max_speed is None:
            raise TypeError("Servo: gain= and max_speed= are required")
        self.gain = _positive("Servo.gain", gain)
        self.max_speed = number("Servo.max_speed", max_speed)
        if not self.max_speed > 0 or math.isnan(self.max_speed):
            raise ValueError(f"Servo.max_speed: must be > 0 (inf allowed), got {max_speed!r}")
        if sum(x is not None for x in (wall, mesh, cell)) != 1:
            raise ValueError("Servo: give exactly one of wall= and mesh= (or cell= for a "
                             "periodic cell)")
        if cell is not None:
            if area is not None:
                raise ValueError(f"Servo.area: the cell's stress needs no area, got {area!r}")
            if normal is not None:
                raise ValueError(f"Servo.normal: the cell is driven along its axis, got "
                                 f"{normal!r}")
            if cell in ("x", "y", "z"):
                self.axis = "xyz".index(cell)
            elif isinstance(cell, (int, np.integer)) and not isinstance(cell, bool) \
                    and 0 <= cell <= 2:
                self.axis = int(cell)
            else:
                raise ValueError(f"Servo.cell: expected an axis 0, 1, 2 or 'x', 'y', 'z', got "
                                 f"{cell!r}")
            self._cell_name = cell
            self.table, self.area, self.normal = "cell", None, None
            self.rows = np.zeros(1, dtype=np.int64)
            self.requires = ("cell",)
            self.reads = ("cell.stress", "cell.velocity_gradient")
            self.writes = ("cell.velocity_gradient",)
            return
        self.area = _positive("Servo.area", area)
        self.table = "walls" if mesh is None else "meshes"
        where = "Servo.wall" if mesh is None else "Servo.mesh"
        rows = np.atleast_1d(np.asarray(wall if mesh is None else mesh))
        if (rows.ndim != 1 or not rows.size or rows.dtype.kind not in "iu"
                or rows.min() < 0 or len(set(rows.tolist())) != rows.size):
            raise ValueError(f"{where}: expected distinct row indices >= 0, got "
                             f"{wall if mesh is None else mesh!r}")
        self.rows = rows.astype(np.int64)
        if normal is None:
            if mesh is not None:
                raise ValueError("Servo.normal: a mesh has no normal of its own; give the "
                                 "unit vector from the mesh into the sample")
            self.normal = None
        else:
            n = np.asarray(normal, dtype=np.float64)
            size = float(np.linalg.norm(n)) if n.shape == (3,) else math.nan
            if not (math.isfinite(size) and size > 0):
                raise ValueError(f"Servo.normal: expected a finite non-zero 3-vector, got "
                                 f"{normal!r}")
            self.normal = n / size
        t = self.table
        self.requires = (t,)
        self.reads = (f"{t}.force", f"{t}.velocity",
                      *(("walls.normal",) if t == "walls" and self.normal is None else ()))
        self.writes = (f"{t}.velocity",)

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        if reason is None and self.rows.max() >= len(tables[self.table]):
            raise ValueError(f"Servo.{_ENTITY[self.table]}: row {int(self.rows.max())}, but "
                             f"the {self.table} table has only rows "
                             f"0..{len(tables[self.table]) - 1}")
        if reason is None:
            self.stress_target(0.0)  # a target function that fails, fails now
        return reason

    def stress_target(self, time) -> float:
        """The target stress [Pa] at ``time`` [s]; ValueError unless finite."""
        value = self.target(time) if callable(self.target) else self.target
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"Servo.target: expected a number at t = {time!r} s, got "
                             f"{value!r}") from None
        if not math.isfinite(value):
            raise ValueError(f"Servo.target: not finite at t = {time!r} s: {value!r}")
        return value

    def stress(self, table) -> np.ndarray:
        """The compressive normal stress [Pa] of the driven rows of ``table``
        (the walls or meshes table, or a view of it) from its ``force``; for
        the cell, its stress sigma_aa (tension positive), shape (1,)."""
        if self.axis is not None:
            return table.stress[:1, self.axis, self.axis].copy()
        normal = self._normals(table)
        return -np.einsum("ij,ij->i", table.force[self.rows], normal) / self.area

    def _normals(self, table):
        if self.normal is None:
            return table.normal[self.rows]
        return np.broadcast_to(self.normal, (self.rows.size, 3))

    def run(self, view):
        table = getattr(view, self.table)
        if self.axis is not None:
            a = self.axis
            error = self.stress_target(view.time) - table.stress[0, a, a]
            table.velocity_gradient[0, a, a] = min(max(self.gain * error, -self.max_speed),
                                                   self.max_speed)
            return
        normal = self._normals(table)
        error = self.stress_target(view.time) - self.stress(table)
        speed = np.clip(self.gain * error, -self.max_speed, self.max_speed)
        v = table.velocity[self.rows]
        along = np.einsum("ij,ij->i", v, normal)
        table.velocity[self.rows] = v + (speed - along)[:, None] * normal

    def __repr__(self):
        if self.axis is not None:
            return (f"Servo({self.target!r}, gain={self.gain!r}, max_speed={self.max_speed!r}, "
                    f"cell={self._cell_name!r})")
        rows = self.rows.tolist()
        extra = "" if self.normal is None else f", normal={self.normal.tolist()}"
        return (f"Servo({self.target!r}, area={self.area!r}, gain={self.gain!r}, "
                f"max_speed={self.max_speed!r}, {_ENTITY[self.table]}={rows}{extra})")


def _finite(where, value):
    x = number(where, value)
    if not math.isfinite(x):
        raise ValueError(f"{where}: must be finite, got {value!r}")
    return x


def _positive(where, value):
    x = number(where, value)
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{where}: must be finite and > 0, got {value!r}")
    return x
