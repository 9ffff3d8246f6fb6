"""Dynamic mechanical analysis study: E'(w), E''(w) and tan delta of one
bond for every viscoelastic law, and of a chain and a block of Maxwell
bonds, against the laws' closed forms.

What runs
---------
1. One bond (:func:`studies.characterisation.bond`: two prescribed spheres,
   no free mass, so no inertia at any frequency), for Maxwell, Kelvin-Voigt,
   Burgers (relaxation "exponential" and "explicit") and, where the
   checkout has docs/examples/zener.py (a law written in a user's script,
   loaded as the benchmark loads it), Zener with ``relaxed`` = 0.5 (the
   standard linear solid; its closed form from the script's
   ``relaxation_modulus``, :func:`studies.characterisation.complex_modulus`),
   at w tau from 1e-2 to 1e2 (tau = eta / E; Burgers with E_K = E, eta_K =
   eta / 2): the strain eps = 1e-4 sin(w t), the stress and strain fitted
   over 4 whole periods after the transient
   (:func:`studies.characterisation.dma`), E* = sigma_hat / eps_hat with
   sigma = F / A and eps = (L_b - L_init) / L_init, the definitions in which
   the bond's response is the law's (characterisation's docstring). The
   step of each frequency and law is :func:`bond_step` (below: E' and E''
   each within :data:`ACCURACY` of the closed form, relative to itself);
   the explicit updates run at their exponential twin's step, to show their
   first-order error there. ``--smoke``: 5 frequencies, not 9; 1 period
   fitted, not 4; the same steps. Errors are reported relative to each
   modulus itself (|E'_sim - E'| / E', |E''_sim - E''| / E''), the issue's
   measure, and relative to |E*| (the scale a measurement has).
2. The explicit update at a coarse step (a period / 16, at most tau / 2)
   against the exponential one at the same step: the explicit update's
   first-order gap, and both against the exact E* of their own discrete
   recursions (:func:`studies.characterisation.maxwell_discrete_modulus`),
   which the runs meet to round-off.
3. A chain of 3 Maxwell bonds and a 2 x 2 block of 2 bonds per column with
   free inner spheres, driven at w = w_1 / 300 (w_1 the lowest mode of the
   elastic chain, 2 sqrt(k / m) sin(pi / 6)); w tau is swept through the
   viscosity. The quasi-static condition: the masses' inertial force over
   the end force, w^2 m N (N - 1) / (2 |k*|) (characterisation's
   docstring), measured and predicted; the measured E* against the law's
   closed form and against the exact steady state of the column with its
   masses (:func:`studies.characterisation.column_modulus`).

The step (:func:`bond_step`)
----------------------------
The driven sphere follows the samples eps_k = eps(k dt), linearly in
between (:class:`systems.motion.PrescribedMotion`), and each law's update
turns that path into a discrete transfer function E*_dt, whose distance
from E* sets the step.

* Updates exact for the piecewise-linear path (Maxwell's and Burgers'
  "exponential", the Zener arm's: Maxwell's update): for each term g e^{-r t}
  of the relaxation modulus, E*_dt = b (e^{i w dt} - 1) / (e^{i w dt} - a),
  a = e^{-z}, b = g (1 - e^{-z}) / z, z = r dt
  (:func:`studies.characterisation.maxwell_discrete_modulus`), which is
  E* (1 - i eps) to O(dt^3) with eps = w dt z / 12. Splitting the factor,
  dE' = eps E'' and dE'' = -eps E', so relative to themselves, with
  E'' / E' = 1 / (w tau), tau = 1 / r::

      |dE'| / E' = z^2 / 12,    |dE''| / E'' = (w dt)^2 / 12

  Burgers' and Zener's E' and E'' are sums of such terms (Burgers' two
  weights are positive, Zener adds a constant to E'), so each modulus's
  relative error is at most the largest term's: dt <= sqrt(12 a) min(1 / w,
  t_f), t_f the fastest time scale (:func:`studies.characterisation.
  time_scales`; Burgers 1 / r_2), keeps both below a.
* Kelvin-Voigt's dashpot acts on the step's increment (its kernel: the
  half-step velocity), so E*_dt = E + eta (1 - e^{-i w dt}) / dt exactly:

      E'_dt - E' = eta (1 - cos w dt) / dt <= E (w tau) (w dt) / 2
      |E''_dt - E''| / E'' = 1 - sin(w dt) / (w dt) <= (w dt)^2 / 6

  relative to E' = E the first is first order in dt and grows with w tau,
  so dt <= min(2 a / (w^2 tau), sqrt(6 a) / w): at w tau = 1e2 and a =
  5e-4, w dt = 1e-5, 6.3e5 steps a period.

:data:`ACCURACY` a = 5e-4 is the issue's 1e-3 with a margin of two (for
the fit and the transient left, e^-12 of the signal). The step is then
shortened so that a period is a whole number of 64 samples. The one bond
costs about 2 us a step, so Kelvin-Voigt's 6.3e5 steps a period at the
top of the sweep (3 million steps for its 5 periods) take seconds.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os
import sys
import time as _time

import numpy as np
import xarray as xr

from viscobond.studies import characterisation as ch
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems.bond_laws import Burgers, KelvinVoigt, Maxwell

#: Material: E [Pa], tau = eta / E [s]; Burgers' E_K / E and eta_K / eta.
YOUNG, TAU, KELVIN_YOUNG, KELVIN_VISCOSITY = 1e8, 1e-5, 1.0, 0.5
#: The strain amplitude.
STRAIN = 1e-4
#: The single-bond runs' accuracy target a: |dE'| / E' and |dE''| / E''
#: (module docstring, "The step").
ACCURACY = 5e-4
#: Zener's relaxed spring over its arm's modulus (the benchmark's too).
ZENER_RELAXED = 0.5


@functools.cache
def zener():
    """The guide's Zener law (docs/examples/zener.py) with ``relaxed`` =
    :data:`ZENER_RELAXED` (this study's and the benchmark's); None where the
    checkout has no such script."""
    from viscobond.studies.benchmark import ZENER

    if not ZENER.exists():
        return None
    spec = importlib.util.spec_from_file_location("zener", ZENER)
    module = importlib.util.module_from_spec(spec)
    sys.modules["zener"] = module
    spec.loader.exec_module(module)
    return module.Zener(relaxed=ZENER_RELAXED)


def laws():
    """(name, law, the name of the law whose step it runs at) of the
    single-bond sweep (module docstring, 1)."""
    out = []
    for law_class in (Maxwell, Burgers):
        for mode in ("exponential", "explicit"):
            out.append((f"{law_class.__name__}-{mode}", law_class(relaxation=mode),
                        f"{law_class.__name__}-exponential"))
    out.insert(2, ("KelvinVoigt", KelvinVoigt(), "KelvinVoigt"))
    law = zener()
    if law is not None:
        out.append(("Zener-exponential", law, "Zener-exponential"))
    return out


def bond_step(law, omega, fastest, tau=TAU, accuracy=ACCURACY):
    """The step [s] of the single-bond run of ``law`` at ``omega`` [rad/s]
    that keeps E' and E'' each within ``accuracy`` of the closed form,
    relative to itself (module docstring, "The step"): Kelvin-Voigt
    min(2 a / (w^2 tau), sqrt(6 a) / w); an update exact for the
    piecewise-linear path sqrt(12 a) min(1 / w, ``fastest``), ``fastest``
    the material's fastest time scale [s]."""
    if isinstance(law, KelvinVoigt):
        return min(2 * accuracy / (omega**2 * tau), math.sqrt(6 * accuracy) / omega)
    if getattr(law, "relaxation", "exponential") != "exponential":
        raise ValueError(f"bond_step: no error bound for {law!r}; run it at its exponential "
                         f"twin's step")
    return math.sqrt(12 * accuracy) * min(1 / omega, fastest)


def material(tau=TAU):
    """The bond columns (every law's) for relaxation time ``tau``."""
    return {"young": YOUNG, "viscosity": YOUNG * tau, "kelvin_young": KELVIN_YOUNG * YOUNG,
            "kelvin_viscosity": KELVIN_VISCOSITY * YOUNG * tau}


def errors(ds, law=None):
    """Errors of a dma Dataset against its closed form (``law``: the law
    object, for a user's law): |dE'| / |E*|, |dE''| / |E*|, |dE'| / E' and
    |dE''| / E'' (frequency,)."""
    exact = ch.closed_form(ds, law)
    scale = np.abs(exact)
    d_storage, d_loss = ds.storage.values - exact.real, ds.loss.values - exact.imag
    return {"storage_error": d_storage / scale, "loss_error": d_loss / scale,
            "storage_error_self": d_storage / np.abs(exact.real),
            "loss_error_self": d_loss / np.abs(exact.imag), "storage_exact": exact.real,
            "loss_exact": exact.imag}


def _stack(rows, names, dim):
    return xr.concat(rows, dim=xr.DataArray(names, dims=dim, name=dim),
                     combine_attrs="drop_conflicts")


def _with_errors(ds, law=None):
    for key, value in errors(ds, law).items():
        units = "Pa" if key.endswith("exact") else "1"
        ds[key] = ("frequency", value, {"units": units})
    return ds


def _annotate(ds, wtau):
    return ds.assign_coords(w_tau=("frequency", wtau)).swap_dims(frequency="w_tau")


def single_bond(wtau, coarse=False, smoke=False):
    """The single-bond sweep of every law (module docstring, 1), or with
    ``coarse`` the Maxwell updates at a coarse step (2). Stacked along
    ``law``; ``smoke``: 1 period fitted, not 4 (the fit of whole periods
    is exact for the steady state whatever their number)."""
    rows, names = [], []
    frequencies = wtau / TAU / (2 * math.pi)
    every_law = laws()
    chosen = {name: law for name, law, _ in every_law}
    if coarse:
        entries = [(n, law, None) for n, law in chosen.items() if n.startswith("Maxwell")]
    else:
        entries = [(n, law, chosen[twin]) for n, law, twin in every_law]
    for name, law, twin in entries:
        specimen = ch.bond(law, **material())
        if twin is None:
            steps = dict(steps_per_period=16, steps_per_tau=2)
        else:
            fastest = ch.time_scales(ch.bond(twin, **material()))[0]
            steps = dict(dt=lambda f, twin=twin, fastest=fastest:
                         bond_step(twin, 2 * math.pi * f, fastest))
        ds = ch.dma(specimen, frequencies, strain=STRAIN, periods=1 if smoke else 4, **steps)
        ds = _with_errors(ds, law)
        if coarse:
            ds["discrete_storage"], ds["discrete_loss"] = (
                ("frequency", part) for part in _discrete(ds, law.relaxation))
        rows.append(_annotate(ds, wtau))
        names.append(name)
    return _stack(rows, names, "law")


def _discrete(ds, relaxation):
    value = np.array([complex(ch.maxwell_discrete_modulus(relaxation, w, dt, YOUNG,
                                                          YOUNG * TAU))
                      for w, dt in zip(ds.omega.values, ds.dt.values)])
    return value.real, value.imag


def lowest_mode(specimen, stiffness):
    """w_1 [rad/s] of the specimen's columns (module docstring, 3) with bond
    stiffness ``stiffness`` [N/m]: 2 sqrt(k / m) sin(pi / (2 N)), N bonds per
    column."""
    n = round(specimen.gauge_length / specimen.material["length_init_m"])
    mass = float(specimen.particles.mass[0])
    return 2 * math.sqrt(stiffness / mass) * math.sin(math.pi / (2 * n))


def assemblies(wtau, smoke):
    """The chain and the block of Maxwell bonds (module docstring, 3),
    stacked along ``specimen``."""
    law = Maxwell(relaxation="exponential")
    builders = {"chain": lambda viscosity: ch.chain(3, law, young=YOUNG, viscosity=viscosity),
                "block": lambda viscosity: ch.block(2, 2, law, young=YOUNG,
                                                    viscosity=viscosity)}
    rows = []
    for name, build in builders.items():
        base = build(YOUNG * TAU)
        k = YOUNG * base.material["bond_area_m2"] / base.material["length_init_m"]
        omega = lowest_mode(base, k) / 300.0
        f = omega / (2 * math.pi)
        runs = []
        for x in wtau:
            tau = x / omega
            runs.append(ch.dma(build(YOUNG * tau), [f], strain=STRAIN,
                               periods=2 if smoke else 4))
        ds = _with_errors(xr.concat(runs, dim="frequency", combine_attrs="drop_conflicts"))
        n = round(base.gauge_length / base.material["length_init_m"])
        column = [ch.column_modulus(e, omega, float(base.particles.mass[0]), n,
                                    base.material["bond_area_m2"],
                                    base.material["length_init_m"])
                  for e in ch.closed_form(ds)]
        modulus = np.array([c[0] for c in column])
        ds["inertia_predicted"] = ("frequency", np.array([c[1] for c in column]),
                                   {"units": "1", "long_name": "|sum m a| / |end force|, "
                                    "exact steady state of the column"})
        ds["column_error"] = ("frequency", np.abs(ds.storage.values + 1j * ds.loss.values
                                                  - modulus) / np.abs(modulus),
                              {"units": "1", "long_name": "|E*_sim - E*_column| / |E*_column|"})
        ds = ds.drop_vars("frequency").rename(frequency="w_tau").assign_coords(w_tau=wtau)
        rows.append(ds.drop_vars(["steps"]).assign_attrs(specimen=name))
    return _stack(rows, list(builders), "specimen")


def run(out=".", smoke=False):
    """Run the three parts (module docstring); write dma.nc (groups: none;
    the variables of the parts prefixed ``bond_``, ``coarse_``,
    ``assembly_``) and dma.png into ``out``; print the error table; return
    the Dataset."""
    os.makedirs(out, exist_ok=True)
    clock = _time.perf_counter()
    wtau = np.logspace(-2, 2, 5 if smoke else 9)
    bond = single_bond(wtau, smoke=smoke)
    coarse = single_bond(wtau, coarse=True, smoke=smoke)
    assembly = assemblies(np.array([0.1, 1.0]) if smoke else np.logspace(-2, 2, 5), smoke)
    elapsed = _time.perf_counter() - clock
    parts = [(bond, "bond_", {}), (coarse, "coarse_", {"law": "coarse_law"}),
             (assembly, "assembly_", {"w_tau": "assembly_w_tau"})]
    ds = xr.merge([part.drop_vars("frequency", errors="ignore").rename(
        {**{v: prefix + v for v in part.data_vars}, **dims}) for part, prefix, dims in parts],
        combine_attrs="drop_conflicts")
    ds.attrs.update(young_Pa=YOUNG, tau_s=TAU, kelvin_young_ratio=KELVIN_YOUNG,
                    kelvin_viscosity_ratio=KELVIN_VISCOSITY, strain=STRAIN,
                    wall_time_s=elapsed, test="dma")
    ds.to_netcdf(os.path.join(out, "dma.nc"))
    _plot(out, bond, coarse, assembly)
    print(f"dma: one bond, {len(bond.law)} laws, w tau = {wtau[0]:g} .. {wtau[-1]:g} "
          f"({wtau.size} points), in {elapsed:.1f} s")
    print(f"  {'law':<26}{'max |dE`|/|E*|':>16}{'max |dE``|/|E*|':>17}{'max |dE`|/E`':>14}"
          f"{'max |dE``|/E``':>16}{'steps':>12}")
    for part, table in (("", bond), ("coarse ", coarse)):
        for name in table.law.values:
            row = table.sel(law=name)
            print(f"  {part + name:<26}"
                  + "".join(f"{float(np.abs(row[v]).max()):{w}.2e}" for v, w in
                            (("storage_error", 16), ("loss_error", 17),
                             ("storage_error_self", 14), ("loss_error_self", 16)))
                  + f"{int(row.steps.sum()):12d}")
    for name in coarse.law.values:
        row = coarse.sel(law=name)
        gap = max(float(np.abs(row.storage - row.discrete_storage).max()),
                  float(np.abs(row.loss - row.discrete_loss).max())) / YOUNG
        print(f"  coarse {name}: against its own discrete recursion {gap:.1e} E")
    for name in assembly.specimen.values:
        row = assembly.sel(specimen=name)
        print(f"  {name:<8} Maxwell-exponential: max |dE*|/|E*| "
              f"{float(np.hypot(row.storage_error, row.loss_error).max()):.2e} (against the "
              f"column with its masses {float(row.column_error.max()):.2e}), inertia ratio "
              f"measured {float(row.inertia_ratio.max()):.2e}, predicted "
              f"{float(row.inertia_predicted.max()):.2e}")
    return ds


@style()
def _plot(out, bond, coarse, assembly):
    fig, axes = figure(nrows=2, ncols=2, figsize=(11, 7.5), sharex=True)
    (moduli, tan, err, gap) = axes.ravel()
    fine = np.logspace(-2.2, 2.2, 200)
    by_name = {name: law for name, law, _ in laws()}
    for k, name in enumerate(bond.law.values):
        row = bond.sel(law=name)
        colour = f"C{k}"
        moduli.loglog(row.w_tau, row.storage / YOUNG, "o", color=colour, ms=4,
                      label=f"{name} E'")
        moduli.loglog(row.w_tau, row.loss / YOUNG, "s", color=colour, ms=4, mfc="none",
                      label=f"{name} E''")
        tan.loglog(row.w_tau, row.tan_delta, "o", color=colour, ms=4, label=name)
        err.loglog(row.w_tau, np.maximum(np.maximum(np.abs(row.storage_error_self),
                                                    np.abs(row.loss_error_self)), 1e-12),
                   "-o", color=colour, ms=3, label=name)
        exact = ch.complex_modulus(by_name[name], fine / TAU, *material().values())
        moduli.loglog(fine, exact.real / YOUNG, "-", color=colour, lw=0.8)
        moduli.loglog(fine, exact.imag / YOUNG, "--", color=colour, lw=0.8)
        tan.loglog(fine, exact.imag / exact.real, "-", color=colour, lw=0.8)
    for k, name in enumerate(coarse.law.values):
        row = coarse.sel(law=name)
        gap.loglog(row.w_tau, np.maximum(np.hypot(row.storage_error, row.loss_error), 1e-12),
                   "-o", color=f"C{k}", ms=3, label=f"{name}, dt = min(T/16, tau/2)")
    for name in assembly.specimen.values:
        row = assembly.sel(specimen=name)
        gap.loglog(row.w_tau, np.maximum(np.hypot(row.storage_error, row.loss_error), 1e-12),
                   "-s", ms=3, label=f"{name} (Maxwell-exponential, free masses)")
        gap.loglog(row.w_tau, row.inertia_ratio, ":", lw=0.8,
                   label=f"{name}: |sum m a| / |end force|")
    for ax in (err, gap):
        ax.axhline(1e-3, color="k", lw=0.8, ls="-.")
        ax.set(xlabel=label(r"$w\,\tau$", "1"), ylabel=label(r"$|E^*_{sim} - E^*|/|E^*|$",
                                                              "1"))
        ax.legend(fontsize=7)
    moduli.set(ylabel=label(r"$E', E'' / E$", "1"), title="One bond: E' (o, -), E'' (s, --)")
    tan.set(ylabel=label(r"tan $\delta$", "1"), title="Loss factor")
    err.set(title="One bond at bond_step: error against the closed form",
            ylabel=label(r"max($|\delta E'|/E'$, $|\delta E''|/E''$)", "1"))
    gap.set(title="Coarse step (explicit vs exponential); chain and block")
    moduli.legend(fontsize=6, ncol=2)
    save(fig, out, "dma.png")
