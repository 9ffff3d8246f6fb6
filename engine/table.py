"""Column tables: the components of the entity-component-system design.

An entity is a row; a component is a column. A table is a structure of arrays
whose columns are described by a schema (:class:`Column`): name, dtype, per-row
shape, unit and doc. Rows are appended in bulk from numpy arrays and every
value is validated on the way in, so bad input fails before any step runs with
a message that names the column, the row and the value.
"""

from __future__ import annotations

from dataclasses import dataclass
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


#: Named value checks a column may declare: name -> (predicate, description).
CHECKS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], str]] = {
    "finite": (_finite, "finite"),
    "positive": (_positive, "finite and > 0"),
    "nonnegative": (_nonnegative, "finite and >= 0"),
    "positive_or_inf": (_positive_or_inf, "> 0 (inf allowed)"),
    "poisson": (_poisson, "in (-1, 0.5)"),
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
    >>> from components import Particles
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
        self._data = self._store()
        # work columns hold no value until a system writes them
        self.initialised = {c.name for c in self.schema if c.default is not None}
        self.version = 0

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
        else:
            super().__setattr__(name, value)

    def __repr__(self) -> str:
        return f"<{type(self).__name__}: {len(self)} rows>"

    def column(self, name: str) -> Column:
        try:
            return self._columns[name]
        except KeyError:
            raise TableError(
                f"{type(self).__name__} has no column {name!r}; columns: "
                f"{', '.join(self._columns)}"
            ) from None

    def set(self, name: str, values) -> None:
        """Overwrite a whole column (validated like :meth:`add`)."""
        self._data[name][...] = self._validated(name, values, len(self))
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
        and for systems that declare the table in ``restructures``)."""
        old = self._data
        self._data = self._store()
        try:
            return self.add(**columns)
        except Exception:
            self._data = old
            raise

    def _count(self, columns) -> int:
        counts = {}
        for name, values in columns.items():
            c = self.column(name)
            a = np.asarray(values)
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
        a = np.asarray(values)
        target = np.dtype(c.dtype)
        integral = a.dtype.kind in "biu" or (
            a.dtype.kind == "f" and np.array_equal(a, np.round(a))
        )
        exact = a.dtype.kind in "biuf" and (
            target.kind == "f"
            or integral and (target.kind != "b" or np.isin(a, (0, 1)).all())
        )
        if not exact:
            raise TableError(
                f"{where}: expected {target.name} values, got "
                f"{np.ravel(np.asarray(values, dtype=object))[:3].tolist()}"
            )
        a = a.astype(target)
        try:
            a = np.broadcast_to(a, (n, *c.shape)).copy()
        except ValueError:
            raise TableError(
                f"{where}: expected shape {(n, *c.shape)} (rows x {c.shape}), "
                f"got {np.shape(values)}"
            ) from None
        if c.check is not None:
            ok, what = CHECKS[c.check]
            good = ok(a)
            good = good.all(axis=tuple(range(1, good.ndim)))
            if not good.all():
                row = int(np.flatnonzero(~good)[0])
                raise TableError(
                    f"{where}: must be {what}; row {row} has {a[row].tolist()}"
                )
        return a
