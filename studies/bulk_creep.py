"""Bulk creep study: a periodic bonded simple-cubic sample crept under a
constant uniaxial stress held by a servo, then relaxed at constant strain.

The sample is an n x n x n simple cubic lattice of touching spheres (radius
r, spacing d = 2 r) filling a periodic cell (:class:`components.cell.Cell`,
:func:`studies.packings.periodic_cubic`), every neighbour pair bonded across
the boundary too (``Bonds.from_gap(..., cell=)``). A
:class:`systems.servo.Servo` on the cell's z axis sets the cell's
stretching rate L_zz so that its Love-Weber stress sigma_zz
(:class:`systems.periodic.CellStress`, tension positive) follows the
target sigma; the lateral cell sides stay fixed. After ``creep`` seconds the
servo is removed and the cell held (L = 0): the stress relaxes at constant
strain. Each bond law of :data:`LAWS` runs the same test: Maxwell with each
relaxation update (explicit, exponential, trapezoidal) and Burgers.

Closed forms of the lattice (loaded along a bond axis)
-------------------------------------------------------
Cut the sample by a plane z = const: it crosses one axial bond per lattice
site of the plane, n^2 bonds on the cell's section (n d)^2, so each axial
bond carries the stress times the cell's cross-section per bond,

    F = sigma d^2,

and the lateral bonds carry nothing (an axial stretch moves no pair of a
lateral bond apart: both its spheres have the same z). The Love-Weber
stress of the cell, (1 / V) sum F l_z over the n^3 axial bonds with
V = n^2 d^2 n l_z, is the same F / d^2. A bond of section A = pi R_b^2 and
initial length L_init = d - 2 sqrt(r^2 - R_b^2) (SPEC.md's surface length,
not the spacing d) stretches by delta = d eps when the cell's strain is
eps = H_zz / H_zz(0) - 1, and SPEC's Maxwell law for its normal force is

    dF/dt = (E A / L_init) d delta/dt - F / tau,       tau = eta / E.

- Creep, F = sigma d^2 held: d delta/dt = F L_init / (E A tau), so the
  strain rate is

      eps' = sigma d L_init / (A eta) = sigma / (M tau),    M = E A / (L_init d),

  M the lattice's axial modulus (its instantaneous strain is sigma / M).
  (As a bond's extension rate: d delta/dt = sigma d^2 L_init / (A eta); with
  L_init = d it is sigma d^2 / (A eta) per unit length of bond.)
- Relaxation, delta held: F(t) = F(t1) exp(-(t - t1) / tau): the stress
  relaxes with the relaxation time tau = eta / E.

The discrete updates keep the creep rate exactly: with z = dt / tau a
constant F needs k dd = F z per step for the explicit factor (1 - z), the
exponential update and the trapezoidal one alike. Their relaxation factors
per step, 1 - z, e^-z and (1 - z/2) / (1 + z/2), give the relaxation times
-dt / ln(factor): tau (1 - z/2 + ...) for the explicit update, tau exactly,
tau (1 + z^2 / 12 + ...): with dt = tau / 4000 all within 1.3e-4 of tau.

The servo (Servo's docstring) settles with q = dt gain M = 0.8 and then
lags a sample creeping at eps' by e / sigma = eps' / (gain sigma) =
dt / (q tau) = 3.1e-4; Burgers' Kelvin arm (kelvin_young = E,
kelvin_viscosity = eta) doubles the initial creep rate, so the lag, 6.2e-4.
The study reports the largest stress error after the settling time (the
loading at the servo's strain-rate limit and 20 steps) and compares the
measured creep rate (a straight-line fit of eps(t) after the settling time)
with sigma_measured / (M tau), and the relaxation time (a fit of ln sigma(t))
with eta / E, for the Maxwell cases; Burgers is there for the servo.
"""

from __future__ import annotations

import os
import time

import numpy as np
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, critical_timestep, default_pipeline, every
from viscobond.studies.packings import periodic_cubic
from viscobond.studies.plotting import figure, label_axes, save, style
from viscobond.systems import Recorder, Servo
from viscobond.systems.bond_laws import Burgers, Maxwell

#: SI units: 1 mm spheres, bonds of half their radius
MATERIAL = dict(radius=0.5e-3, density=2500.0, young=1e8, poisson=0.3, radius_ratio=0.5)
#: the laws compared, by case name
LAWS = {"maxwell-explicit": Maxwell("explicit"), "maxwell-exponential": Maxwell("exponential"),
        "maxwell-trapezoidal": Maxwell("trapezoidal"), "burgers": Burgers()}
#: lattice sites per side, tau / dt, creep and relaxation spans [tau],
#: samples per phase: full, smoke
SIZES = {False: dict(counts=8, ratio=4000, creep=1.0, relax=2.0, samples=200),
         True: dict(counts=3, ratio=4000, creep=0.1, relax=0.1, samples=40)}
#: target stress [Pa] (tension), servo's q = dt gain M, loading steps at the rate limit
STRESS, Q, LOADING = 1e5, 0.8, 40


def lattice(counts, law):
    """The periodic bonded lattice (scene, d, A, L_init)."""
    m = MATERIAL
    r = m["radius"]
    x, radius, cell = periodic_cubic(r, 2 * r, (counts,) * 3)
    p = Particles()
    p.add(position=x, radius=radius, density=m["density"])
    extra = {}
    if isinstance(law, Burgers):
        extra = dict(kelvin_young=m["young"])  # kelvin_viscosity set with eta below
    b = Bonds.from_gap(p, 1e-9 * r, cell=cell, radius_ratio=m["radius_ratio"],
                       young=m["young"], poisson=m["poisson"], **extra)
    return Scene(p, b, cell=cell), 2 * r, np.pi * (m["radius_ratio"] * r) ** 2, \
        float(b.length_init[0])


def case(law, s):
    """One law's creep and relaxation: (time, strain, stress, phase) and the
    constants (dt, tau, M, sigma, settle time, creep end)."""
    scene, d, area, l_init = lattice(s["counts"], law)
    young = MATERIAL["young"]
    dt = 0.5 * float(critical_timestep(scene, law=law))  # the bonds across the cell too
    tau = s["ratio"] * dt
    b = scene.bonds
    b.viscosity = np.full(len(b), young * tau)
    if isinstance(law, Burgers):
        b.kelvin_viscosity = np.full(len(b), young * tau)
    modulus = young * area / (l_init * d)
    rate_limit = STRESS / modulus / (LOADING * dt)
    servo = Servo(STRESS, gain=Q / (dt * modulus), max_speed=rate_limit, cell="z")
    creep_steps = round(s["creep"] * tau / dt)
    relax_steps = round(s["relax"] * tau / dt)
    k = max(1, creep_steps // s["samples"])
    h0 = scene.cell.matrix[0, 2, 2]
    parts = []
    for steps, servos in ((creep_steps, [servo]), (relax_steps, [])):
        if not servos:
            scene.cell.velocity_gradient = np.zeros((1, 3, 3))  # hold the strain
        scene.pipeline = default_pipeline(scene, law=law, breakage=False, servos=servos,
                                          recorders=[Recorder(every(k), "cell.stress",
                                                              "cell.matrix")])
        ds = scene.run(steps=steps, dt=dt, progress=False)
        parts.append(ds)
    t = np.concatenate([p.time.values for p in parts])
    strain = np.concatenate([p.cell_matrix.values[:, 0, 2, 2] for p in parts]) / h0 - 1
    stress = np.concatenate([p.cell_stress.values[:, 0, 2, 2] for p in parts])
    phase = np.concatenate([np.full(p.sizes["time"], n) for n, p in enumerate(parts)])
    settle = (LOADING + 20) * dt
    constants = dict(dt=dt, tau=tau, modulus=modulus, settle=settle, creep_end=creep_steps * dt,
                     particles=len(scene.particles), bonds=len(b), steps=scene.step)
    return (t, strain, stress, phase), constants


def analyse(t, strain, stress, phase, c):
    """The case's measures: hold error, creep rate and relaxation time, each
    with its closed form (see the module docstring)."""
    held = (phase == 0) & (t >= c["settle"])
    hold_error = float(np.abs(stress[held] / STRESS - 1).max())
    rate = float(np.polyfit(t[held], strain[held], 1)[0])
    sigma = float(stress[held].mean())
    rate_closed = sigma / (c["modulus"] * c["tau"])
    relaxing = phase == 1
    slope = float(np.polyfit(t[relaxing], np.log(stress[relaxing]), 1)[0])
    return dict(hold_error=hold_error, creep_rate=rate, creep_rate_closed=rate_closed,
                creep_rate_error=abs(rate / rate_closed - 1), relaxation_time=-1.0 / slope,
                relaxation_time_closed=c["tau"],
                relaxation_time_error=abs(-1.0 / slope / c["tau"] - 1))


def run(out=".", smoke=False):
    """Creep and relax the lattice with every law of :data:`LAWS`; write
    bulk_creep.nc (the returned Dataset) and bulk_creep.png into ``out``."""
    os.makedirs(out, exist_ok=True)
    s = SIZES[bool(smoke)]
    series, measures, consts = [], [], []
    t0 = time.perf_counter()
    for name, law in LAWS.items():
        data, c = case(law, s)
        series.append(data)
        consts.append(c)
        measures.append(analyse(*data, c))
    elapsed = time.perf_counter() - t0
    t = series[0][0]
    ds = xr.Dataset(coords=dict(law=list(LAWS), time=("time", t, dict(units="s",
                                                                       long_name="time"))))
    ds["strain"] = (("law", "time"), np.stack([d[1] for d in series]),
                    dict(units="1", long_name="axial strain of the cell"))
    ds["stress"] = (("law", "time"), np.stack([d[2] for d in series]),
                    dict(units="Pa", long_name="axial Love-Weber stress of the cell"))
    ds["phase"] = (("time",), series[0][3].astype(np.int8),
                   dict(units="1", long_name="0: creep under the servo, 1: relaxation"))
    units = dict(hold_error="1", creep_rate="s-1", creep_rate_closed="s-1",
                 creep_rate_error="1", relaxation_time="s", relaxation_time_closed="s",
                 relaxation_time_error="1")
    for key, unit in units.items():
        values = np.array([m[key] for m in measures])
        if "burgers" in LAWS and key != "hold_error":
            values[list(LAWS).index("burgers")] = np.nan  # no Maxwell closed form
        ds[key] = (("law",), values, dict(units=unit, long_name=key.replace("_", " ")))
    c = consts[0]
    ds.attrs.update(target_stress_Pa=STRESS, servo_q=Q, dt_s=c["dt"], tau_s=c["tau"],
                    axial_modulus_Pa=c["modulus"], settle_time_s=c["settle"],
                    creep_end_s=c["creep_end"], particles=c["particles"], bonds=c["bonds"],
                    steps=c["steps"], run_time_s=elapsed)
    ds.to_netcdf(os.path.join(out, "bulk_creep.nc"))
    _plot(out, ds)
    print(f"bulk-creep: {c['particles']} spheres, {c['bonds']} bonds in a periodic cell, "
          f"sigma = {STRESS:g} Pa, tau = {c['tau']:.3g} s = {s['ratio']} dt; "
          f"{len(LAWS)} laws in {elapsed:.1f} s")
    print(f"  {'law':<22}{'hold error':>12}{'creep rate err':>16}{'tau err':>12}")
    for name in LAWS:
        row = ds.sel(law=name)
        print(f"  {name:<22}{float(row.hold_error):>12.2e}{float(row.creep_rate_error):>16.2e}"
              f"{float(row.relaxation_time_error):>12.2e}")
    return ds


@style()
def _plot(out, ds):
    fig, (a, b) = figure(nrows=2, figsize=(6, 6), sharex=True)
    for name in ds.law.values:
        row = ds.sel(law=name)
        a.plot(ds.time, row.strain, "-", lw=1, label=str(name))
        b.plot(ds.time, row.stress / ds.attrs["target_stress_Pa"], "-", lw=1)
    a.axvline(ds.attrs["creep_end_s"], color="0.5", lw=0.5)
    b.axvline(ds.attrs["creep_end_s"], color="0.5", lw=0.5)
    a.set_title(f"Bulk creep and relaxation: {ds.attrs['particles']} spheres, periodic cell")
    a.legend(fontsize="small")
    label_axes(a, y=ds.strain)
    label_axes(b, x=ds.time, y=("stress / target", "1"))
    save(fig, out, "bulk_creep.png")
