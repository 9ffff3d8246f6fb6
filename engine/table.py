"""Column tables: the components of the entity-component-system design.

An entity is a row; a component is a column. A table is a structure of arrays
whose columns are described by a schema (:class:`Column`): name, dtype, per-row
shape, unit and doc. Rows are appended in bulk from numpy arrays and every
value is validated on the way in, so bad input fails before any step runs with
a message that names the column, the row and the value.

Validation happens when rows are added (:meth:`Table.add`: each column's
own check, shape and dtype; a table's constructor such as
``Bonds.add_pairs`` checks its rows in full), when a column is set
(:meth:`Table.set`, also ``table.column = values``: its own check), and
before every run (:meth:`Table.validate`, called by the pipeline check):
every check again, which catches what changed in place
(``bonds.young[3] = -1``), and what involves several columns or tables, in
the state they have then, whatever order they were set in (a relaxation
time from two columns, a bond to a particle that no longer exists).
Errors: :class:`TableError` (a ValueError) for bad table data, wrong
shapes, dtypes and unknown columns; ValueError for a bad option value of a
system or law; TypeError for an option of the wrong type (a non-bool flag,
a law that is not a law object).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, ClassVar

import numpy as np


def _finite(values):
    return np.isfinite(values)


def _positive(values):
    return np.isfinite(values) & (values > 0)


def _nonnegative(values):
    return np.isfinite(values) & (values >= 0)


def _positive_or_inf(values):
    return ~np.isnan(values) & (values > 0)


def _poisson(values):
    return np.isfinite(values) & (values > -1) & (values < 0.5)


def _unit(values):
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.linalg.norm(values, axis=-1)
    return np.isfinite(values).all(axis=-1) & (np.abs(size - 1) <= 1e-12)


#: Named value checks a column may declare: name -> (predicate, description).
CHECKS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], str]] = {
    "finite": (_finite, "finite"),
    "positive": (_positive, "finite and > 0"),
    "nonnegative": (_nonnegative, "finite and >= 0"),
    "positive_or_inf": (_positive_or_inf, "> 0 (inf allowed)"),
    "poisson": (_poisson, "in (-1, 0.5)"),
    "unit": (_unit, "a finite unit vector"),
}


def _sum_finite(a) -> bool:
    # nan or inf anywhere makes the sum non-finite; a sum that overflows is
    # checked in full
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(a.sum()))


#: The same checks by whole-column reductions (one or two passes, no
#: temporary arrays; np.min and np.max propagate nan), for the check before
#: every run: False sends the column to the row-wise predicate of CHECKS.
_FAST: dict[str, Callable[[np.ndarray], bool]] = {
    "finite": _sum_finite,
    "positive": lambda a: bool(a.min() > 0) and _sum_finite(a),
    "nonnegative": lambda a: bool(a.min() >= 0) and (a.dtype.kind != "f" or _sum_finite(a)),
    "positive_or_inf": lambda a: bool(a.min() > 0),
    "poisson": lambda a: bool(a.min() > -1 and a.max() < 0.5),
}


@dataclass(frozen=True)
class Column:
    """Schema of one column.

    Parameters
    ----------
    name : str
        snake_case physical name (units live in ``unit``, never in the name).
    dtype : numpy dtype-like
    shape : tuple of int
        Per-row shape: ``()`` for scalars, ``(3,)`` for vectors.
    unit : str
        CF-style unit string ("m", "kg m2", "1" for dimensionless).
    doc : str
        One line; becomes the ``long_name`` of recorded variables.
    default : scalar or None
        Initial value of rows added without this column. ``None`` marks a work
        column that has no value until a system writes it: reading it before
        any writer is a pipeline error.
    check : str or None
        A key of :data:`CHECKS` every added value must satisfy.
    accumulator : bool
        Zeroed by the engine at the start of every step; systems add into it.
    lazy : bool
        No memory until first used: a column only some laws or systems need
        (a Burgers law's Kelvin arm, the unfused kinematics' work columns) is
        allocated, at its default, when first read, written or given to
        :meth:`Table.add`. A scene that never touches it never pays for it.
    refers : str or None
        The values are row indices of the table of this name (a bond's
        particles): :meth:`Table.validate` checks 0 <= value < len(that table).
    """

    name: str
    dtype: object = np.float64
    shape: tuple = ()
    unit: str = "1"
    doc: str = ""
    default: object = None
    check: str | None = None
    accumulator: bool = False
    lazy: bool = False
    refers: str | None = None

    def empty(self, n: int) -> np.ndarray:
        fill = self.default
        if fill is None:
            fill = np.nan if np.dtype(self.dtype).kind == "f" else 0
        return np.full((n, *self.shape), fill, dtype=self.dtype)


class TableError(ValueError):
    """Bad input for a table: names the table, column, row and value."""


class _Store(dict):
    """A table's arrays by column name; a lazy column not yet stored is
    allocated at its default on first access."""

    def __init__(self, table):
        super().__init__()
        self.table = table

    def __missing__(self, name):
        column = self.table._columns[name]  # KeyError for a name not in the schema
        self[name] = a = column.empty(len(self.table))
        return a


class Table:
    """A structure-of-arrays table whose columns follow ``schema``.

    Columns are attributes holding numpy arrays of shape ``(len(table),
    *column.shape)``. Subclasses set ``name`` and ``schema``.

    Examples
    --------
    >>> from viscobond.components import Particles
    >>> p = Particles()
    >>> p.add(position=[[0, 0, 0], [1, 0, 0]], radius=0.5, density=1000.0)
    range(0, 2)
    >>> p.mass.round(3)
    array([523.599, 523.599])
    """

    name: ClassVar[str] = "table"
    schema: ClassVar[tuple[Column, ...]] = ()

    def __init__(self):
        self._columns = {c.name: c for c in self.schema}
        # work columns hold no value until a system writes them
        self.initialised = {c.name for c in self.schema if c.default is not None}
        self.version = 0
        self._data = self._store()  # last: from here on, no new public attributes

    def _store(self) -> _Store:
        store = _Store(self)
        store.update({c.name: c.empty(0) for c in self.schema if not c.lazy})
        return store

    # -- access ------------------------------------------------------------
    def __len__(self) -> int:
        return len(next(iter(self._data.values()))) if self._data else 0

    @property
    def nbytes(self) -> int:
        """Bytes of the columns in memory (lazy columns never used take none)."""
        return sum(a.nbytes for a in self._data.values())

    @property
    def stored(self) -> tuple[str, ...]:
        """The columns in memory, in schema order."""
        return tuple(c.name for c in self.schema if c.name in self._data)

    def peek(self, name: str) -> np.ndarray:
        """A column for reading; a lazy column not in memory reads as its
        default (a read-only broadcast view) and stays out of memory."""
        c = self.column(name)
        if name in self._data or not c.lazy:
            return self._data[name]
        return np.broadcast_to(c.empty(1)[0], (len(self), *c.shape))

    def __getattr__(self, name):
        data = self.__dict__.get("_data")
        if data is not None and name in self.__dict__["_columns"]:
            return data[name]
        raise AttributeError(
            f"{type(self).__name__} has no column {name!r}; columns: "
            f"{', '.join(self.__dict__.get('_columns', {}))}"
        )

    def __setattr__(self, name, value):
        if "_data" in self.__dict__ and name in self.__dict__["_columns"]:
            self.set(name, value)
        elif ("_data" in self.__dict__ and not name.startswith("_")
              and name not in self.__dict__ and not hasattr(type(self), name)):
            # a misspelt column (bonds.viscocity = ...) must not become an attribute
            raise TableError(f"{type(self).__name__} has no column {name!r}"
                             f"{_suggestion(name, self._columns)}; columns: "
                             f"{', '.join(self._columns)}")
        else:
            super().__setattr__(name, value)

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {len(self)} rows>"

    def column(self, name: str) -> Column:
        try:
            return self._columns[name]
        except KeyError:
            raise TableError(
                f"{type(self).__name__} has no column {name!r}"
                f"{_suggestion(name, self._columns)}; columns: {', '.join(self._columns)}"
            ) from None

    def extend(self, *columns: Column) -> None:
        """Add columns to this table's schema (a user's bond law declares the
        material and state columns it needs: ``bonds.extend(*Zener.columns)``).
        Rows present take each column's default (none for a lazy column until
        it is used); a column already in the schema is accepted unchanged
        only if it is the same definition."""
        new = []
        for c in columns:
            if not isinstance(c, Column):
                raise TypeError(f"{type(self).__name__}.extend: expected Column objects, got "
                                f"{c!r}")
            known = self._columns.get(c.name)
            if known is not None and not _same(known, c):
                raise TableError(f"{type(self).__name__}.extend: column {c.name!r} exists as "
                                 f"{known}, not {c}")
            if known is None and c not in new:
                new.append(c)
        if not new:
            return
        self.schema = (*self.schema, *new)  # this table's own schema from here on
        for c in new:
            self._columns[c.name] = c
            if c.default is not None:
                self.initialised.add(c.name)
            if not c.lazy:
                self._data[c.name] = c.empty(len(self))
        self.version += 1

    def set(self, name: str, values) -> None:
        """Overwrite a whole column (validated like :meth:`add`)."""
        a = self._validated(name, values, len(self))
        self._data[name][...] = a
        self.initialised.add(name)
        self.version += 1

    # -- adding rows --------------------------------------------------------
    def add(self, **columns) -> range:
        """Append rows in bulk; return the range of the new row indices.

        Every keyword is a column name; scalars broadcast over the new rows,
        arrays give one row each. Columns not given take their default.
        """
        n = self._count(columns)
        new = {}
        for name, values in columns.items():
            self.column(name)
            new[name] = self._validated(name, values, n)
        return self._append(n, new)

    def _append(self, n, new) -> range:
        """Append ``n`` rows: the arrays ``new`` by column, the defaults elsewhere."""
        start = len(self)
        for name in new:  # a lazy column given now is stored from here on
            if name not in self._data:
                self._data[name] = self._columns[name].empty(start)
        for c in self.schema:
            if c.name in self._data:
                block = new[c.name] if c.name in new else c.empty(n)
                self._data[c.name] = np.concatenate([self._data[c.name], block])
        self.initialised.update(new)
        self.version += 1
        return range(start, start + n)

    def replace(self, **columns) -> range:
        """Replace every row by new ones (a structural change, for the engine
        and for systems that declare the table in ``restructures``). The
        columns are taken as they are (:meth:`Table.add`, not a subclass's
        constructor-like ``add``)."""
        old = self._data
        self._data = self._store()
        try:
            return Table.add(self, **columns)
        except Exception:
            self._data = old
            raise

    def refill(self, **columns) -> range:
        """:meth:`replace` with the engine's own rows, of values already
        valid: arrays of the columns' dtypes and row shapes, one row per
        entry, taken as they are (no validation; copied only where not
        contiguous; for the NeighbourSearch rebuilding its lists during a
        run). Columns not given take their default; a lazy column given is
        stored from here on."""
        n = len(next(iter(columns.values())))
        store = _Store(self)
        for c in self.schema:
            if c.name in columns:
                store[c.name] = np.ascontiguousarray(columns[c.name])
            elif not c.lazy:
                store[c.name] = c.empty(n)
        self._data = store
        self.initialised.update(columns)
        self.version += 1
        return range(n)

    def _count(self, columns) -> int:
        counts = {}
        for name, values in columns.items():
            c = self.column(name)
            a = _array(f"{type(self).__name__}.{name}", values)
            if a.ndim > len(c.shape):
                counts[name] = a.shape[0]
        if not counts:
            return 1
        if len(set(counts.values())) > 1:
            raise TableError(
                f"{type(self).__name__}.add: columns give different row counts: "
                + ", ".join(f"{k}={v}" for k, v in counts.items())
            )
        return next(iter(counts.values()))

    def _validated(self, name: str, values, n: int) -> np.ndarray:
        c = self.column(name)
        where = f"{type(self).__name__}.{name}"
        a = _array(where, values)
        target = np.dtype(c.dtype)
        integral = a.dtype.kind in "biu" or (
            a.dtype.kind == "f" and np.array_equal(a, np.round(a))  # inf: out of range below
        )
        # a bool is no number: True for a modulus or an index is a typo
        exact = a.dtype.kind in "biuf" and (a.dtype.kind != "b" or target.kind == "b") and (
            target.kind == "f"
            or integral and (target.kind != "b" or np.isin(a, (0, 1)).all())
        )
        if not exact:
            raise TableError(
                f"{where}: expected {target.name} values, got "
                f"{np.ravel(np.asarray(values, dtype=object))[:3].tolist()}"
            )
        if target.kind in "iu" and a.size and (a.min() < np.iinfo(target).min
                                              or a.max() > np.iinfo(target).max):
            raise TableError(f"{where}: expected {target.name} values, got "
                             f"{(a.min() if a.min() < 0 else a.max()).item()!r} (out of "
                             f"range)")
        # a row's own shape exactly (or a scalar for every entry): (n, 1) is
        # no 3-vector per row, however numpy would broadcast it
        k = len(c.shape)
        if a.ndim and (a.ndim > k + 1 or a.ndim < k or a.shape[a.ndim - k:] != c.shape):
            raise TableError(f"{where}: expected shape {(n, *c.shape)} (rows x {c.shape}), "
                             f"got {np.shape(values)}")
        a = a.astype(target)
        try:
            a = np.broadcast_to(a, (n, *c.shape)).copy()
        except ValueError:
            raise TableError(
                f"{where}: expected shape {(n, *c.shape)} (rows x {c.shape}), "
                f"got {np.shape(values)}"
            ) from None
        if c.check is not None:
            self._refuse(c, a)
        return a

    def _refuse(self, column, a):
        """Raise TableError for the first row of ``a`` that fails the check
        of ``column``; nothing if every row passes."""
        good = CHECKS[column.check][0](a)
        good = good.all(axis=tuple(range(1, good.ndim)))
        if not good.all():
            row = int(np.flatnonzero(~good)[0])
            raise TableError(f"{type(self).__name__}.{column.name}: must be "
                             f"{CHECKS[column.check][1]}; row {row} has {a[row].tolist()}")

    # -- consistency -----------------------------------------------------------
    def _check_tables(self, tables) -> None:
        """Raise TableError where a row's columns disagree with each other,
        with other rows or with the other tables (``tables``: name -> Table);
        a subclass hook of :meth:`validate` (the default has none)."""

    def validate(self, tables) -> None:
        """Check the whole table before a run (the pipeline check calls it
        for every table a running system uses): every column holding values
        against its check again (values may have been changed in place, past
        :meth:`set`), the columns that index another table (``refers``)
        against its length, and what involves several columns, rows or
        tables (:meth:`_check_tables`). Raises TableError naming the column,
        the row and the value."""
        if len(self) == 0:
            return
        for c in self.schema:
            if c.name not in self._data or c.name not in self.initialised:
                continue
            a = self._data[c.name]
            if c.refers is not None:  # an integer index: its range is its check too
                target = tables.get(c.refers)
                if target is None:
                    raise TableError(f"{type(self).__name__}.{c.name}: refers to the "
                                     f"{c.refers} table, which the scene does not have")
                lo, hi = a.min(), a.max()
                if lo < 0 and c.check is not None:
                    self._refuse(c, a)
                if lo < 0 or hi >= len(target):
                    row = int(np.flatnonzero((a < 0) | (a >= len(target)))[0])
                    raise TableError(
                        f"{type(self).__name__}.{c.name}: row {row} has {a[row]}, but the "
                        f"{c.refers} table has only rows 0..{len(target) - 1} (was it changed "
                        f"after these rows were made?)")
            elif c.check is not None and not (c.check in _FAST and _FAST[c.check](a)):
                self._refuse(c, a)
        self._check_tables(tables)


def _array(where, values) -> np.ndarray:
    try:
        return np.asarray(values)
    except ValueError:  # ragged nested lists
        raise TableError(f"{where}: expected an array of rows, got {str(values)[:80]}") from None


def _same(a: Column, b: Column) -> bool:
    """Two column definitions alike (a NaN default equals a NaN default)."""
    nan = lambda c: isinstance(c.default, float) and c.default != c.default  # noqa: E731
    return a == b or (nan(a) and nan(b) and replace(a, default=None) == replace(b, default=None))


def _suggestion(name, names) -> str:
    """' (did you mean ...?)' for the closest of ``names``, or ''."""
    import difflib

    close = difflib.get_close_matches(name, names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
