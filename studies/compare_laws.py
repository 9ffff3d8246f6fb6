"""Law comparison study: the same bonded pair run with every bond law, a creep
test and a relaxation test each, against the laws' closed forms.

The scene
---------
Two equal spheres (radius r, centres 2 r apart along x), one bond, sphere 0
clamped. Every law reads the same material columns: the spring E
(``young``), the dashpot eta (``viscosity``) and, for Burgers, a Kelvin arm
(``kelvin_young`` = E, ``kelvin_viscosity`` = 2 eta). Per unit
elongation along the bond, with A = pi R_b^2::

    k = E A / L_init,  c = eta A / L_init,  k_K = E_K A / L_init,  c_K = eta_K A / L_init

and the Maxwell relaxation time tau = c / k = eta / E. Elastic ignores eta;
Kelvin-Voigt puts k and c in parallel, Maxwell in series, Burgers is
Maxwell (k, c) in series with Kelvin-Voigt (k_K, c_K). Only the normal
direction is loaded, along x: no shear, no moments, no geometric
non-linearity (every law is linear along a fixed axis).

Relaxation (no inertia)
-----------------------
Both spheres prescribed: sphere 1 moves at v = x0 / t_r for t_r = tau / 20,
then holds. Each law's closed form is its relaxation modulus
G(t) = k_inf + sum_i g_i exp(-r_i t) + c_0 delta(t) (:func:`model`)
through Boltzmann's integral, F(t) = int_0^t G(t - s) x'(s) ds::

    F = k_inf x(t) + c_0 x'(t) + sum_i (g_i v / r_i) e^{-r_i (t - min(t, t_r))}
                                  (1 - e^{-r_i min(t, t_r)})

with x'(t) the velocity over the step before the sample (v for
0 < t <= t_r, 0 after). Elastic G = k; Kelvin-Voigt G = k + c delta(t);
Maxwell G = k e^{-t / tau}; Burgers (Findley, Lai and Onaran 1976, ch. 5,
as in the law's docstring) G = [(q1 - q2 r1) e^{-r1 t} - (q1 - q2 r2) e^{-r2 t}] / D
with p1 = c / k + c / k_K + c_K / k_K, p2 = c c_K / (k k_K), q1 = c,
q2 = c c_K / k_K, D = sqrt(p1^2 - 4 p2), r1 r2 = 1 / p2, r1 + r2 = p1 / p2.
The sphere moves at constant velocity over every step, so the updates that
are exact for constant velocity (Maxwell's and Burgers' "exponential") and
the laws that hold no viscous state (Elastic, Kelvin-Voigt) must meet the
closed form to round-off; the explicit updates are first order in
dt / tau.

Creep (with inertia)
--------------------
Sphere 1 (mass m) is free under a constant pull P along the bond from rest.
Inertia rings the spring (w0 = sqrt(k / m), w0 tau = 10), so the closed form
is the exact solution of the linear ODE of the law with the mass::

    m x'' = P - F,   F = k_inf x + c_0 x' + sum_i F_i,   F_i' = g_i x' - r_i F_i

from rest, by the matrix exponential of its (augmented) matrix
(:func:`creep`, :func:`expm`). Without the mass it is the textbook creep
P J(t) (:func:`compliance`), shown dotted in the plot: Elastic J = 1 / k,
Kelvin-Voigt (1 - e^{-t k / c}) / k, Maxwell 1 / k + t / c, Burgers
1 / k + t / c + (1 - e^{-t k_K / c_K}) / k_K. Leapfrog is second order; the
laws' explicit updates and Kelvin-Voigt's dashpot (which acts on the
half-step velocity) add first-order terms.

The time step resolves every time scale: dt = tau / 2000 (smoke) or
tau / 8000, w0 dt = 0.005 or 0.00125 (Burgers' fast relaxation rate is
about 4.6 / tau). Errors are the largest deviation over
the run relative to the largest value of the closed form.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass

import numpy as np
import xarray as xr

import viscobond.systems.bond_laws as bond_laws
from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, System, default_pipeline, every
from viscobond.studies.analysis import bond_strain, with_geometry
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems import Leapfrog, PointLoad, Recorder
from viscobond.systems.bond_laws.base import RELAXATION, BondLaw

#: The pair (SI units): 1 mm spheres, a bond of half their radius, a soft binder.
MATERIAL = {"radius": 1e-3, "radius_ratio": 0.5, "young": 1e8, "poisson": 0.3,
            "density": 2500.0}
#: Dimensionless set-up: w0 tau, the ramp t_r / tau, the run t_end / tau, the
#: load P / (k L_init) and the stretch x0 / L_init, the Kelvin arm's E_K / E
#: and eta_K / eta (Burgers).
W0_TAU, RAMP, END, STRAIN, KELVIN_YOUNG, KELVIN_VISCOSITY = 10.0, 0.05, 4.0, 1e-2, 1.0, 2.0
#: Samples per run.
SAMPLES = 500


# -- closed forms ---------------------------------------------------------------------
@dataclass(frozen=True)
class Model:
    """The axial relaxation modulus of a law, force per elongation [N/m]:
    G(t) = stiffness + sum_i weights[i] exp(-rates[i] t) + dashpot delta(t)."""

    stiffness: float = 0.0
    dashpot: float = 0.0
    weights: tuple = ()
    rates: tuple = ()


def burgers_model(k, c, k_K, c_K):
    """Burgers' relaxation modulus (Findley, Lai and Onaran 1976, ch. 5):
    the two rates r1 < r2 as the roots of p2 r^2 - p1 r + 1, r1 = 2 / (p1 + D)
    (no cancellation), r2 = 1 / (p2 r1); weights (q1 - q2 r1) / D and
    -(q1 - q2 r2) / D."""
    p1, p2 = c / k + c / k_K + c_K / k_K, c * c_K / (k * k_K)
    q1, q2 = c, c * c_K / k_K
    D = math.sqrt(p1 * p1 - 4 * p2)
    r1 = 2 / (p1 + D)
    r2 = 1 / (p2 * r1)
    return Model(weights=((q1 - q2 * r1) / D, -(q1 - q2 * r2) / D), rates=(r1, r2))


#: Per law class: its relaxation modulus and its creep compliance J(t) [m/N]
#: from (k, c, k_K, c_K) of the module docstring.
LAWS = {
    "Elastic": (lambda k, c, kK, cK: Model(stiffness=k),
                lambda t, k, c, kK, cK: np.full_like(t, 1 / k)),
    "KelvinVoigt": (lambda k, c, kK, cK: Model(stiffness=k, dashpot=c),
                    lambda t, k, c, kK, cK: -np.expm1(-t * k / c) / k),
    "Maxwell": (lambda k, c, kK, cK: Model(weights=(k,), rates=(k / c,)),
                lambda t, k, c, kK, cK: 1 / k + t / c),
    "Burgers": (burgers_model,
                lambda t, k, c, kK, cK: 1 / k + t / c - np.expm1(-t * kK / cK) / kK),
}


def relaxation(model, x0, ramp, t):
    """F(t) [N] for the elongation x0 t / ramp (t <= ramp), x0 after, from
    rest (module docstring); t (n,) [s]."""
    t = np.asarray(t, dtype=np.float64)
    v = x0 / ramp
    on = np.minimum(t, ramp)
    force = model.stiffness * v * on + model.dashpot * np.where((t > 0) & (t <= ramp), v, 0.0)
    for g, r in zip(model.weights, model.rates):
        force = force - g * v / r * np.exp(-r * (t - on)) * np.expm1(-r * on)
    return force


def creep(model, mass, load, t):
    """Elongation x(t) [m] of the mass under the constant pull from rest, the
    exact solution of the module docstring's linear ODE at the equally
    spaced times t (n,) [s], t[0] = 0.

    In the units x: load / k, time: 1 / w0 (k the largest stiffness the mass
    sees at once, k_inf + sum g_i, and w0 = sqrt(k / m)), the state
    y = (x, x', F_1 .. F_n, 1) obeys y' = M y with M of order one; its
    sample-to-sample propagator is expm(M h)."""
    k = model.stiffness + sum(model.weights)
    w0 = math.sqrt(k / mass)
    n = len(model.rates)
    M = np.zeros((n + 3, n + 3))
    M[0, 1] = 1.0                                   # x' = v
    M[1, 0] = -model.stiffness / k                  # v' = P / m - F / m
    M[1, 1] = -model.dashpot * w0 / k
    M[1, 2:2 + n] = -1.0
    M[1, -1] = 1.0
    for i, (g, r) in enumerate(zip(model.weights, model.rates)):
        M[2 + i, 1], M[2 + i, 2 + i] = g / k, -r / w0
    h = np.diff(t)
    if len(t) > 1 and not np.allclose(h, h[0], rtol=1e-9, atol=0):
        raise ValueError("compare_laws.creep: the times must be equally spaced")
    step = expm(M * w0 * h[0]) if len(t) > 1 else None
    y = np.zeros((len(t), n + 3))
    y[0, -1] = 1.0
    for s in range(1, len(t)):
        y[s] = step @ y[s - 1]
    return y[:, 0] * load / k


def expm(a):
    """e^a of a small square matrix: the Taylor series of a / 2^s (1-norm at
    most 1/2, 18 terms: truncation below 1e-22) squared s times."""
    a = np.asarray(a, dtype=np.float64)
    norm = np.abs(a).sum(axis=0).max()
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0 else 0
    b = a / 2.0**squarings
    term = total = np.eye(len(a))
    for k in range(1, 19):
        term = term @ b / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def compliance(name, t, k, c, kK, cK):
    """Textbook (inertia-free) creep compliance J(t) [m/N] of law ``name``."""
    return LAWS[name][1](np.asarray(t, dtype=np.float64), k, c, kK, cK)


def model(name, k, c, kK, cK):
    """The :class:`Model` of law ``name``."""
    return LAWS[name][0](k, c, kK, cK)


# -- scene ------------------------------------------------------------------------------
class Ramp(System):
    """Replaces the integrator for prescribed particles: the velocity that
    carries them over step k is ``velocity`` for k < ``steps`` (the ramp),
    zero after (the hold); x <- x + v dt."""

    requires = ("particles",)
    writes = ("particles.position", "particles.velocity")
    advances_time = True

    def __init__(self, velocity, steps):
        super().__init__()
        self.velocity = np.asarray(velocity, dtype=np.float64)
        self.steps = int(steps)

    def run(self, view):
        p = view.particles
        p.velocity[:] = self.velocity if view.step < self.steps else 0.0
        p.position[:] += p.velocity * view.dt


def entries():
    """(name, law) for every law class exported by systems.bond_laws, one per
    relaxation update where the law has the option ("Maxwell-explicit")."""
    out = []
    for name in bond_laws.__all__:
        cls = getattr(bond_laws, name)
        if not (isinstance(cls, type) and issubclass(cls, BondLaw)) or cls is BondLaw:
            continue
        if "relaxation" in cls.options:
            out += [(f"{name}-{mode}", cls(relaxation=mode)) for mode in RELAXATION]
        else:
            out.append((name, cls()))
    return out


def pair(prescribed):
    """The two spheres along x (sphere 0 clamped; sphere 1 prescribed at rest
    or free) and their bond, elastic; the laws' columns are set by
    :func:`material`."""
    m = MATERIAL
    held = {"prescribed_velocity": [0.0, 0.0, 0.0], "prescribed_angular_velocity": [0.0, 0.0, 0.0]}
    particles = Particles()
    particles.add(position=[0.0, 0.0, 0.0], radius=m["radius"], density=m["density"], **held)
    particles.add(position=[2 * m["radius"], 0.0, 0.0], radius=m["radius"], density=m["density"],
                  **(held if prescribed else {}))
    bonds = Bonds.from_pairs(particles, [(0, 1)], radius_ratio=m["radius_ratio"],
                             young=m["young"], poisson=m["poisson"])
    return particles, bonds


def constants():
    """k, m, w0, tau, eta, L_init of the pair (SI units)."""
    particles, bonds = pair(False)
    area = math.pi * float(bonds.radius[0]) ** 2
    length = float(bonds.length_init[0])
    k = MATERIAL["young"] * area / length
    mass = float(particles.mass[1])
    w0 = math.sqrt(k / mass)
    tau = W0_TAU / w0
    return {"k": k, "mass": mass, "w0": w0, "tau": tau, "viscosity": MATERIAL["young"] * tau,
            "area": area, "length_init": length}


def material(law):
    """The law's material columns (those it reads; the others stay inf)."""
    c = constants()
    reads = set(law.reads)
    values = {"viscosity": c["viscosity"], "kelvin_young": KELVIN_YOUNG * MATERIAL["young"],
              "kelvin_viscosity": KELVIN_VISCOSITY * c["viscosity"]}
    return {name: (value if f"bonds.{name}" in reads else np.inf)
            for name, value in values.items()}


def simulate(law, columns, mode, dt, steps, sample, ramp):
    """Run the pair with ``law`` and material ``columns``: mode "creep" (the
    pull P on sphere 1) or "relaxation" (the stretch over ``ramp`` steps,
    then hold). Returns the Dataset (position, force_normal every ``sample``
    steps, 0 .. steps, and the pair's geometry: see
    :func:`studies.analysis.with_geometry`)."""
    c = constants()
    particles, bonds = pair(mode == "relaxation")
    for name, value in columns.items():
        setattr(bonds, name, value)
    scene = Scene(particles, bonds, seed=0)
    loads = [] if mode == "relaxation" else [
        PointLoad([1], force=(STRAIN * c["k"] * c["length_init"], 0.0, 0.0))]
    scene.pipeline = default_pipeline(scene, law=law, breakage=False, loads=loads,
                                      recorders=[Recorder(every(sample), "position",
                                                          "force_normal")])
    if mode == "relaxation":
        assert isinstance(scene.pipeline[-1], Leapfrog)
        velocity = np.array([[0.0, 0, 0], [STRAIN * c["length_init"] / (ramp * dt), 0, 0]])
        scene.pipeline[-1] = Ramp(velocity, ramp)
    return with_geometry(scene.run(steps=steps + 1, dt=dt, progress=False), particles, bonds)


def named(laws):
    """(name, law) for laws of a user's: the class name, and the relaxation
    update where the law has one."""
    out = []
    for law in laws:
        if not isinstance(law, BondLaw):
            raise TypeError(f"compare_laws.run: laws: expected bond laws, got {law!r}")
        mode = getattr(law, "relaxation", None)
        out.append((f"{type(law).__name__}-{mode}" if mode else type(law).__name__, law))
    return out


def _own_model(law, consts):
    """The :class:`Model` of a user's law (its ``relaxation_modulus``)."""
    got = law.relaxation_modulus(*consts)
    return got if isinstance(got, Model) else Model(**{k: (tuple(v) if k in ("weights", "rates")
                                                          else float(v))
                                                       for k, v in dict(got).items()})


# -- the study ----------------------------------------------------------------------------
def run(out=".", smoke=False, laws=(), builtin=True):
    """Creep and relaxation of the pair for every law (and relaxation update),
    stacked along ``law``; writes compare_laws.nc and compare_laws.png into
    ``out``, prints the table of errors, returns the Dataset.

    ``laws``: laws of your own to add (after the built-in ones, or alone with
    ``builtin=False``; ``viscobond study compare-laws --law SCRIPT.py:NAME``).
    Each gives its closed form as a method ``relaxation_modulus(k, c, k_K,
    c_K)`` returning the axial relaxation modulus per elongation [N/m] as a
    :class:`Model` or a dict of its fields (``stiffness``, ``dashpot``,
    ``weights``, ``rates``), from the module docstring's k, c, k_K, c_K;
    the creep closed form follows from it, and ``creep_quasi_static`` from
    an optional ``creep_compliance(t, k, c, k_K, c_K)`` (NaN without). It
    reads the pair's columns as the built-in laws do (``material``: young,
    viscosity, the Kelvin arm's where it reads them).

    Variables (law, time): creep_elongation (simulated), creep_exact (the
    closed form with inertia), creep_quasi_static (P J(t), no inertia),
    relaxation_force (simulated, tension > 0) and relaxation_exact; (law,
    time, particle, xyz): position (of the creep test); (law,):
    creep_error, relaxation_error, relaxation_mode, and the material columns
    young, viscosity, kelvin_young, kelvin_viscosity [Pa, Pa s] (inf: not
    read by the law); the pair's geometry (``radius`` (particle,), ``i``,
    ``j``, ``bond_radius``, ... (bond,)), so that ``viscobond render
    compare_laws.nc --select law=NAME`` draws one law's creep. attrs: each
    law's repr and parameters (``law_<name>``), the set-up (k, m, tau, dt,
    P, x0, ...).
    """
    os.makedirs(out, exist_ok=True)
    c = constants()
    per_tau = 2000 if smoke else 8000
    dt = c["tau"] / per_tau
    steps = int(round(END * per_tau))
    sample = steps // SAMPLES
    ramp_steps = int(round(RAMP * per_tau))
    load, x0, ramp = STRAIN * c["k"] * c["length_init"], STRAIN * c["length_init"], ramp_steps * dt
    to_bond = lambda modulus: modulus * c["area"] / c["length_init"]  # [Pa] -> [N/m]
    names, rows, attrs = [], [], {}
    clock = _time.perf_counter()
    for name, law in [*(entries() if builtin else []), *named(laws)]:
        base = type(law).__name__
        own = hasattr(law, "relaxation_modulus")
        if base not in LAWS and not own:
            print(f"compare-laws: no closed form for {base}; left out")
            continue
        columns = material(law)
        consts = (c["k"], *(to_bond(columns[name]) for name in
                            ("viscosity", "kelvin_young", "kelvin_viscosity")))
        law_model = _own_model(law, consts) if own else model(base, *consts)
        creep_ds, relax_ds = (simulate(law, columns, mode, dt, steps, sample, ramp_steps)
                              for mode in ("creep", "relaxation"))
        t = creep_ds.time.values
        assert np.array_equal(t, relax_ds.time.values)
        elongation = (bond_strain(creep_ds, creep_ds) * creep_ds.length_init).values[:, 0]
        force = relax_ds.force_normal.values[:, 0, 0]  # on sphere 0, along +x: tension
        rows.append({
            "position": creep_ds.position.values,
            "creep_elongation": elongation,
            "creep_exact": creep(law_model, c["mass"], load, t),
            "creep_quasi_static": load * (
                np.asarray(law.creep_compliance(t, *consts)) if hasattr(law, "creep_compliance")
                else np.full_like(t, np.nan) if own else compliance(base, t, *consts)),
            "relaxation_force": force,
            "relaxation_exact": relaxation(law_model, x0, ramp, t),
            "columns": columns,
            "mode": getattr(law, "relaxation", "-"),
        })
        names.append(name)
        attrs[f"law_{name.replace('-', '_')}"] = repr(law)
        for key, value in law.parameters().items():
            attrs[f"law_{name.replace('-', '_')}_{key}"] = str(value)
    elapsed = _time.perf_counter() - clock

    def stack(key):
        return np.stack([r[key] for r in rows])

    dims = ("law", "time")
    ds = xr.Dataset(
        {"creep_elongation": (dims, stack("creep_elongation"),
                              {"units": "m", "long_name": "elongation under the pull"}),
         "creep_exact": (dims, stack("creep_exact"),
                         {"units": "m", "long_name": "closed form with inertia"}),
         "creep_quasi_static": (dims, stack("creep_quasi_static"),
                                {"units": "m", "long_name": "P J(t), no inertia"}),
         "relaxation_force": (dims, stack("relaxation_force"),
                              {"units": "N", "long_name": "bond tension, ramp then hold"}),
         "relaxation_exact": (dims, stack("relaxation_exact"),
                              {"units": "N", "long_name": "closed form (Boltzmann)"}),
         "relaxation_mode": ("law", [r["mode"] for r in rows]),
         "position": (("law", "time", "particle", "xyz"), stack("position"),
                      {**creep_ds.position.attrs, "long_name": "centre position, creep test"})},
        coords={"law": names, "time": ("time", t, {"units": "s"})})
    geometry = [name for name in creep_ds.data_vars if "time" not in creep_ds[name].dims]
    ds = ds.merge(creep_ds[geometry])
    for key in ("young", "viscosity", "kelvin_young", "kelvin_viscosity"):
        unit = "Pa" if key.endswith("young") else "Pa s"
        values = [MATERIAL["young"] if key == "young" else r["columns"][key] for r in rows]
        ds[key] = ("law", np.array(values, dtype=np.float64), {"units": unit})
    for test, sim in (("creep", "creep_elongation"), ("relaxation", "relaxation_force")):
        exact = ds[f"{test}_exact"]
        ds[f"{test}_error"] = (np.abs(ds[sim] - exact).max("time") / np.abs(exact).max("time")
                               ).assign_attrs(units="1", long_name=f"{test}: largest deviation "
                                              "/ largest closed-form value")
    ds.attrs.update(attrs)
    ds.attrs.update(k_N_m=c["k"], mass_kg=c["mass"], w0_rad_s=c["w0"], tau_s=c["tau"],
                    dt_s=dt, steps=steps, load_N=load, stretch_m=x0, ramp_s=ramp,
                    length_init_m=c["length_init"], wall_time_s=elapsed,
                    **{f"material_{k}": v for k, v in MATERIAL.items()})
    ds.to_netcdf(os.path.join(out, "compare_laws.nc"))
    _plot(out, ds)
    print(f"compare-laws: {len(names)} laws, dt = tau / {per_tau} (w0 dt = "
          f"{W0_TAU / per_tau:.3g}), {steps} steps per run, in {elapsed:.1f} s")
    print(f"  {'law':<22}{'mode':<13}{'creep error':>13}{'relaxation error':>18}")
    for name, mode in zip(names, ds.relaxation_mode.values):
        print(f"  {name:<22}{mode:<13}{float(ds.creep_error.sel(law=name)):13.2e}"
              f"{float(ds.relaxation_error.sel(law=name)):18.2e}")
    return ds


@style()
def _plot(out, ds):
    tau, k, load, x0 = (ds.attrs[k] for k in ("tau_s", "k_N_m", "load_N", "stretch_m"))
    s = ds.time.values / tau
    fig, axes = figure(nrows=2, ncols=2, figsize=(11, 7.5), sharex=True)
    (creep_ax, relax_ax), (creep_err, relax_err) = axes
    colours = {}
    for name in ds.law.values:
        base = name.split("-")[0]
        colour = colours.setdefault(base, f"C{len(colours)}")
        dashes = "--" if name.endswith("exponential") else "-"
        row = ds.sel(law=name)
        creep_ax.plot(s, row.creep_elongation * k / load, dashes, color=colour, label=name)
        relax_ax.plot(s, row.relaxation_force / (k * x0), dashes, color=colour, label=name)
        for ax, sim, exact in ((creep_err, row.creep_elongation, row.creep_exact),
                               (relax_err, row.relaxation_force, row.relaxation_exact)):
            err = np.abs(sim - exact) / np.abs(exact).max()
            ax.semilogy(s, np.maximum(err, 1e-17), dashes, color=colour, lw=1, label=name)
    for name in dict.fromkeys(n.split("-")[0] for n in ds.law.values):
        row = ds.sel(law=next(n for n in ds.law.values if n.split("-")[0] == name))
        creep_ax.plot(s, row.creep_exact * k / load, ":", color="k", lw=1)
        creep_ax.plot(s, row.creep_quasi_static * k / load, "-", color="0.6", lw=3,
                      alpha=0.4, zorder=0)
        relax_ax.plot(s, row.relaxation_exact / (k * x0), ":", color="k", lw=1)
    creep_ax.plot([], [], ":", color="k", label="closed form")
    creep_ax.plot([], [], "-", color="0.6", lw=3, alpha=0.4, label="no inertia: P J(t)")
    peak = float(ds.relaxation_exact.max()) / (k * x0)
    creep_ax.set(ylabel=label(r"elongation $x\,k/P$", "1"),
                 title="Creep: constant pull $P$ on the free sphere")
    relax_ax.set(ylabel=label(r"tension $F/(k\,x_0)$", "1"), ylim=(-0.05, 1.3),
                 title=f"Relaxation: stretch $x_0$ over {ds.attrs['ramp_s'] / tau:g}"
                       r" $\tau$, then hold")
    relax_ax.text(0.98, 0.8, f"Elastic and Kelvin-Voigt hold $k x_0$ (lines on top of each "
                  f"other);\nKelvin-Voigt's dashpot peaks at {peak:.0f} $k x_0$ during "
                  f"the ramp", transform=relax_ax.transAxes, ha="right", fontsize=8)
    fig.suptitle(f"One bond, every law: $k = EA/L_{{init}}$, $\\tau = \\eta/E$, "
                 f"$w_0\\tau$ = {ds.attrs['w0_rad_s'] * tau:.0f} ($w_0^2 = k/m$), "
                 f"dt = $\\tau$/{tau / ds.attrs['dt_s']:.0f}")
    error = label("|simulation - closed form| / max", "1")
    creep_err.set(xlabel=label(r"time / $\tau$  ($\tau = \eta / E$)", "1"), ylabel=error,
                  ylim=(1e-17, 1e-1))
    relax_err.set(xlabel=label(r"time / $\tau$", "1"), ylabel=error, ylim=(1e-17, 1e-1))
    for ax in (creep_err, relax_err):
        ax.axhline(1e-3, color="k", lw=0.8, ls="-.")
        ax.text(0.01, 1.4e-3, "1e-3", transform=ax.get_yaxis_transform(), fontsize=7)
    creep_ax.legend(ncol=2, loc="upper left")
    relax_err.legend(ncol=2, loc="center right")
    save(fig, out, "compare_laws.png")
