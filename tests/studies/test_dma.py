"""The DMA study (studies/dma.py), from one smoke run through ``viscobond
study dma``: one bond of every law against its closed form over w tau = 1e-2
.. 1e2, the explicit update's gap at a coarse step (which its own discrete
recursion predicts), the chain and block with free masses against the
column's exact steady state, and the files written.

Why the tolerances hold. The runs prescribe the strain at every step
(PrescribedMotion), piecewise linear between the steps, and the exponential
updates are exact for that path: a Maxwell bond then meets the closed form
of its recursion, E*_dt = E* (1 - i w dt z / 12 + O(dt^3)) with z = dt / tau
(characterisation.maxwell_discrete_modulus). With the smoke's 128 steps per
period and dt <= tau / 16 that is |dE''| / E'' <= (w dt)^2 / 12 = 2.0e-4 and
|dE'| / E' <= 3.3e-4 (at w tau = 1e-2, where E' = E (w tau)^2 is smallest);
Burgers' exponential update has the same order (dt <= its fastest time
scale / 8: 1e-4 at w tau = 1e-2); the transients left after 12 slow time
scales are e^-12 = 6e-6 of the signal. So 1e-3 holds with a margin of three,
each modulus relative to itself. Kelvin-Voigt's dashpot acts on the
half-step velocity (its kernel): E*_dt = E + eta (1 - e^{-i w dt}) / dt
exactly, whose E' is E + E'' w dt / 2 to first order; at 4096 steps per
period that is 7.7e-4 of |E*|, so Kelvin-Voigt is held to 1e-3 of |E*|,
and to its discrete form to 1e-6."""

import math

import numpy as np
import pytest
import xarray as xr

from conftest import run_study_cli
from viscobond import studies
from viscobond.studies import characterisation as ch
from viscobond.studies import dma


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    out = tmp_path_factory.mktemp("dma")
    ds, printed = run_study_cli("dma", out)
    return out, ds, printed


def bond(smoke):
    ds = smoke[1]
    names = [v for v in ds.data_vars if v.startswith("bond_")]
    return ds[names].rename({v: v[5:] for v in names})


def test_registered_and_files(smoke, saved_plots):
    out, ds, printed = smoke
    assert studies.STUDIES["dma"] is dma.run
    assert (out / "dma.png").stat().st_size > 1000
    saved_plots.assert_units("dma.png")
    with xr.open_dataset(out / "dma.nc") as nc:
        assert set(nc.law.values.tolist()) == {"Maxwell-exponential", "Maxwell-explicit",
                                               "KelvinVoigt", "Burgers-exponential",
                                               "Burgers-explicit"}
        assert nc.w_tau.values.min() == pytest.approx(1e-2)
        assert nc.w_tau.values.max() == pytest.approx(1e2)
    assert "Maxwell-exponential" in printed and "inertia ratio measured" in printed


@pytest.mark.parametrize("law", ["Maxwell-exponential", "Burgers-exponential"])
def test_exponential_updates_meet_the_closed_forms(smoke, law):
    row = bond(smoke).sel(law=law)
    assert row.w_tau.size == 5
    assert np.abs(row.storage_error_self).max() < 1e-3
    assert np.abs(row.loss_error_self).max() < 1e-3
    # the storage and loss as the issue writes Maxwell's
    if law.startswith("Maxwell"):
        x = row.w_tau.values
        assert np.allclose(row.storage, dma.YOUNG * x**2 / (1 + x**2), rtol=1e-3, atol=0)
        assert np.allclose(row.loss, dma.YOUNG * x / (1 + x**2), rtol=1e-3, atol=0)
        assert np.allclose(row.tan_delta, 1 / x, rtol=2e-3, atol=0)


def test_kelvin_voigt_meets_its_closed_and_discrete_forms(smoke):
    row = bond(smoke).sel(law="KelvinVoigt")
    assert np.abs(row.storage_error).max() < 1e-3
    assert np.abs(row.loss_error).max() < 1e-3
    # E + eta (1 - e^{-i w dt}) / dt: the dashpot on the half-step velocity
    w, dt = row.omega.values, row.dt.values
    discrete = dma.YOUNG + dma.YOUNG * dma.TAU * (1 - np.exp(-1j * w * dt)) / dt
    simulated = row.storage.values + 1j * row.loss.values
    assert np.abs(simulated - discrete).max() < 1e-6 * np.abs(discrete).min()


def test_explicit_gap_at_a_coarse_step_is_the_update(smoke):
    """At dt = min(T / 16, tau / 2) the explicit update misses E* by over
    1e-2 somewhere, the exponential one by less; both runs are their own
    recursions' steady states (to the transients' remainder)."""
    ds = smoke[1]
    coarse = ds[[v for v in ds.data_vars if v.startswith("coarse_")]]
    explicit, exponential = (coarse.sel(coarse_law=f"Maxwell-{m}") for m in
                             ("explicit", "exponential"))
    gap = lambda row: float(np.hypot(row.coarse_storage_error, row.coarse_loss_error).max())
    assert gap(explicit) > 1e-2 > gap(exponential)
    assert gap(explicit) > 5 * gap(exponential)
    for row in (explicit, exponential):
        assert np.abs(row.coarse_storage - row.coarse_discrete_storage).max() < 1e-6 * dma.YOUNG
        assert np.abs(row.coarse_loss - row.coarse_discrete_loss).max() < 1e-6 * dma.YOUNG


def test_chain_and_block_quasi_static(smoke):
    """With free masses: the column's exact steady state to 1e-5, the law's
    closed form to 1e-3 (w = w_1 / 300), the inertial force as predicted."""
    ds = smoke[1]
    for name in ("chain", "block"):
        row = ds.sel(specimen=name)
        assert float(row.assembly_column_error.max()) < 1e-5
        assert float(np.hypot(row.assembly_storage_error, row.assembly_loss_error).max()) < 1e-3
        np.testing.assert_allclose(row.assembly_inertia_ratio, row.assembly_inertia_predicted,
                                   rtol=1e-2)


def test_maxwell_discrete_modulus_orders():
    """The exponential recursion's E* is second order in dt, the explicit
    one's first order (halving dt: errors / 4 and / 2)."""
    w, E, eta = 1e5, 1e8, 1e3
    exact = complex(ch.complex_modulus("Maxwell", w, E, eta))
    for mode, ratio in (("exponential", 4.0), ("explicit", 2.0)):
        errors = [abs(complex(ch.maxwell_discrete_modulus(mode, w, dt, E, eta)) - exact)
                  for dt in (1e-7, 0.5e-7)]
        assert errors[0] / errors[1] == pytest.approx(ratio, rel=2e-2)
    with pytest.raises(ValueError, match="relaxation must be"):
        ch.maxwell_discrete_modulus("implicit", w, 1e-7, E, eta)
    assert math.isclose(abs(exact), E * 1e5 * 1e-5 / math.hypot(1, 1), rel_tol=1e-12)
