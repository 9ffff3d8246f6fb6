"""Parameter and law sweeps on Dask distributed: one case per point of a grid,
run in parallel on an embedded LocalCluster (the default) or on a cluster the
user already has (a scheduler address, a ``distributed.Client`` or a cluster
object such as dask-jobqueue's ``SLURMCluster``).

The contract
------------
``build(**params)`` builds and runs one case and returns its xarray Dataset
(typically ``scene.run(...)``). It runs on a worker: it must be importable
there or picklable by cloudpickle (a function of a script is sent by value),
and the output folder must be on a file system the workers share with the
client.

``grid`` is one of

- a dict name -> values: the cartesian product, the last name varying
  fastest (``{"viscosity": [1e3, 1e4], "relaxation": ["explicit",
  "exponential"]}``); a value that is not a list, tuple, range or array is one
  value;
- a list of dicts, one per case (the names may differ between cases);
- a list of other objects (bond laws, say): one case each, as ``law=item``.

Values may be any picklable objects (``Maxwell(relaxation="exponential")``);
in the Dataset a parameter whose values are all numbers (all strings, all
booleans) is a numeric (string, boolean) coordinate, any other a coordinate of
the values' ``repr`` strings.

Files and resume
----------------
A case is named by a stable hash of its parameters (:func:`case_key`, from
each value's ``repr``; a ``repr`` holding a memory address is refused). Its
worker writes ``OUT/case-<key>.nc.part`` and renames it to
``OUT/case-<key>.nc`` (``os.replace``, atomic): a ``case-*.nc`` file is always
complete, and carries its key and parameters in its attributes. Its data
variables gain a leading ``case`` dimension, the parameters are coordinates
along it. A rerun skips every case whose file exists, opens and carries its
key; the others (missing, unreadable, failed) run again. While a sweep runs,
:func:`open_cases` reads the finished cases lazily (``xr.open_mfdataset``).

At the end the finished cases of the grid, in grid order, are stacked along
``case`` into one Dataset (joined on their other coordinates: cases with
different time axes are padded with NaN), written as ``OUT/sweep.nc`` and
returned in a :class:`SweepResult` with one :class:`Case` record per case
(status ``done``, ``skipped`` or ``error``, wall time, error message); its
table is printed and written as ``OUT/summary.txt``.

Failures
--------
A case that raises is caught on its worker and returned as an ``error``
record with its parameters, message and traceback; the other cases go on. A
worker that dies (killed, out of memory) loses its running cases; the
scheduler runs them again on the other workers or the nanny's restarted one,
up to ``distributed.scheduler.allowed-failures`` deaths per case (3 by
default) after which that case is an ``error`` (``KilledWorker``).

Threads
-------
Workers run one task at a time with ``threads`` numba threads (default 1),
so N workers use N cores without oversubscription: the embedded cluster's
workers get ``NUMBA_NUM_THREADS`` in their environment, and every task calls
``numba.set_num_threads`` (which also covers workers of a cluster this module
did not start).

Example::

    from viscobond.studies import sweep
    from viscobond.systems.bond_laws import Maxwell

    def build(law, viscosity):
        scene = ...                     # a scene with `law` and `viscosity`
        return scene.run(steps=10_000, dt=1e-7, progress=False)

    result = sweep(build, {"law": [Maxwell("explicit"), Maxwell("exponential")],
                           "viscosity": [1e3, 1e4, 1e5]}, out="calibration", workers=4)
    result.dataset.sel(case=result.dataset.viscosity == 1e4)
"""

from __future__ import annotations

import ast
import functools
import hashlib
import itertools
import json
import numbers
import os
import sys
import time
import traceback
import uuid
from dataclasses import dataclass, field

import cloudpickle
import numpy as np
import xarray as xr

#: Names of the files in the output folder.
CASE_GLOB, COMBINED, SUMMARY = "case-*.nc", "sweep.nc", "summary.txt"


# -- the grid -----------------------------------------------------------------------------
def points(grid):
    """The list of parameter dicts (cases) of ``grid`` (module docstring).

    >>> points({"a": [1, 2], "b": "x"})
    [{'a': 1, 'b': 'x'}, {'a': 2, 'b': 'x'}]
    """
    if isinstance(grid, dict):
        names = list(grid)
        axes = [list(v) if isinstance(v, (list, tuple, range, np.ndarray)) else [v]
                for v in grid.values()]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    return [dict(item) if isinstance(item, dict) else {"law": item} for item in grid]


def _plain(value):
    """Numpy scalars as Python scalars, so that 1.0 and np.float64(1.0) name
    the same case."""
    return value.item() if isinstance(value, np.generic) else value


def token(value):
    """The stable text of one parameter value: its ``repr``.

    >>> token(np.float64(0.5)), token("explicit")
    ('0.5', "'explicit'")
    """
    text = repr(_plain(value))
    if " at 0x" in text:
        raise ValueError(f"sweep: the repr of {type(value).__name__} holds a memory address "
                         f"({text}); give the class a __repr__ of its parameters so that a "
                         "case has a stable name")
    return text


def case_key(params):
    """The name of a case: 12 hex digits of the SHA-1 of its parameters'
    names and tokens (order of the names does not matter).

    >>> case_key({"a": 1, "b": 2.0}) == case_key({"b": 2.0, "a": 1})
    True
    """
    text = json.dumps(sorted((name, token(v)) for name, v in params.items()))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def coordinates(cases):
    """Per parameter name, its NetCDF-safe coordinate value in each case
    (module docstring); a case without the name gets NaN (numbers) or ""."""
    names = list(dict.fromkeys(name for case in cases for name in case))
    out = {}
    for name in names:
        values = [_plain(case[name]) for case in cases if name in case]
        missing = len(values) < len(cases)
        if all(isinstance(v, bool) for v in values) and not missing:
            kind, fill = bool, None
        elif all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values):
            kind, fill = (float if missing or any(isinstance(v, float) for v in values)
                          else int), np.nan
        elif all(isinstance(v, str) for v in values):
            kind, fill = str, ""
        else:
            kind, fill = token, ""
        out[name] = [kind(_plain(case[name])) if name in case else fill for case in cases]
    return out


# -- one case, on a worker -----------------------------------------------------------------
@dataclass
class Case:
    """The record of one case: its parameters (the values given) and key,
    ``status`` "done", "skipped" or "error", the ``error`` message (and
    ``traceback``), the wall time of the build [s], the numba threads it ran
    with (0: the build does not use numba) and the worker that ran it."""

    key: str
    params: dict
    status: str = "pending"
    wall_s: float = float("nan")
    error: str = ""
    traceback: str = ""
    threads: int = 0
    worker: str = ""
    path: str = ""


def case_path(out, key):
    """The result file of case ``key`` in folder ``out``."""
    return os.path.join(out, f"case-{key}.nc")


def complete(path, key):
    """True if ``path`` is a readable case file of case ``key``."""
    try:
        with xr.open_dataset(path) as ds:
            return ds.attrs.get("sweep_case") == key
    except (OSError, ValueError, KeyError):
        return False


def _run_case(build, params, key, coords, out, threads):
    """Run one case on a worker; write its file; return the fields of its
    :class:`Case` but the parameters (an ``error`` record if ``build``
    raised or returned no Dataset)."""
    if "numba" in sys.modules:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    else:  # read when numba is first imported (importing it here costs seconds)
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    record = {"key": key, "worker": _worker_name(), "threads": 0}
    clock = time.perf_counter()
    try:
        ds = build(**params)
        if "numba" in sys.modules:
            record["threads"] = sys.modules["numba"].get_num_threads()
        if not isinstance(ds, xr.Dataset):
            raise TypeError(f"build returned {type(ds).__name__}, not an xarray Dataset")
        ds = ds.expand_dims(case=[key]).assign_coords(
            {name: ("case", [value]) for name, value in coords.items()})
        ds.attrs.update(sweep_case=key, sweep_parameters=json.dumps(
            {name: token(v) for name, v in params.items()}))
        path = case_path(out, key)
        ds.to_netcdf(path + ".part")
        os.replace(path + ".part", path)
        record.update(status="done", path=path)
    except Exception as error:  # noqa: BLE001 - one case's failure must not stop the sweep
        record.update(status="error", error=f"{type(error).__name__}: {error}",
                      traceback=traceback.format_exc())
    record["wall_s"] = time.perf_counter() - clock
    return record


class _ByValue:
    """``func`` as a callable that pickles as cloudpickle's bytes of it, this
    module's functions by value: distributed tries the standard pickle first,
    which would send them by reference, and importing the studies package on
    a worker imports every study (and matplotlib) before the first case."""

    def __init__(self, func):
        self.func = func
        module = sys.modules[__name__]
        cloudpickle.register_pickle_by_value(module)
        try:
            self.payload = cloudpickle.dumps(func)
        finally:
            cloudpickle.unregister_pickle_by_value(module)

    def __call__(self, *args, **kwargs):
        return self.func(*args, **kwargs)

    def __reduce__(self):
        return cloudpickle.loads, (self.payload,)


def _worker_name():
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except ValueError:
        return ""


# -- the sweep ------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What :func:`sweep` returns: the combined ``dataset`` (finished cases of
    the grid stacked along ``case``; None if none finished), one
    :class:`Case` per grid point in grid order, and the output folder."""

    dataset: xr.Dataset | None
    cases: list = field(default_factory=list)
    out: str = "."

    def count(self, status):
        """The number of cases with ``status``."""
        return sum(case.status == status for case in self.cases)

    @property
    def errors(self):
        """The cases that failed."""
        return [case for case in self.cases if case.status == "error"]

    def table(self):
        """The summary: one row per case (key, parameters, status, wall time
        [s], error message), then the counts."""
        names = list(dict.fromkeys(name for case in self.cases for name in case.params))
        rows = [[case.key] + [_short(token(case.params[n])) if n in case.params else ""
                              for n in names]
                + [case.status, f"{case.wall_s:.2f}" if case.status != "skipped" else "-",
                   _short(case.error.splitlines()[0] if case.error else "", 70)]
                for case in self.cases]
        head = ["case"] + names + ["status", "wall [s]", "error"]
        widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                 for r in [head] + rows]
        lines.append(f"{len(self.cases)} cases: {self.count('done')} done, "
                     f"{self.count('skipped')} skipped, {self.count('error')} error")
        return "\n".join(lines)

    def __str__(self):
        return self.table()


def _short(text, width=30):
    return text if len(text) <= width else text[:width - 3] + "..."


def sweep(build, grid, out="sweep", *, scheduler=None, workers=None, threads=1,
          progress=None, echo=True):
    """Run ``build(**params)`` for every case of ``grid`` on Dask distributed
    (module docstring); return a :class:`SweepResult`.

    Parameters
    ----------
    build : callable
        ``build(**params) -> xarray.Dataset``, one case.
    grid : dict or list
        The cases: a dict name -> values (cartesian product), a list of
        dicts, or a list of laws (``law=item``).
    out : str
        Output folder: case files, ``sweep.nc``, ``summary.txt``; cases
        already there are skipped.
    scheduler : None, str, distributed.Client or cluster
        None: an embedded LocalCluster of ``workers`` single-threaded worker
        processes, closed at the end; an address ("tcp://host:8786") or a
        cluster object (``SLURMCluster``): a Client to it, closed at the end
        (the cluster is left running); a Client: used as is.
    workers : int
        Workers of the embedded cluster (default: the usable cores).
    threads : int
        Numba threads per case.
    progress : bool or None
        Progress bar over cases (None: when stderr is a terminal).
    echo : bool
        Print the summary table at the end.
    """
    from distributed import as_completed
    from tqdm.auto import tqdm

    cases = points(grid)
    keys = [case_key(c) for c in cases]
    if len(set(keys)) < len(keys):
        raise ValueError("sweep: the grid has repeated cases")
    coords = coordinates(cases)
    os.makedirs(out, exist_ok=True)
    records = [Case(k, c) for k, c in zip(keys, cases)]
    todo = []
    for i, record in enumerate(records):
        if complete(case_path(out, record.key), record.key):
            record.status, record.path = "skipped", case_path(out, record.key)
        else:
            todo.append(i)

    if todo:
        run_id = uuid.uuid4().hex[:8]
        with _client(scheduler, workers, threads) as client:
            task = _ByValue(functools.partial(_run_case, build))
            futures = {}
            for i in todo:
                case_coords = {name: values[i] for name, values in coords.items()
                               if name in cases[i]}
                future = client.submit(task, cases[i], keys[i], case_coords,
                                       os.path.abspath(out), threads,
                                       key=f"viscobond-case-{keys[i]}-{run_id}", pure=False)
                futures[future] = i
            bar = tqdm(total=len(records), initial=len(records) - len(todo), unit="case",
                       desc="sweep", disable=None if progress is None else not progress,
                       file=sys.stderr)
            try:
                for future in as_completed(futures):
                    i = futures[future]
                    try:
                        records[i] = Case(params=cases[i], **future.result())
                    except Exception as error:  # noqa: BLE001 - KilledWorker, lost scheduler
                        records[i].status = "error"
                        records[i].error = f"{type(error).__name__}: {error}"
                    bar.update()
            finally:
                bar.close()
                client.cancel(list(futures))

    dataset = combine([r.path for r in records if r.status in ("done", "skipped")])
    if dataset is not None:
        _write_atomic(dataset, os.path.join(out, COMBINED))
    result = SweepResult(dataset, records, out)
    with open(os.path.join(out, SUMMARY), "w") as summary:
        summary.write(result.table() + "\n")
        for case in result.errors:
            summary.write(f"\ncase {case.key} {case.params!r}:\n{case.traceback or case.error}\n")
    if echo:
        print(result.table())
    return result


class _client:
    """The Client of :func:`sweep` (context manager): the given one, one to
    an address or cluster, or one to an embedded LocalCluster."""

    def __init__(self, scheduler, workers, threads):
        self.scheduler, self.workers, self.threads = scheduler, workers, threads
        self.owned = []

    def __enter__(self):
        from distributed import Client, LocalCluster

        if isinstance(self.scheduler, Client):
            return self.scheduler
        target = self.scheduler
        if target is None:
            workers = self.workers or len(os.sched_getaffinity(0))
            target = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=None,
                                  env={"NUMBA_NUM_THREADS": str(self.threads)})
            self.owned.append(target)
        client = Client(target)
        self.owned.insert(0, client)
        return client

    def __exit__(self, *exc):
        for thing in self.owned:
            thing.close()


def combine(paths):
    """The case files ``paths`` stacked along ``case`` in that order (loaded
    into memory), their sweep attributes dropped; None for no paths."""
    if not paths:
        return None
    parts = [xr.load_dataset(p) for p in paths]
    ds = xr.concat(parts, dim="case", data_vars="all", coords="different", compat="equals",
                   join="outer", combine_attrs="drop_conflicts")
    for name in ("sweep_case", "sweep_parameters"):
        ds.attrs.pop(name, None)
    for variable in ds.variables.values():
        # the first file's encoding (the width of its strings) must not truncate the others
        variable.encoding = {}
    return ds


def open_cases(out):
    """The finished cases in folder ``out`` (of this and earlier sweeps),
    opened lazily along ``case`` with ``xr.open_mfdataset``; safe while a
    sweep writes there (only complete files carry the name ``case-*.nc``)."""
    return xr.open_mfdataset(os.path.join(out, CASE_GLOB), combine="nested", concat_dim="case",
                             data_vars="all", coords="different", compat="equals", join="outer",
                             combine_attrs="drop_conflicts")


def _write_atomic(ds, path):
    ds.to_netcdf(path + ".part")
    os.replace(path + ".part", path)


# -- the command line ------------------------------------------------------------------------
def parse_values(text):
    """The values of one ``--grid name=v1,v2`` entry: Python literals where
    they parse, strings otherwise.

    >>> parse_values("1e3,2e3"), parse_values("explicit,exponential")
    ([1000.0, 2000.0], ['explicit', 'exponential'])
    >>> parse_values("(1, 2),(3, 4)"), parse_values("3")
    ([(1, 2), (3, 4)], [3])
    """
    try:
        return list(ast.literal_eval(f"[{text}]"))
    except (ValueError, SyntaxError):
        pass
    values = []
    for item in text.split(","):
        try:
            values.append(ast.literal_eval(item.strip()))
        except (ValueError, SyntaxError):
            values.append(item.strip())
    return values


def parse_grid(entries, grid=None):
    """The grid of ``--grid`` entries ("name=v1,v2"), on top of a study's
    default ``grid`` (a dict; an entry replaces that name's values)."""
    grid = dict(grid or {})
    for entry in entries or ():
        name, sep, text = entry.partition("=")
        if not sep or not name.strip():
            raise SystemExit(f"viscobond sweep: --grid {entry!r} is not NAME=V1,V2,...")
        grid[name.strip()] = parse_values(text)
    return grid


def run_script(script, entries=(), out="sweep", scheduler=None, workers=None, threads=1):
    """``viscobond sweep SCRIPT``: run SCRIPT (``__name__`` is
    "__viscobond_sweep__"), take its ``build`` and its default ``GRID`` (if
    any) and sweep; return the :class:`SweepResult`."""
    import runpy

    namespace = runpy.run_path(script, run_name="__viscobond_sweep__")
    if not callable(namespace.get("build")):
        raise SystemExit(f"viscobond sweep: {script} defines no build(**params)")
    grid = namespace.get("GRID", {})
    if entries:
        if not isinstance(grid, dict):
            raise SystemExit("viscobond sweep: --grid needs the script's GRID to be a dict")
        grid = parse_grid(entries, grid)
    if not grid:
        raise SystemExit(f"viscobond sweep: no grid: give --grid NAME=V1,V2 or define GRID "
                         f"in {script}")
    return sweep(namespace["build"], grid, out, scheduler=scheduler, workers=workers,
                 threads=threads)
