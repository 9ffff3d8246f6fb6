"""Compression study: a bonded spherical agglomerate crushed between two walls.

A random dense packing of polydisperse spheres inside a sphere is bonded with
Maxwell bonds (finite strengths) wherever the surfaces are closer than a small
gap; it rests on a fixed bottom wall and a top wall moves down at constant
speed. Unbonded contacts (between fragments and with the walls) follow
Hertz-Mindlin. The study records the wall reaction and the bonds' state and
reports the force-displacement curve and the broken-bond fraction against the
nominal strain (wall displacement over the agglomerate's diameter). It records
the particle positions and the wall positions too, and writes the sphere,
bond and wall geometry into its NetCDF file, so that ``viscobond render
compression.nc`` draws the crushing seen from the side: the two walls, the
intact bonds coloured by their strain and the broken ones thin and grey.
"""

from __future__ import annotations

import os
import time

import numpy as np

from viscobond.components import Bonds, Particles, Walls
from viscobond.engine import Scene, default_pipeline, every
from viscobond.studies.analysis import broken_fraction, with_geometry
from viscobond.studies.packings import Sphere, random_dense
from viscobond.studies.plotting import figure, label_axes, save, style
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Maxwell
from viscobond.systems.contact_laws import HertzMindlin

#: SI units: 1 mm glass-like spheres (+-20 %), a soft polymer binder whose
#: relaxation time eta / E = 10 ms is of the order of the loading time.
MATERIAL = dict(radius=1e-3, density=2500.0, young=1e8, poisson=0.3, viscosity=1e6,
                sigma_max=2e6, tau_max=2e6, radius_ratio=0.5)


def build(size=6.0, speed=0.05, seed=1, path=None, sample=200):
    """The scene: an agglomerate of radius ``size`` sphere radii, centred at
    the origin, between a bottom wall at z = -R and a top wall at z = +R
    moving down at ``speed`` [m/s]. Returns (scene, agglomerate radius, dt)."""
    m = MATERIAL
    r = m["radius"]
    R = size * r
    position, radius = random_dense(
        Sphere([0.0, 0.0, 0.0], R), (np.array([0.8, 1.0, 1.2]) * r, [1, 2, 1]), seed,
        fraction=0.5)
    particles = Particles()
    particles.add(position=position, radius=radius, density=m["density"])
    bonds = Bonds.from_gap(particles, 0.05 * r, radius_ratio=m["radius_ratio"],
                           young=m["young"], poisson=m["poisson"], viscosity=m["viscosity"],
                           sigma_max=m["sigma_max"], tau_max=m["tau_max"])
    top = float(np.max(position[:, 2] + radius))
    bottom = float(np.min(position[:, 2] - radius))
    walls = Walls()
    walls.add(point=[[0, 0, bottom], [0, 0, top]], normal=[[0, 0, 1], [0, 0, -1]],
              velocity=[[0, 0, 0], [0, 0, -speed]])
    scene = Scene(particles, bonds, walls=walls, seed=seed)
    contact = HertzMindlin(young=m["young"], poisson=m["poisson"], restitution=0.5,
                           friction=0.5)
    scene.pipeline = default_pipeline(
        scene, law=Maxwell(relaxation="exponential"), contact=contact, damping=0.2,
        recorders=[Recorder(every(sample), "position", "walls.force", "walls.point", "intact",
                            "broken_time", path=path)])
    # leapfrog's limit for the stiffest bond and its lightest sphere, with margin
    k = m["young"] * np.pi * bonds.radius**2 / bonds.length_init
    mass = np.minimum(particles.mass[bonds.i], particles.mass[bonds.j])
    dt = 0.1 * float(np.min(np.sqrt(mass / k)))
    return scene, top - bottom, dt


def run(out=".", smoke=False, strain=None):
    """Crush the agglomerate to ``strain`` (default 0.15, 0.06 for the smoke
    size); write compression.nc (streamed while the run goes, then rewritten
    with the derived curves, the geometry and the run's numbers: the
    returned Dataset) and compression.png into ``out``; return the Dataset."""
    os.makedirs(out, exist_ok=True)
    strain = (0.06 if smoke else 0.15) if strain is None else strain
    path = os.path.join(out, "compression.nc")
    scene, height, dt = build(size=4.0 if smoke else 7.0, path=path)
    speed = -float(scene.walls.velocity[1, 2])
    t0 = time.perf_counter()
    ds = scene.run(until=strain * height / speed, dt=dt)
    elapsed = time.perf_counter() - t0
    gap = ds["wall_point"].isel(wall=1, xyz=2) - ds["wall_point"].isel(wall=0, xyz=2)
    displacement = gap[0] - gap
    ds["displacement"] = displacement.assign_attrs(units="m", long_name="top wall travel")
    ds["strain"] = (displacement / height).assign_attrs(
        units="1", long_name="nominal strain (wall travel / height)")
    ds["top_force"] = ds["wall_force"].isel(wall=1, xyz=2).assign_attrs(
        units="N", long_name="force on the top wall (compression > 0)")
    ds["broken_fraction"] = broken_fraction(ds)
    ds = with_geometry(ds, scene.particles, scene.bonds, walls=scene.walls)
    ds.attrs.update(particles=len(scene.particles), bonds=len(scene.bonds), height_m=height,
                    speed_m_s=speed, run_time_s=elapsed)
    ds.to_netcdf(path)
    _plot(out, ds)
    peak = int(np.argmax(ds.top_force.values))
    print(f"compression: {len(scene.particles)} particles, {len(scene.bonds)} bonds, "
          f"{scene.step} steps of {dt:.3g} s in {elapsed:.1f} s")
    print(f"  peak force {float(ds.top_force[peak]):.4g} N at strain "
          f"{float(ds.strain[peak]):.3f}; broken fraction at the end "
          f"{float(ds.broken_fraction[-1]):.3f}")
    return ds


@style()
def _plot(out, ds):
    fig, (a, b) = figure(nrows=2, figsize=(6, 6), sharex=True)
    a.plot(ds.strain, ds.top_force, "-", lw=1)
    a.set_title(f"Uniaxial compression: {ds.attrs['particles']} spheres, "
                f"{ds.attrs['bonds']} Maxwell bonds")
    label_axes(a, y=ds.top_force)
    b.plot(ds.strain, ds.broken_fraction, "-", color="C3", lw=1)
    label_axes(b, x=ds.strain, y=ds.broken_fraction)
    save(fig, out, "compression.png")
