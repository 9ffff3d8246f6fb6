"""Drum study: bonded agglomerates tumbling and breaking in a rotating drum.

The drum is a closed cylinder (axis y, through the origin) that the study
builds with pyvista, writes as an STL file (``drum.stl`` in the output
folder) and reads back as a triangle mesh (:class:`components.meshes.Meshes`,
:class:`~components.meshes.Triangles`), turning at a constant angular
velocity about its axis (:class:`systems.contact_force.MeshMotion`). Inside,
agglomerates (random dense packings of polydisperse spheres in a ball, see
:mod:`studies.packings`) bonded by Maxwell bonds of finite strength fall
onto its wall, are lifted, tumble and break; unbonded contacts (between
fragments, and with the drum's faces, edges and corners) are Hertz-Mindlin.

The study reports the fraction of broken bonds against the drum's
revolutions, and the drive torque: the mean, from one sample to the next,
of the torque the drum must exert about its axis to keep turning (minus the
particles' torque on it, ``meshes.torque``). Its NetCDF file carries the
geometry (particle radii, bond ends, the drum's triangles at every sample as
``triangle_vertices``), so that ``viscobond render drum.nc`` draws the drum
and the agglomerates.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.components.meshes import Meshes, Triangles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.studies.analysis import broken_fraction, with_geometry
from viscobond.studies.packings import Sphere, random_dense
from viscobond.studies.plotting import figure, label_axes, save, style
from viscobond.engine.system import System
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Maxwell
from viscobond.systems.contact_laws import HertzMindlin

#: SI units: 1 mm spheres (+-20 %) of a soft material (a wet granule), so
#: that the time step is large enough for whole revolutions; Maxwell bonds
#: relaxing in tau = eta / E = 50 ms, about a quarter of a revolution.
MATERIAL = dict(radius=1e-3, density=2500.0, young=5e6, poisson=0.3, viscosity=2.5e5,
                sigma_max=1.5e5, tau_max=1.5e5, radius_ratio=0.5, restitution=0.4,
                friction=0.5)
#: (drum radius, length) [m], angular velocity [rad/s], agglomerates, their
#: radius in sphere radii, revolutions, samples per revolution: full, smoke
SIZES = {False: dict(drum=(15e-3, 12e-3), omega=25.0, count=4, size=4.0, revolutions=3.0,
                     samples=40),
         True: dict(drum=(9e-3, 6e-3), omega=25.0, count=2, size=2.6, revolutions=0.08,
                    samples=150)}


def write_drum(path, radius, length, resolution=40):
    """The closed drum (axis y, centred at the origin) as an STL file."""
    import pyvista as pv

    drum = pv.Cylinder(center=(0.0, 0.0, 0.0), direction=(0.0, 1.0, 0.0), radius=radius,
                       height=length, resolution=resolution, capping=True).triangulate()
    drum.save(path)
    return path


def agglomerates(drum, count, size, seed):
    """``count`` agglomerates of radius ``size`` sphere radii on a circle of
    0.45 drum radii about the axis, in the drum's mid-plane: (position,
    radius, which agglomerate)."""
    m = MATERIAL
    r = m["radius"]
    radius_drum, length = drum
    R = size * r
    ring = 0.45 * radius_drum
    if ring + R >= radius_drum or 2 * R >= length or (
            count > 1 and 2 * ring * math.sin(math.pi / count) <= 2 * R):
        raise ValueError(f"drum: {count} agglomerates of radius {R} m do not fit in a drum "
                         f"of radius {radius_drum} m and length {length} m")
    position, radius, which = [], [], []
    for k in range(count):
        angle = 2 * math.pi * (k + 0.5) / count
        centre = [ring * math.cos(angle), 0.0, ring * math.sin(angle)]
        x, rad = random_dense(Sphere(centre, R), (np.array([0.8, 1.0, 1.2]) * r, [1, 2, 1]),
                              seed + k, fraction=0.45)
        position.append(x)
        radius.append(rad)
        which.append(np.full(len(rad), k))
    return np.vstack(position), np.concatenate(radius), np.concatenate(which)


class DriveTorque(System):
    """Adds up, step by step, the torque the drum must exert to keep turning:
    minus the particles' torque on it (``meshes.torque``) along its axis;
    ``total`` and ``steps`` are the sum [N m] and its count since the
    study last read them."""

    requires = ("meshes",)
    reads = ("meshes.torque", "meshes.angular_velocity")

    def __init__(self):
        super().__init__()
        self.total, self.steps = 0.0, 0

    def run(self, view):
        m = view.meshes
        axis = m.angular_velocity[0] / np.linalg.norm(m.angular_velocity[0])
        self.total -= float(m.torque[0] @ axis)
        self.steps += 1

    def mean(self):
        """The mean since the last call [N m], and start again."""
        value = self.total / max(self.steps, 1)
        self.total, self.steps = 0.0, 0
        return value


def build(out, smoke=False, seed=1):
    """The scene: the drum of :data:`SIZES` read from ``out/drum.stl``,
    the agglomerates, the pipeline. Returns (scene, sizes, dt)."""
    m, s = MATERIAL, SIZES[smoke]
    stl = write_drum(os.path.join(out, "drum.stl"), *s["drum"])
    position, radius, which = agglomerates(s["drum"], s["count"], s["size"], seed)
    particles = Particles()
    particles.add(position=position, radius=radius, density=m["density"])
    bonds = Bonds.from_gap(particles, 0.05 * m["radius"], radius_ratio=m["radius_ratio"],
                           young=m["young"], poisson=m["poisson"], viscosity=m["viscosity"],
                           sigma_max=m["sigma_max"], tau_max=m["tau_max"])
    # a bond only within an agglomerate
    keep = which[bonds.i] == which[bonds.j]
    if not keep.all():
        bonds = Bonds.from_pairs(particles, np.c_[bonds.i[keep], bonds.j[keep]],
                                 radius_ratio=m["radius_ratio"], young=m["young"],
                                 poisson=m["poisson"], viscosity=m["viscosity"],
                                 sigma_max=m["sigma_max"], tau_max=m["tau_max"])
    meshes, triangles = Meshes(), Triangles()
    meshes.add(origin=[0.0, 0.0, 0.0], angular_velocity=[0.0, s["omega"], 0.0])
    triangles.add_surface(stl, mesh=0)
    scene = Scene(particles, bonds, meshes=meshes, triangles=triangles, seed=seed)
    contact = HertzMindlin(young=m["young"], poisson=m["poisson"],
                           restitution=m["restitution"], friction=m["friction"])
    period = 2 * math.pi / s["omega"]
    # a quarter of sqrt(m / k) for the stiffest bond and its lighter sphere:
    # about 0.3 of vb.critical_timestep's estimate (its several bonds and
    # rotation lower a sphere's limit from 2 sqrt(m / k)); contacts are softer
    k = m["young"] * np.pi * bonds.radius**2 / bonds.length_init
    mass = np.minimum(particles.mass[bonds.i], particles.mass[bonds.j])
    dt = 0.25 * float(np.min(np.sqrt(mass / k)))
    law = Maxwell(relaxation="exponential")
    sample = max(1, round(period / s["samples"] / dt))
    scene.pipeline = default_pipeline(
        scene, law=law, contact=contact, gravity=(0, 0, -9.81),
        recorders=[Recorder(every(sample), "position", "intact", "broken_time"),
                   DriveTorque()])
    return scene, dict(s, sample=sample, period=period), dt


def run(out=".", smoke=False):
    """Tumble the agglomerates for the revolutions of :data:`SIZES`; write
    drum.stl, drum.nc (the returned Dataset) and drum.png into ``out``."""
    os.makedirs(out, exist_ok=True)
    scene, s, dt = build(out, smoke)
    steps = max(1, round(s["revolutions"] * s["period"] / dt / s["sample"])) * s["sample"]
    vertices, torque = [], []
    drive = next(x for x in scene.pipeline if isinstance(x, DriveTorque))
    t0 = time.perf_counter()
    for _ in range(steps // s["sample"]):
        # the Recorder samples the first step of each chunk: the drum's
        # corners of that instant go beside it, and the chunk's mean torque
        vertices.append(scene.triangles.vertices.copy())
        ds = scene.run(steps=s["sample"], dt=dt, progress=False)
        torque.append(drive.mean())
    elapsed = time.perf_counter() - t0
    ds = with_geometry(ds, scene.particles, scene.bonds)
    omega = s["omega"]
    ds = ds.assign_coords(revolutions=("time", ds.time.values * omega / (2 * math.pi)))
    ds["revolutions"].attrs.update(units="1", long_name="drum revolutions")
    ds["broken_fraction"] = broken_fraction(ds)
    ds["triangle_vertices"] = xr.DataArray(
        np.stack(vertices), dims=("time", "triangle", "corner", "xyz"),
        attrs=dict(units="m", long_name="corners of the drum's triangles"))
    ds["drive_torque"] = xr.DataArray(np.array(torque), dims=("time",), attrs=dict(
        units="N m", long_name="drive torque (mean from the sample to the next)"))
    ds.attrs.update(particles=len(scene.particles), bonds=len(scene.bonds),
                    triangles=len(scene.triangles), omega_rad_s=omega, dt_s=dt,
                    steps=scene.step, run_time_s=elapsed,
                    mesh_rebuilds=int(scene.contacts.build["mesh_count"]))
    ds.to_netcdf(os.path.join(out, "drum.nc"))
    _plot(out, ds)
    print(f"drum: {len(scene.particles)} particles in {s['count']} agglomerates, "
          f"{len(scene.bonds)} bonds, a drum of {len(scene.triangles)} triangles at "
          f"{omega} rad/s; {scene.step} steps of {dt:.3g} s in {elapsed:.1f} s")
    print(f"  {float(ds.revolutions[-1]):.3f} revolutions: broken fraction "
          f"{float(ds.broken_fraction[-1]):.3f}")
    return ds


@style()
def _plot(out, ds):
    fig, (a, b) = figure(nrows=2, figsize=(6, 6), sharex=True)
    a.plot(ds.revolutions, ds.broken_fraction, "-", color="C3", lw=1)
    a.set_title(f"Rotating drum: {ds.attrs['particles']} spheres, {ds.attrs['bonds']} "
                f"Maxwell bonds")
    label_axes(a, y=ds.broken_fraction)
    b.plot(ds.revolutions, ds.drive_torque, "-", lw=1)
    label_axes(b, x=ds.revolutions, y=ds.drive_torque)
    save(fig, out, "drum.png")
