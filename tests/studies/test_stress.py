"""The stress study (studies/stress.py), its smoke run through ``viscobond
study stress``: every case within its round-off bound, scale invariance
across E and radius, eta = inf equal to the elastic law, the explicit
update refused where it is certainly unstable, and the long run's energy
in the band leapfrog's modified energy predicts.

The elastic cases are also checked here against the exact discrete
solution of leapfrog written out again, independently of the study's
decimal recurrence: U_k = V_0 sin(k theta) / sin(theta),
cos(theta) = 1 - W / 2, evaluated in long double.
"""

import math

import numpy as np
import pytest
import xarray as xr

from viscobond import studies
from conftest import run_study_cli
from viscobond.components import Bonds, Particles
from viscobond.engine import TableError
from viscobond.studies import stress

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset, stdout)."""
    out = tmp_path_factory.mktemp("stress")
    ds, printed = run_study_cli("stress", out)
    return out, ds, printed


def cases(ds, **selection):
    mask = np.ones(ds.sizes["case"], bool)
    for name, value in selection.items():
        mask &= ds[name].values == value
    return ds.isel(case=np.flatnonzero(mask))


def test_registered():
    assert studies.STUDIES["stress"] is stress.run


def test_plot_axes_carry_units(smoke, saved_plots):
    saved_plots.assert_units("stress.png")


def test_smoke_writes_netcdf_and_png(smoke):
    out, ds, printed = smoke
    png = out / "stress.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    with xr.open_dataset(out / "stress.nc") as nc:
        assert nc.sizes["case"] == ds.sizes["case"] >= 25
        np.testing.assert_array_equal(nc.passed.values, ds.passed.values)
        np.testing.assert_array_equal(nc.observed.values, ds.observed.values)
        for name in ("bound", "estimate", "transverse", "dt_crit", "long_error",
                     "long_half_step_energy", "u_over_length"):
            assert name in nc
    assert "stress:" in printed and "long run" in printed and "FAIL" not in printed


def test_sweeps_cover_the_ranges(smoke):
    _, ds, _ = smoke
    young = cases(ds, sweep="young").young.values
    radius = cases(ds, sweep="radius").radius.values
    ratio = cases(ds, sweep="ratio").ratio.values
    assert young.min() == 1e3 and young.max() == 1e12
    assert radius.min() == 1e-6 and radius.max() == 1.0
    assert ratio.min() == 0.01 and ratio.max() == 1.0
    for law in ("exponential", "explicit"):
        tau = cases(ds, sweep="viscosity", law=law).tau_ratio.values
        assert np.isinf(tau.max())
    assert cases(ds, sweep="viscosity", law="exponential").tau_ratio.values.min() <= 1e-299
    assert set(cases(ds, sweep="ratio").motion.values) == {"axial", "bending", "torsion",
                                                           "length"}


def test_every_case_within_its_bound(smoke):
    """Observed and transverse errors within the round-off bound, and the
    comparison real: every run case that is not a bit-for-bit comparison
    has a nonzero error (the measurement resolves round-off) and a bound far
    below any physical error (1e-4 relative)."""
    _, ds, _ = smoke
    assert ds.passed.values.all(), list(ds.case.values[ds.passed.values == 0])
    measured = ds.isel(case=np.flatnonzero(np.isfinite(ds.observed.values)))
    assert np.all(measured.observed.values <= measured.bound.values)
    assert np.all(measured.transverse.values <= measured.transverse_bound.values)
    run = measured.isel(case=np.flatnonzero(measured.motion.values != "comparison"))
    assert np.all(run.observed.values > 0)
    assert np.all(run.bound.values < 1e-4)
    # the rounding model is the right order of magnitude (not a pass/fail bound)
    dynamic = run.isel(case=np.flatnonzero(run.motion.values != "length"))
    for observed, model in (("observed", "estimate"), ("transverse", "transverse_estimate")):
        ratio = dynamic[observed].values / dynamic[model].values
        assert np.all((ratio > 1e-3) & (ratio < 1e2)), (observed, ratio)


def test_elastic_cases_are_the_exact_discrete_solution(smoke):
    """u_k / L_init of every elastic axial case against V_0 sin(k theta) / sin(theta)."""
    _, ds, _ = smoke
    elastic = cases(ds, motion="axial", law="elastic")
    elastic = elastic.isel(case=np.flatnonzero(elastic.sweep.values != "long"))
    assert elastic.sizes["case"] >= 9
    for c in range(elastic.sizes["case"]):
        row = elastic.isel(case=c)
        u = row.u_over_length.values
        u = u[np.isfinite(u)]
        k = np.arange(len(u), dtype=np.longdouble) * int(row.interval)
        theta = 2 * np.arcsin(np.sqrt(np.longdouble(float(row.W))) / 2)
        exact = np.longdouble(float(row.V0)) * np.sin(k * theta) / np.sin(theta) \
            / np.longdouble(float(row.length_init))
        err = float(np.max(np.abs(u - exact)) / np.max(np.abs(exact)))
        assert err <= float(row.bound), (str(row.case.values), err, float(row.bound))
        assert abs(float(row.amplitude) / stress.STRAIN - 1) < 0.01


def test_scale_invariance_across_young_modulus_and_radius(smoke):
    """The dimensionless trajectories agree with the base case's within the
    sum of the bounds; dt_crit sqrt(E) / r and W are the same to round-off."""
    _, ds, _ = smoke
    for sweep in ("young", "radius"):
        part = cases(ds, sweep=sweep)
        assert part.sizes["case"] >= 3
        assert np.all(part.invariance.values <= part.invariance_bound.values)
        assert np.all(part.scaled_step_deviation.values <= 1e-13)
        W = part.W.values
        assert np.max(np.abs(W / W[0] - 1)) <= 1e-13
        assert len(set(part.branch.values)) == 1


def test_viscosity_limits(smoke):
    """eta = inf: Maxwell equals Elastic within round-off, its two updates
    are bit-for-bit equal, and so is eta = 1e300; eta -> 0 with the
    exponential update: a = 0, g = dt / tau (a pure, negligible dashpot);
    explicit relaxation refused where certainly unstable."""
    _, ds, _ = smoke
    equality = cases(ds, sweep="equality")
    assert equality.sizes["case"] == 3 and equality.passed.values.all()
    bitwise = equality.isel(case=np.flatnonzero(equality.bound.values == 0))
    assert bitwise.sizes["case"] == 2 and np.all(bitwise.observed.values == 0)
    vs_elastic = equality.isel(case=np.flatnonzero(equality.bound.values > 0))
    assert 0 < vs_elastic.observed.values[0] <= vs_elastic.bound.values[0]
    tiny = cases(ds, sweep="viscosity", law="exponential")
    tiny = tiny.isel(case=int(np.argmin(tiny.tau_ratio.values)))
    assert float(tiny.a) == 0.0
    assert float(tiny.g) == pytest.approx(float(tiny.tau_ratio), rel=1e-12)
    refused = cases(ds, sweep="refusal")
    assert refused.passed.values[0] == 1
    note = str(refused.note.values[0])
    assert "refused" in note and "non-finite" in note


def test_rotational_branch(smoke):
    """The bending rotor's critical step is the closed form 2 / w_bend
    (bending + lever), named rotational, at every radius ratio."""
    _, ds, _ = smoke
    bending = cases(ds, motion="bending")
    assert bending.sizes["case"] >= 3
    np.testing.assert_allclose(bending.dt_crit.values, bending.dt_crit_exact.values, rtol=1e-12)
    assert set(bending.branch.values) == {"rotational"}


def test_bond_length_conditioning(smoke):
    """L_init within its bound; the bound (and the error) grows as the bond
    gets short against the spheres (ratio 0.01)."""
    _, ds, _ = smoke
    length = cases(ds, motion="length")
    order = np.argsort(length.ratio.values)
    assert np.all(length.observed.values <= length.bound.values)
    assert length.bound.values[order[0]] > 100 * length.bound.values[order[-1]]


def test_long_run(smoke):
    """Error within the bound at every sample, the modified energy conserved
    to round-off, the half-step energy inside 1 / (1 +- dt w0 / 2) and
    filling it."""
    _, ds, _ = smoke
    a = ds.attrs
    assert np.all(ds.long_error.values <= ds.long_bound.values)
    assert a["long_modified_energy_drift"] <= a["long_modified_energy_bound"]
    s = math.sqrt(cases(ds, sweep="long").W.values[0]) / 2
    assert a["long_band_theory_low"] == pytest.approx(1 / (1 + s), rel=1e-14)
    assert a["long_band_theory_high"] == pytest.approx(1 / (1 - s), rel=1e-14)
    slack = a["long_modified_energy_bound"]
    assert a["long_band_observed_low"] >= a["long_band_theory_low"] - slack
    assert a["long_band_observed_high"] <= a["long_band_theory_high"] + slack
    assert a["long_band_fill"] > 0.95


def test_relaxation_time_that_underflows_is_refused():
    """A positive viscosity whose relaxation time eta / E underflows to 0 (a
    units slip, surely) is refused when the bond is made, naming the bond."""
    p = Particles()
    p.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
    with pytest.raises(TableError, match="Bonds.viscosity: bond 0 has viscosity 5e-324"):
        Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3,
                         viscosity=5e-324)
