"""Checkpoints: the whole state of a Scene in one NetCDF file, written atomically.

Layout (NetCDF4, readable with xarray: ``xr.open_dataset(path, group="bonds")``)::

    /                      attrs: viscobond_checkpoint (format), viscobond_version,
                           tables (their names, in order), seed, and the clock:
                           step, time, dt, last_dt, origin_step, origin_time
      pipeline(pipeline_bytes) uint8   the pickled pipeline (see below)
    /<table>               one group per table; attrs: class ("module:name"),
                           rows, version, stored, initialised (column names)
      <column>(<entity>, xyz...)       every stored column, dtype and bits as in
                                       memory (bool as uint8 with dtype="bool")
      extras(extras_bytes) uint8       pickled instance attributes of the table
                                       other than its columns (a Verlet list's
                                       last build), when it has any

Lazy columns not in memory are not written: they are at their default, and a
loaded table allocates them on first use, as the original would.

The pipeline is pickled: its systems with their options, bond and contact
laws, triggers, and whatever a system keeps between runs (a Recorder's
samples; state derived in ``start()``, like the fused bond pass's blocks,
is rebuilt there). Pickling restores every option exactly where a rebuild
from ``repr`` would need every repr to round-trip; the price is pickle's:
load only checkpoints you trust (loading runs code named in the file), and
the systems' classes must be importable under the same names (a system
defined in a script's ``__main__`` loads only where ``__main__`` defines it).

Writing goes to ``<path>.part`` in the same folder, which is fsynced and then
renamed over ``path`` (``os.replace``, atomic), and the folder is fsynced: a
crash mid-write leaves the previous checkpoint intact.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import io
import os
import pickle
from importlib import metadata

import netCDF4
import numpy as np

from viscobond.engine.records import ROWS
from viscobond.engine.system import Clock
from viscobond.engine.triggers import always

#: Version of the checkpoint layout; load refuses others.
FORMAT = 1
#: Attributes every Table instance has; the others are saved as its extras.
_TABLE_ATTRS = {"_columns", "_data", "initialised", "version"}


class CheckpointError(ValueError):
    """A file that is not a checkpoint this version can load."""


def save(scene, path) -> None:
    """Write the full state of ``scene`` to ``path`` (atomically: see the module)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    part = f"{path}.part"
    try:
        _write(scene, part)
        with open(part, "rb") as f:
            os.fsync(f.fileno())
        os.replace(part, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(part)
        raise
    # the rename itself survives a power cut once the folder is synced; some
    # file systems cannot sync a folder, and the checkpoint is complete anyway
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def load(path):
    """The Scene saved in ``path`` by :func:`save`.

    Raises
    ------
    FileNotFoundError
        No file ``path`` (the message names it).
    CheckpointError
        ``path`` is not a checkpoint this version loads: not a NetCDF file,
        a NetCDF file that is not a viscobond checkpoint (a Recorder's
        output, say), another format, or a damaged checkpoint; the message
        names the file and what is wrong.
    """
    from viscobond.engine.scene import Scene

    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(errno.ENOENT, "Scene.load: no such checkpoint file", path)
    if os.path.isdir(path):
        raise CheckpointError(f"{path}: a folder, not a checkpoint file")
    try:
        nc = netCDF4.Dataset(path)
    except OSError as exc:
        if isinstance(exc, (FileNotFoundError, PermissionError)):
            raise
        raise CheckpointError(f"{path}: not a viscobond checkpoint: not a readable "
                              f"NetCDF4 file ({exc.strerror or exc}); checkpoints are written by "
                              f"Scene.save or Scene.run(checkpoint=...)") from exc
    with nc:
        nc.set_auto_mask(False)
        attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
        _check_format(path, attrs, nc)
        try:
            tables = [_read_table(nc.groups[name], path) for name in _names(attrs["tables"])]
            pipeline = _loads(_bytes(nc["pipeline"]), f"{path}: the pipeline")
            seed = attrs["seed"]
            clock = {name: attrs[name] for name in Clock.__slots__}
        except (KeyError, IndexError, AttributeError) as exc:
            raise CheckpointError(f"{path}: a damaged or incomplete viscobond checkpoint: "
                                  f"{_missing(exc)} is missing") from exc
    scene = Scene(pipeline=pipeline, seed=None if isinstance(seed, str) else int(seed))
    for table in tables:
        scene.add(table)
    for name in scene.clock.__slots__:
        kind = int if name in ("step", "origin_step") else float
        setattr(scene.clock, name, kind(clock[name]))
    return scene


def _check_format(path, attrs, nc):
    """CheckpointError unless the root attributes are those of a checkpoint
    of this format."""
    found = attrs.get("viscobond_checkpoint")
    if found is None:
        what = ("a viscobond Recorder's output (samples of a run)"
                if "position" in nc.variables or "plan" in attrs or "viscobond_version" in attrs
                else "a NetCDF file")
        raise CheckpointError(f"{path}: not a viscobond checkpoint: {what} without the "
                              f"viscobond_checkpoint attribute; checkpoints are written by "
                              f"Scene.save or Scene.run(checkpoint=...)")
    if found != FORMAT:
        raise CheckpointError(f"{path}: a viscobond checkpoint of format {found} "
                              f"(attribute viscobond_checkpoint); this version loads format "
                              f"{FORMAT} only")


def _missing(exc):
    """What a KeyError, IndexError or AttributeError of reading says is missing."""
    if isinstance(exc, KeyError) and exc.args:
        return repr(exc.args[0])
    return str(exc) or type(exc).__name__


# -- writing -------------------------------------------------------------------

def _write(scene, path):
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        nc.setncatts({"viscobond_checkpoint": FORMAT, "viscobond_version": package_version(),
                      "tables": " ".join(scene.tables),
                      "seed": "none" if scene.seed is None else int(scene.seed),
                      **scene.clock.state()})
        for name, table in scene.tables.items():
            _write_table(nc.createGroup(name), table)
        _write_bytes(nc, "pipeline", _dumps(scene.pipeline))
        nc["pipeline"].setncatts({
            "long_name": "the pipeline, pickled (load only trusted files)",
            "systems": "\n".join(repr(s) for s in scene.pipeline)})


def _write_table(group, table):
    kind = type(table)
    group.setncatts({"class": f"{kind.__module__}:{kind.__qualname__}", "rows": len(table),
                     "version": int(table.version), "stored": " ".join(table.stored),
                     "initialised": " ".join(c.name for c in table.schema
                                             if c.name in table.initialised)})
    rows = ROWS.get(table.name, table.name)
    group.createDimension(rows, len(table))
    for name in table.stored:
        column = table.column(name)
        a = table._data[name]
        dims = (rows, *_shape_dims(group, a.shape[1:]))
        is_bool = a.dtype == np.bool_
        v = group.createVariable(name, "u1" if is_bool else a.dtype, dims, fill_value=False)
        v.setncatts({"units": column.unit, "long_name": column.doc,
                     **({"dtype": "bool"} if is_bool else {})})
        if len(a):
            v[...] = a.view(np.uint8) if is_bool else a
    extras = {k: v for k, v in vars(table).items() if k not in _TABLE_ATTRS}
    if extras:
        _write_bytes(group, "extras", _dumps(extras))


def _shape_dims(group, shape):
    names = []
    for axis, size in enumerate(shape):
        name = ("xyz" if size == 3 else f"n{size}") + "_" * axis
        if name not in group.dimensions:
            group.createDimension(name, size)
        names.append(name)
    return names


def _write_bytes(group, name, data: bytes):
    group.createDimension(f"{name}_bytes", len(data))
    v = group.createVariable(name, "u1", (f"{name}_bytes",), fill_value=False)
    v[:] = np.frombuffer(data, dtype=np.uint8)


# -- reading -------------------------------------------------------------------

def _read_table(group, path):
    attrs = {k: group.getncattr(k) for k in group.ncattrs()}
    module, _, name = attrs["class"].partition(":")
    kind = importlib.import_module(module)
    for part in name.split("."):
        kind = getattr(kind, part)
    table = kind()
    where = f"{path}: table {group.name}"
    extras = _loads(_bytes(group["extras"]), f"{where}: extras") if "extras" in group.variables \
        else {}
    table.extend(*extras.pop("schema", table.schema))  # columns a law added (Table.extend)
    n = int(attrs["rows"])
    stored = _names(attrs["stored"])
    missing = [c.name for c in table.schema if not c.lazy and c.name not in stored]
    if missing:
        raise CheckpointError(f"{where} lacks the columns {', '.join(missing)}")
    data = table._store()
    for name in stored:
        column = table.column(name)
        v = group[name]
        a = np.asarray(v[...])
        if "dtype" in v.ncattrs() and v.getncattr("dtype") == "bool":
            a = a.view(np.bool_)
        a = a.reshape(n, *a.shape[1:])  # a table of no rows reads back as (0, ...)
        want = (np.dtype(column.dtype), (n, *column.shape))
        if (a.dtype, a.shape) != want:
            raise CheckpointError(f"{where}: column {name} is {a.dtype} {a.shape}, the schema "
                                  f"wants {want[0]} {want[1]}")
        data[name] = np.ascontiguousarray(a)
    # written directly: work columns may hold nan, which validation would refuse
    table._data = data
    table.initialised = set(_names(attrs["initialised"]))
    table.version = int(attrs["version"])
    vars(table).update(extras)
    return table


def _bytes(variable) -> bytes:
    return np.asarray(variable[:], dtype=np.uint8).tobytes()


def _names(text) -> list[str]:
    return str(text).split()


# -- pickling ------------------------------------------------------------------

class _Pickler(pickle.Pickler):
    # triggers compare with ``always`` by identity (the plan fuses only such
    # systems): keep it the module's object through a round trip
    def persistent_id(self, obj):
        return "always" if obj is always else None


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        if pid == "always":
            return always
        raise pickle.UnpicklingError(f"unknown persistent id {pid!r}")


def _dumps(obj) -> bytes:
    out = io.BytesIO()
    _Pickler(out, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return out.getvalue()


def _loads(data: bytes, what: str):
    try:
        return _Unpickler(io.BytesIO(data)).load()
    except (AttributeError, ImportError) as exc:
        raise CheckpointError(f"{what} cannot be unpickled: {exc} (a system class must be "
                              f"importable under the name it had when saved)") from exc


def package_version() -> str:
    """The installed viscobond's version ("unknown" when run from a bare tree)."""
    try:
        return metadata.version("viscobond")
    except metadata.PackageNotFoundError:
        return "unknown"
