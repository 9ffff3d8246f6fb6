"""The DMA study (studies/dma.py), from one smoke run through ``viscobond
study dma``: one bond of every law (Maxwell, Kelvin-Voigt, Burgers and,
where docs/examples/zener.py exists, the guide's Zener) against its closed
form over w tau = 1e-2 .. 1e2, each of E' and E'' within 1e-3 of itself;
the explicit update's gap at a coarse step (which its own discrete
recursion predicts), the chain and block with free masses against the
column's exact steady state, and the files written.

Why the tolerances hold (dma's docstring, "The step"). The runs prescribe
the strain at every step (PrescribedMotion), piecewise linear between the
steps, and each law's update has a discrete transfer function E*_dt. The
exponential updates (Maxwell, Burgers, the Zener arm) are exact for that
path: per relaxation term |dE'| / E' = z^2 / 12 and |dE''| / E'' =
(w dt)^2 / 12 (z = dt / tau), and dma.bond_step picks dt = sqrt(12 a)
min(1 / w, fastest time scale) with a = 5e-4, so each is below 5e-4 (the
smoke measured 5.0e-4 for Maxwell's E' at w tau = 1e-2, where E' = E (w
tau)^2 is smallest; 2.0e-4 for Burgers and Zener). Kelvin-Voigt's dashpot
acts on the step's increment: E*_dt = E + eta (1 - e^{-i w dt}) / dt
exactly, so E'_dt - E = eta (1 - cos w dt) / dt <= E (w tau)(w dt) / 2,
first order, and bond_step takes w dt <= 2 a / (w tau) (6.3e5 steps a
period at w tau = 1e2): 5.0e-4 measured. The transients left after 12
slow time scales are e^-12 = 6e-6 of the signal. So 1e-3 holds with a
margin of two, each modulus relative to itself."""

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


def laws():
    """The single-bond laws the study runs: Zener where the script exists."""
    names = ["Maxwell-exponential", "Maxwell-explicit", "KelvinVoigt", "Burgers-exponential",
             "Burgers-explicit"]
    return names + (["Zener-exponential"] if dma.zener() is not None else [])


def test_registered_and_files(smoke, saved_plots):
    out, ds, printed = smoke
    assert studies.STUDIES["dma"] is dma.run
    assert (out / "dma.png").stat().st_size > 1000
    saved_plots.assert_units("dma.png")
    with xr.open_dataset(out / "dma.nc") as nc:
        assert nc.law.values.tolist() == laws()
        assert nc.w_tau.values.min() == pytest.approx(1e-2)
        assert nc.w_tau.values.max() == pytest.approx(1e2)
    assert "Maxwell-exponential" in printed and "inertia ratio measured" in printed


def closed_form(law, x):
    """E* / E at w tau = x, written out here (issue 20's Maxwell; Kelvin-
    Voigt; Burgers' 1 / J*; the standard linear solid with relaxed spring
    r E): not characterisation's complex_modulus."""
    iwt = 1j * x
    r = dma.ZENER_RELAXED
    return {"Maxwell": x**2 / (1 + x**2) + 1j * x / (1 + x**2),
            "KelvinVoigt": 1 + iwt,
            "Burgers": 1 / (1 + 1 / iwt + 1 / (dma.KELVIN_YOUNG + iwt * dma.KELVIN_VISCOSITY)),
            "Zener": r + x**2 / (1 + x**2) + 1j * x / (1 + x**2)}[law]


@pytest.mark.parametrize("law", ["Maxwell-exponential", "KelvinVoigt", "Burgers-exponential",
                                 "Zener-exponential"])
def test_one_bond_meets_the_closed_forms_within_1e_3(smoke, law):
    """E' and E'' each within 1e-3 of itself at every w tau of the sweep."""
    if law not in laws():
        pytest.skip("docs/examples/zener.py is not in this checkout")
    row = bond(smoke).sel(law=law)
    assert row.w_tau.size == 5
    assert np.abs(row.storage_error_self).max() < 1e-3
    assert np.abs(row.loss_error_self).max() < 1e-3
    exact = dma.YOUNG * closed_form(law.split("-")[0], row.w_tau.values)
    np.testing.assert_allclose(row.storage, exact.real, rtol=1e-3, atol=0)
    np.testing.assert_allclose(row.loss, exact.imag, rtol=1e-3, atol=0)
    np.testing.assert_allclose(row.tan_delta, exact.imag / exact.real, rtol=2e-3, atol=0)


def test_kelvin_voigt_is_its_discrete_form_and_needs_the_step(smoke):
    """The run is E + eta (1 - e^{-i w dt}) / dt to round-off; at the same
    w tau the step of a period / 4096 (issue 20's first attempt) would miss
    E' by 7.7e-2 at w tau = 1e2, bond_step's is within 1e-3."""
    row = bond(smoke).sel(law="KelvinVoigt")
    w, dt = row.omega.values, row.dt.values
    eta = dma.YOUNG * dma.TAU
    discrete = lambda step: dma.YOUNG + eta * (1 - np.exp(-1j * w * step)) / step  # noqa: E731
    simulated = row.storage.values + 1j * row.loss.values
    assert np.abs(simulated - discrete(dt)).max() < 1e-6 * np.abs(discrete(dt)).min()
    coarse = discrete(2 * np.pi / w / 4096)
    assert coarse.real[-1] / dma.YOUNG - 1 == pytest.approx(0.077, rel=1e-2)
    assert np.all(np.abs(discrete(dt).real / dma.YOUNG - 1) < 1e-3)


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
