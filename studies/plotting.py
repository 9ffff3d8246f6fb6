"""The studies' plots (matplotlib, no screen): one look for every figure and
axis labels of the form "quantity [unit]".

The look is a dict of matplotlib rcParams, :data:`STYLE`, applied with
``matplotlib.rc_context`` by :func:`style`: :func:`figure` creates its figure
inside it (constrained layout, grid, tick and label sizes are fixed then) and
:func:`save` writes inside it (resolution). Settings that matplotlib reads
when an artist is made (legend and title sizes, line widths) need the whole
plotting code inside the context: decorate a study's plot function with
``@style()``.

Examples
--------
>>> import xarray as xr
>>> force = xr.DataArray([0.0, 2.0], dims="time",
...                      attrs={"long_name": "top wall force", "units": "N"})
>>> label(force), label(force, units="mN"), label("dt / dt_crit", "1")
('top wall force [N]', 'top wall force [mN]', 'dt / dt_crit [1]')
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

#: The shared look (matplotlib rcParams).
STYLE = {
    "figure.constrained_layout.use": True,
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "savefig.facecolor": "white",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "figure.titlesize": 11,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7,
    "legend.framealpha": 0.85,
    "axes.grid": True,
    "axes.grid.which": "major",
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "lines.markersize": 4,
}


def style():
    """The shared look as a context manager (``with style(): ...``) or a
    function decorator (``@style()``): ``matplotlib.rc_context(STYLE)``."""
    return matplotlib.rc_context(STYLE)


def figure(**kwargs):
    """``plt.subplots(**kwargs)`` in the shared look: (figure, axes)."""
    with style():
        return plt.subplots(**kwargs)


def save(fig, out, name) -> str:
    """Write ``fig`` as ``out/name`` in the shared look, close it; the path."""
    path = os.path.join(out, name)
    with style():
        fig.savefig(path)
    plt.close(fig)
    return path


def label(quantity, units=None) -> str:
    """An axis label "quantity [units]".

    Parameters
    ----------
    quantity : xarray.DataArray or str
        A DataArray gives its ``long_name`` attribute (else its name) and its
        ``units`` attribute; a string is the quantity itself.
    units : str, optional
        The units, instead of the DataArray's (say, for values plotted
        scaled); required for a string quantity without units of its own.
    """
    if isinstance(quantity, str):
        name = quantity
    else:
        name = quantity.attrs.get("long_name", quantity.name)
        units = quantity.attrs.get("units") if units is None else units
    if not units:
        raise ValueError(f"plotting.label: no units for {name!r}; pass units= "
                         "(\"1\" for a dimensionless quantity)")
    return f"{name} [{units}]"


def label_axes(ax, x=None, y=None):
    """Label the axes of ``ax`` with :func:`label` of ``x`` and ``y`` (each a
    DataArray, or a (quantity, units) pair); None leaves that axis alone."""
    for value, setter in ((x, ax.set_xlabel), (y, ax.set_ylabel)):
        if value is not None:
            setter(label(*value) if isinstance(value, tuple) else label(value))
    return ax
