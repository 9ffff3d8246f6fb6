"""Recorder: samples chosen columns into an xarray Dataset (and NetCDF)."""

from __future__ import annotations

import os

from viscobond.components import Bonds, Particles
from viscobond.components.contacts import Walls
from viscobond.engine.checkpoint import package_version
from viscobond.engine.records import (ENTITY_DIM, NetCDFStream, build_dataset, variable_attrs,
                            variable_dims)
from viscobond.engine.system import System
from viscobond.engine.triggers import Trigger, every

_SCHEMAS = {"particles": Particles, "bonds": Bonds, "walls": Walls}
#: Columns recorded once per bond (their latest value), not per sample.
_UNTIMED = {"bonds.broken_time"}


def _resolve(name: str) -> str:
    """A plain column name is looked up in particles and bonds; wall columns
    (and names in both) are written with their table, as "walls.force"."""
    if "." in name:
        return name
    owners = [t for t in ("particles", "bonds")
              if any(c.name == name for c in _SCHEMAS[t].schema)]
    if len(owners) != 1:
        raise ValueError(
            f"Recorder: column {name!r} is "
            + (f"in both {' and '.join(owners)}; write {owners[0]}.{name}" if owners
               else "in neither particles nor bonds (wall columns read walls.NAME, columns a "
                    "law adds to the bonds bonds.NAME)")
        )
    return f"{owners[0]}.{name}"


class Recorder(System):
    """Sample columns on a trigger into an ``xarray.Dataset``.

    Dims are (time, particle, xyz) and (time, bond, xyz); ``broken_time`` is
    (bond,) with its latest value. Variables take their column's name; wall
    columns (and a second column of a name already used) are named by entity
    and column: "walls.force" is recorded as ``wall_force`` (time, wall, xyz).
    Variables carry CF ``units`` and ``long_name`` from the schemas; attrs
    carry the run metadata (dt, the pipeline plan, the package version, the
    seed). With ``path`` every sample is appended to a NetCDF4 file (an
    unlimited ``time`` dimension) and synced to it at once, so a run that is
    killed, even with SIGKILL, leaves a file that reads back (``xr.open_dataset``)
    as ``dataset`` did after its last sample; a sync costs less than the
    sample's own writes. Without ``path`` nothing touches a file. The samples
    of repeated ``Scene.run`` calls are concatenated.

    A checkpoint (:meth:`engine.Scene.save`) holds the samples so far; a
    Recorder restored from one rewrites its file with them at its first run
    (written aside, then renamed over ``path``), dropping whatever a killed
    run appended after the checkpoint, and appends from there.

    A Recorder placed after the forces and before the integrator (where
    :func:`engine.default_pipeline` puts it) sees positions and forces of the
    same instant, and the leapfrog velocity of half a step earlier.

    Parameters
    ----------
    trigger : Trigger
        When to sample (default every step).
    *columns : str
        Column names ("position", "force_normal", or "particles.radius" where
        a name is in both tables).
    path : str or PathLike, optional
        NetCDF file to stream to.

    Examples
    --------
    >>> from viscobond.engine import every
    >>> Recorder(every(100), "position", "force_normal").reads
    ('particles.position', 'bonds.force_normal')
    """

    def __init__(self, trigger: Trigger | None = None, *columns: str, path=None):
        super().__init__(every(1) if trigger is None else trigger)
        if not columns:
            raise ValueError("Recorder: name at least one column to record")
        self.reads = tuple(dict.fromkeys(_resolve(c) for c in columns))
        self.requires = tuple(dict.fromkeys(r.split(".")[0] for r in self.reads))
        # variables are named by their column ("position"); a wall column, or
        # a second column of the same name, by entity and column ("wall_force")
        self._columns = []
        for ref in self.reads:
            table, column = ref.split(".")
            taken = {v for v, _, _ in self._columns}
            plain = table in ("particles", "bonds") and column not in taken
            self._columns.append((column if plain else f"{ENTITY_DIM[table]}_{column}", table,
                                  column))
        self.path = path
        self._stream = None
        self._variables = None

    def skip_reason(self, tables):
        for t in self.requires:
            if t not in tables:
                return f"no {t} table"
        return None

    def __repr__(self):
        cols = ", ".join(repr(r.split(".")[1]) for r in self.reads)
        return f"Recorder({cols}{', path=' + repr(str(self.path)) if self.path else ''})"

    def start(self, scene, plan):
        tables = scene.tables
        sizes = {"xyz": 3, "xyz_": 3}
        variables = {}
        for var, t, name in self._columns:
            column = tables[t].column(name)
            sizes[ENTITY_DIM[t]] = len(tables[t])
            variables[var] = (variable_dims(t, column), column.dtype, variable_attrs(column),
                              f"{t}.{name}" not in _UNTIMED)
        if self._variables is None:
            self._variables, self._sizes = variables, sizes
            self._times, self._steps = [], []
            # untimed columns hold their latest value from the start
            self._samples = {var: [] if variables[var][3] else tables[t]._data[name].copy()
                             for var, t, name in self._columns}
        elif (variables, sizes) != (self._variables, self._sizes):
            raise ValueError("Recorder: the recorded tables changed size between runs; "
                             "use a new Recorder")
        self._attrs = {
            "dt": scene.clock.dt,
            "plan": str(plan),
            "viscobond_version": package_version(),
            "seed": scene.seed,
        }
        if self.path is not None:
            if self._stream is None:
                self._stream = NetCDFStream(self.path, variables, sizes, self._attrs)
                if self._times:  # restored from a checkpoint
                    self._rewrite()
            self._stream.attrs = self._attrs
            self._stream.open()

    def _rewrite(self):
        """Write the samples held to a new file at ``path`` (aside, then renamed)."""
        path = os.fspath(self.path)
        part = NetCDFStream(f"{path}.part", self._variables, self._sizes, self._attrs)
        try:
            part.open()
            for k, (time, step) in enumerate(zip(self._times, self._steps)):
                part.append(time, step, {var: self._samples[var][k] if timed
                                         else self._samples[var]
                                         for var, (_, _, _, timed) in self._variables.items()})
            part.close()
            os.replace(part.path, path)
        except BaseException:
            part.close()
            if os.path.exists(part.path):
                os.remove(part.path)
            raise
        self._stream.count = part.count

    def __getstate__(self):
        # the open file is not state: a restored Recorder rewrites it (start)
        return {**self.__dict__, "_stream": None}

    def run(self, view):
        values = {}
        for var, t, name in self._columns:
            a = getattr(getattr(view, t), name).copy()
            values[var] = a
            if self._variables[var][3]:
                self._samples[var].append(a)
            else:
                self._samples[var] = a
        self._times.append(view.time)
        self._steps.append(view.step)
        if self._stream is not None:
            self._stream.append(view.time, view.step, values)

    def stop(self, scene):
        if self._stream is not None:
            self._stream.close()

    @property
    def dataset(self):
        """The samples so far, as an ``xarray.Dataset`` (None before any run)."""
        if self._variables is None:
            return None
        return build_dataset(self._variables, self._sizes, self._times, self._steps,
                             self._samples,
                             self._attrs)
