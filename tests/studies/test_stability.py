"""The stability study (studies/stability.py), its smoke run through
``viscobond study stability``: NetCDF and PNG written, and the observed
stable / unstable map against the boundaries of REFERENCE.md "Stability",
written out here again from the formulas:

- explicit relaxation: (dt w0)^2 + 2 dt / tau < 4;
- exponential relaxation: (dt w0)^2 < 2 z coth(z / 2), z = dt / tau;
- elastic: dt w0 < 2;

with dt / dt_crit = dt w0 / 2 (one sphere on a bond to a clamp). Points
within MARGIN of a boundary are not judged.
"""

import math

import numpy as np
import pytest
import xarray as xr

from viscobond import studies
from conftest import run_study_cli
from viscobond.studies import stability

MARGIN = 0.05


def reference_boundary(relaxation, tau_ratio):
    """dt / dt_crit on the boundary at tau / dt (nan: no stable dt)."""
    out = []
    for s in np.asarray(tau_ratio, float):
        z = 1.0 / s
        if relaxation == "explicit":
            limit = 4.0 - 2.0 * z
        else:
            limit = 2.0 * z * math.cosh(z / 2) / math.sinh(z / 2)
        out.append(math.sqrt(limit) / 2 if limit > 0 else math.nan)
    return np.array(out)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset, stdout)."""
    out = tmp_path_factory.mktemp("stability")
    ds, printed = run_study_cli("stability", out)
    return out, ds, printed


def test_registered():
    assert studies.STUDIES["stability"] is stability.run


def test_plot_axes_carry_units(smoke, saved_plots):
    saved_plots.assert_units("stability.png")


def test_smoke_writes_netcdf_and_png(smoke):
    out, ds, printed = smoke
    png = out / "stability.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    with xr.open_dataset(out / "stability.nc") as nc:
        assert nc.stable.dims == ("relaxation", "dt_ratio", "tau_ratio")
        assert list(nc.relaxation.values) == ["explicit", "exponential"]
        assert nc.sizes["dt_ratio"] >= 5 and nc.sizes["tau_ratio"] >= 5
        dt, tau = nc.dt_ratio.values, nc.tau_ratio.values
        assert dt.min() <= 0.6 and dt.max() >= 1.2
        assert tau.min() <= 0.5 and tau.max() >= 50
        assert set(np.unique(nc.stable.values)) <= {0, 1}
        assert set(np.unique(nc.stable_elastic.values)) <= {0, 1}
        np.testing.assert_array_equal(nc.stable.values, ds.stable.values)
        for name in ("boundary", "spectral_radius", "growth", "stable_rotation"):
            assert name in nc
        # the unstable / stable label is the stated criterion on the stored growth
        unstable = ~(nc.growth.values <= nc.attrs["growth_threshold"])
        np.testing.assert_array_equal(unstable, nc.stable.values == 0)
        assert nc.attrs["dt_crit_s"] == pytest.approx(2 / nc.attrs["w0_rad_s"], rel=1e-12)
        assert nc.attrs["critical_timestep_s"] == pytest.approx(nc.attrs["dt_crit_s"], rel=1e-9)
    assert "stability:" in printed and "explicit" in printed and "rotational" in printed


def test_boundaries_are_the_reference_formulas_and_the_step_map(smoke):
    """The stored boundary curves are REFERENCE.md's, and the step map's
    spectral radius is below 1 exactly on their stable side (an independent
    check of the formulas: the map is built from the updates, not from them)."""
    _, ds, _ = smoke
    r = ds.dt_ratio.values[:, None]
    for mode in ("explicit", "exponential"):
        want = reference_boundary(mode, ds.tau_ratio.values)
        np.testing.assert_allclose(ds.boundary.sel(relaxation=mode).values, want, rtol=1e-12)
        rho = ds.spectral_radius.sel(relaxation=mode).values
        b = want[None, :]
        inside = np.where(np.isnan(b), False, r < (1 - 1e-6) * b)
        beyond = np.where(np.isnan(b), True, r > (1 + 1e-6) * b)
        assert np.all(rho[inside] <= 1 + 1e-9), mode
        assert np.all(rho[beyond] > 1 + 1e-6), mode
    # denser check of the map against the formulas than the smoke grid
    for mode in ("explicit", "exponential"):
        for s in np.logspace(-0.5, 2, 15):
            b = reference_boundary(mode, [s])[0]
            if np.isnan(b):
                assert stability.spectral_radius(mode, 0.3, s) > 1
                continue
            assert stability.spectral_radius(mode, 0.99 * b, s) <= 1 + 1e-9, (mode, s)
            assert stability.spectral_radius(mode, 1.01 * b, s) > 1, (mode, s)


@pytest.mark.parametrize("mode", ["explicit", "exponential"])
def test_classification_agrees_with_theory_away_from_the_boundary(smoke, mode):
    """Every point more than MARGIN inside the boundary (in dt / dt_crit at
    that tau / dt) is stable, every point more than MARGIN beyond is unstable;
    both sides are populated; the stable ones stay far below the threshold."""
    _, ds, _ = smoke
    r = ds.dt_ratio.values[:, None]
    b = reference_boundary(mode, ds.tau_ratio.values)[None, :]
    st = ds.stable.sel(relaxation=mode).values.astype(bool)
    inside = np.where(np.isnan(b), False, r < (1 - MARGIN) * b)
    beyond = np.where(np.isnan(b), True, r > (1 + MARGIN) * b)
    assert inside.sum() >= 10 and beyond.sum() >= 10, (inside.sum(), beyond.sum())
    wrong_inside = np.argwhere(inside & ~st)
    wrong_beyond = np.argwhere(beyond & st)
    assert len(wrong_inside) == 0, [(float(ds.dt_ratio[i]), float(ds.tau_ratio[j]))
                                    for i, j in wrong_inside]
    assert len(wrong_beyond) == 0, [(float(ds.dt_ratio[i]), float(ds.tau_ratio[j]))
                                    for i, j in wrong_beyond]
    growth = ds.growth.sel(relaxation=mode).values
    assert growth[inside].max() < ds.attrs["growth_threshold"] / 10
    print(f"{mode}: {inside.sum()} points > {MARGIN:.0%} inside all stable (largest energy "
          f"growth {growth[inside].max():.3g}), {beyond.sum()} beyond all unstable")


def test_explicit_sits_inside_the_elastic_limit_and_exponential_does_not(smoke):
    """Explicit relaxation is unstable at some dt w0 < 2 (tau alone) and for
    every dt once tau / dt < 1/2; wherever it blew up below dt w0 < 2 (1 -
    MARGIN), the exponential update is stable."""
    _, ds, _ = smoke
    r = ds.dt_ratio.values[:, None] * np.ones(ds.sizes["tau_ratio"])
    s = np.ones(ds.sizes["dt_ratio"])[:, None] * ds.tau_ratio.values
    ex = ds.stable.sel(relaxation="explicit").values.astype(bool)
    exp = ds.stable.sel(relaxation="exponential").values.astype(bool)
    only_tau = ~ex & (r < 1 - MARGIN)
    assert only_tau.sum() >= 5
    assert np.all(exp[only_tau]), np.argwhere(only_tau & ~exp)
    assert not ex[s < 0.5].any()
    # the exponential update is stable beyond dt w0 = 2 at small tau / dt
    assert exp[(r > 1 + MARGIN)].any()


def test_elastic_row(smoke):
    _, ds, _ = smoke
    r, st = ds.dt_ratio.values, ds.stable_elastic.values.astype(bool)
    assert (r < 1 - MARGIN).sum() >= 3 and (r > 1 + MARGIN).sum() >= 2
    assert st[r < 1 - MARGIN].all() and not st[r > 1 + MARGIN].any()


def test_rotational_branch(smoke):
    """The rotational case's top mode is rotational; runs are stable below the
    exact 2 / w_max and unstable above; critical_timestep names the
    rotational branch and lies within 10 % below the exact step; the step
    with rotations left out is far too large, and it blows up."""
    _, ds, _ = smoke
    a = ds.attrs
    assert a["rotation_top_mode_rotational_share"] > 0.5
    assert a["rotation_estimate_branch"] == "rotational"
    assert 0.9 <= a["rotation_estimate_ratio"] <= 1.0
    assert a["rotation_left_out_ratio"] > 1.2
    assert a["rotation_left_out_stable"] == 0
    q, st = ds.rotation_ratio.values, ds.stable_rotation.values.astype(bool)
    assert (q < 1 - MARGIN).sum() >= 3 and (q > 1 + MARGIN).sum() >= 2
    assert st[q < 1 - MARGIN].all() and not st[q > 1 + MARGIN].any()


def test_single_runs_are_classified_by_the_run_not_the_formula():
    """Direct runs on either side of the explicit boundary at tau / dt = 2
    (boundary dt / dt_crit = sqrt(3) / 2 = 0.866), and a non-finite run (a
    huge dt) reported as unstable with infinite growth."""
    dt_crit = 2 / stability.axial()[2]
    assert stability.axial_run("explicit", 0.80, 2.0, dt_crit)[0]
    assert not stability.axial_run("explicit", 0.93, 2.0, dt_crit)[0]
    assert stability.axial_run("exponential", 0.93, 2.0, dt_crit)[0]
    stable, growth = stability.axial_run("elastic", 50.0, np.inf, dt_crit)
    assert not stable and growth > stability.GROWTH
