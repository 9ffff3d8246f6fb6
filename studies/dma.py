"""Dynamic mechanical analysis study: E'(w), E''(w) and tan delta of one
bond for every viscoelastic law, and of a chain and a block of Maxwell
bonds, against the laws' closed forms.

What runs
---------
1. One bond (:func:`studies.characterisation.bond`: two prescribed spheres,
   no free mass, so no inertia at any frequency), for Maxwell, Kelvin-Voigt
   and Burgers (relaxation "exponential" and "explicit"), at w tau from
   1e-2 to 1e2 (tau = eta / E; Burgers with E_K = E, eta_K = eta / 2): the
   strain eps = 1e-4 sin(w t), the stress and strain fitted over 4 whole
   periods after the transient (:func:`studies.characterisation.dma`), E* =
   sigma_hat / eps_hat with sigma = F / A and eps = (L_b - L_init) / L_init,
   the definitions in which the bond's response is the law's
   (characterisation's docstring). The step is a period / 256, at most the
   law's fastest time scale / 16 (``--smoke``: a period / 128, Burgers'
   time scale / 8, 2 periods fitted). Errors are |E'_sim - E'| / |E*| and
   |E''_sim - E''| / |E*| (the stress amplitude is the scale a measurement
   has), and each also relative to itself.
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

Kelvin-Voigt's dashpot acts on the half-step velocity (its kernel), a lag
of dt / 2 against the spring: its E' carries eta w (1 - cos w dt) / (w dt) ~
E'' w dt / 2, first order, which a period / 4096 keeps below 1e-3 of |E*|
(the study uses it for Kelvin-Voigt).
"""

from __future__ import annotations

import math
import os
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


def laws(smoke=False):
    """(name, law, steps per period, steps per fastest time scale) of the
    single-bond sweep (module docstring; ``smoke``: 128 steps per period,
    Burgers 8 per time scale, its update's error at w tau = 1e-2 staying
    below 2e-4)."""
    per_period = 128 if smoke else 256
    out = []
    for mode in ("exponential", "explicit"):
        out.append((f"Maxwell-{mode}", Maxwell(relaxation=mode), per_period, 16))
    out.append(("KelvinVoigt", KelvinVoigt(), 4096, 16))
    for mode in ("exponential", "explicit"):
        out.append((f"Burgers-{mode}", Burgers(relaxation=mode), per_period, 8 if smoke else 16))
    return out


def material(tau=TAU):
    """The bond columns (every law's) for relaxation time ``tau``."""
    return {"young": YOUNG, "viscosity": YOUNG * tau, "kelvin_young": KELVIN_YOUNG * YOUNG,
            "kelvin_viscosity": KELVIN_VISCOSITY * YOUNG * tau}


def errors(ds):
    """Errors of a dma Dataset against its closed form: |dE'| / |E*|,
    |dE''| / |E*|, |dE'| / |E'| and |dE''| / |E''| (frequency,)."""
    exact = ch.closed_form(ds)
    scale = np.abs(exact)
    d_storage, d_loss = ds.storage.values - exact.real, ds.loss.values - exact.imag
    return {"storage_error": d_storage / scale, "loss_error": d_loss / scale,
            "storage_error_self": d_storage / np.abs(exact.real),
            "loss_error_self": d_loss / np.abs(exact.imag), "storage_exact": exact.real,
            "loss_exact": exact.imag}


def _stack(rows, names, dim):
    return xr.concat(rows, dim=xr.DataArray(names, dims=dim, name=dim),
                     combine_attrs="drop_conflicts")


def _with_errors(ds):
    for key, value in errors(ds).items():
        units = "Pa" if key.endswith("exact") else "1"
        ds[key] = ("frequency", value, {"units": units})
    return ds


def _annotate(ds, wtau):
    return ds.assign_coords(w_tau=("frequency", wtau)).swap_dims(frequency="w_tau")


def single_bond(wtau, coarse=False, smoke=False):
    """The single-bond sweep of every law (module docstring, 1), or with
    ``coarse`` the Maxwell updates at a coarse step (2). Stacked along
    ``law``; ``smoke``: see :func:`laws`, and 2 periods fitted, not 4."""
    rows, names = [], []
    frequencies = wtau / TAU / (2 * math.pi)
    entries = laws(smoke) if not coarse else [(n, law, 16, 2) for n, law, _, _ in laws()
                                              if n.startswith("Maxwell")]
    for name, law, per_period, per_tau in entries:
        specimen = ch.bond(law, **material())
        ds = ch.dma(specimen, frequencies, strain=STRAIN, steps_per_period=per_period,
                    steps_per_tau=per_tau, periods=2 if smoke else 4)
        ds = _with_errors(ds)
        if coarse:
            ds["discrete_storage"], ds["discrete_loss"] = (
                ("frequency", part) for part in _discrete(ds, law.relaxation))
        rows.append(_annotate(ds.drop_vars(["steps"]), wtau))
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
    print(f"  {'law':<22}{'max |dE`|/|E*|':>16}{'max |dE``|/|E*|':>17}{'max |dE`|/E`':>14}"
          f"{'max |dE``|/E``':>16}")
    for part, table in (("", bond), ("coarse ", coarse)):
        for name in table.law.values:
            row = table.sel(law=name)
            print(f"  {part + name:<22}"
                  + "".join(f"{float(np.abs(row[v]).max()):{w}.2e}" for v, w in
                            (("storage_error", 16), ("loss_error", 17),
                             ("storage_error_self", 14), ("loss_error_self", 16))))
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
    for k, name in enumerate(bond.law.values):
        row = bond.sel(law=name)
        colour = f"C{k}"
        moduli.loglog(row.w_tau, row.storage / YOUNG, "o", color=colour, ms=4,
                      label=f"{name} E'")
        moduli.loglog(row.w_tau, row.loss / YOUNG, "s", color=colour, ms=4, mfc="none",
                      label=f"{name} E''")
        tan.loglog(row.w_tau, row.tan_delta, "o", color=colour, ms=4, label=name)
        err.loglog(row.w_tau, np.maximum(np.hypot(row.storage_error, row.loss_error), 1e-12),
                   "-o", color=colour, ms=3, label=name)
        law = name.split("-")[0]
        exact = ch.complex_modulus(law, fine / TAU, *material().values())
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
    err.set(title="One bond, fine step: error against the closed form")
    gap.set(title="Coarse step (explicit vs exponential); chain and block")
    moduli.legend(fontsize=6, ncol=2)
    save(fig, out, "dma.png")
