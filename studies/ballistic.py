"""Ballistic study: free spheres under gravity against the analytic parabola.

Leapfrog with a first half kick integrates a constant acceleration exactly,
so the error is round-off.
"""

from __future__ import annotations

import os

import numpy as np

from viscobond.components import Particles
from viscobond.engine import Scene, every
from viscobond.studies.analysis import with_geometry
from viscobond.studies.plotting import figure, label_axes, save, style
from viscobond.systems import Gravity, Leapfrog, Recorder

G = np.array([0.0, 0.0, -9.81])


def build(n=5, dt=1e-3, path=None, sample=10):
    """A scene of ``n`` spheres launched at different angles."""
    angle = np.linspace(0.3, 1.3, n)
    particles = Particles()
    particles.add(position=np.zeros((n, 3)), radius=0.01, density=2500.0,
                  velocity=np.stack([5 * np.cos(angle), np.zeros(n), 5 * np.sin(angle)], 1))
    scene = Scene(particles, seed=0)
    scene.pipeline = [Gravity(G), Recorder(every(sample), "position", "velocity", path=path),
                      Leapfrog()]
    return scene


def exact(x0, v0, t):
    """x(t) = x0 + v0 t + g t^2 / 2; x0, v0 (n, 3), t (m,) -> (m, n, 3)."""
    t = np.asarray(t)[:, None, None]
    return x0[None] + v0[None] * t + 0.5 * G * t**2


def run(out=".", smoke=False):
    """Run, write ballistic.nc (the positions and velocities, streamed while
    the run goes, then rewritten with the sphere radii, which ``viscobond
    render`` needs, and the largest error in the attrs) and ballistic.png
    into ``out``; return the Dataset."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "ballistic.nc")
    scene = build(path=path)
    x0, v0 = scene.particles.position.copy(), scene.particles.velocity.copy()
    ds = scene.run(until=0.2 if smoke else 1.0, dt=1e-3, progress=False)
    ref = exact(x0, v0, ds.time.values)
    err = float(np.max(np.abs(ds.position.values - ref)))
    ds = with_geometry(ds, scene.particles)
    ds.attrs["max_abs_error_m"] = err
    ds.to_netcdf(path)
    _plot(out, ds, x0, v0, err)
    print(f"ballistic: {ds.sizes['particle']} particles, {ds.sizes['time']} samples, "
          f"max |x - x_exact| = {err:.3e} m")
    return ds


@style()
def _plot(out, ds, x0, v0, err):
    fig, ax = figure(figsize=(6, 4))
    t_fine = np.linspace(0, float(ds.time[-1]), 200)
    fine = exact(x0, v0, t_fine)
    x, z = ds.position.isel(xyz=0), ds.position.isel(xyz=2)
    for k in range(ds.sizes["particle"]):
        ax.plot(fine[:, k, 0], fine[:, k, 2], "-", color=f"C{k}", lw=1)
        ax.plot(x[:, k], z[:, k], "o", color=f"C{k}", ms=3)
    label_axes(ax, x=("x", x.attrs["units"]), y=("z", z.attrs["units"]))
    ax.set_title(f"Leapfrog (dots) vs analytic parabola (lines), max error {err:.1e} m")
    save(fig, out, "ballistic.png")
