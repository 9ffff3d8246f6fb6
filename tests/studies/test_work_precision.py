"""The work-precision study (studies/work_precision.py), its smoke run through
``viscobond study work-precision``: files written and equal to the returned
Dataset, the exact references checked against closed forms written out here,
and the physics of the sweep (orders, monotone errors, the exponential update
below the explicit one at equal dt, unstable points kept and marked). Timings
are recorded by the study but never asserted on.

Tolerances on the observed orders. The smoke sweep fits the three points
dt / dt_crit = 0.27, 0.08, 0.025. Second-order variants: the next error term
is O(dt^3) relative to O(dt^2), at most ~(w dt) ~ 0.5 times the leading one at
the coarsest of them and falling with dt, which moves a three-point slope by
a few hundredths (measured: 2.00-2.02); 0.1 is allowed. Explicit relaxation:
its error is O(z) plus leapfrog's O((w dt)^2); on the ramp, the creeping pair
and the chain the first-order term dominates (measured slopes 1.02-1.05), 0.1
allowed. On the cantilever the relaxing springs (shear, axial) carry a small
share of the bending-dominated deflection, so the O(z) term only dominates at
small dt and the slope lies between 1 and 2 (1.28 measured; local slopes 1.30,
1.38, 1.18), approaching 1 as dt shrinks: asserted as such.
"""

import math

import numpy as np
import pytest
import xarray as xr

from viscobond import studies
from conftest import run_study_cli
from viscobond.studies import cantilever as cantilever_study
from viscobond.studies import work_precision as wp
from viscobond.studies.analysis import bond_stiffness

ORDER_TOL = 0.1


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset, stdout)."""
    out = tmp_path_factory.mktemp("work_precision")
    ds, printed = run_study_cli("work-precision", out)
    return out, ds, printed


def test_registered():
    assert studies.STUDIES["work-precision"] is wp.run


def test_plot_axes_carry_units(smoke, saved_plots):
    saved_plots.assert_units("work_precision.png")


def test_smoke_writes_netcdf_and_png_matching_the_dataset(smoke):
    out, ds, printed = smoke
    png = out / "work_precision.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    with xr.open_dataset(out / "work_precision.nc") as nc:
        assert nc.error.dims == ("problem", "variant", "dt_ratio")
        assert list(nc.problem.values) == list(wp.PROBLEMS)
        assert list(nc.variant.values) == ["explicit", "exponential", "trapezoidal"]
        assert nc.sizes["dt_ratio"] >= 4
        r = nc.dt_ratio.values
        assert r[0] == pytest.approx(0.8) and r[-1] <= 0.03 and np.all(np.diff(r) < 0)
        for name in ("error", "stable", "run_time_s", "steps", "order", "speedup"):
            np.testing.assert_array_equal(nc[name].values, ds[name].values)
        # every point that finished was timed, at least once, with a positive time
        # or marked (nan) as not above the call overhead, which the smoke's short
        # runs can be on a loaded machine (a timing, which no test asserts: a fresh
        # clone's run beside another suite had the finest point below it once)
        done = np.isfinite(nc.error.values)
        assert np.all(nc.repeats.values[done] >= 1)
        t = nc.run_time_s.values
        assert np.all((t[done] > 0) | np.isnan(t[done]))
        # the stable flag is the stated criterion on the stored error
        np.testing.assert_array_equal(nc.stable.values == 1,
                                      nc.error.values < nc.attrs["unstable_error"])
        # the dt of each problem is its sweep ratio times its critical step
        for p in nc.problem.values:
            np.testing.assert_allclose(nc.dt_s.sel(problem=p).values,
                                       r * nc.attrs[f"{p}_dt_crit_s"], rtol=1e-12)
    assert "work-precision:" in printed and printed.count("observed order") == 4


# -- the exact references ----------------------------------------------------------------
def test_creep_reference_reaches_the_steady_creep():
    """REFERENCE.md: under a constant pull x(t) -> (P / k_a)(1 + t / tau -
    1 / (w0 tau)^2); the transient decays like exp(-t / (2 tau)), e^-16 at the
    last sample (t = 32 tau)."""
    pr = wp.creep_pair(40, wp.sweep(4, wp.SMOKE_SPAN))
    tau = pr.attrs["tau_s"]
    t = pr.interval * np.arange(pr.samples + 1)
    assert t[-1] == pytest.approx(32 * tau)
    want = 1 + t[-1] / tau - 1 / pr.attrs["w0_tau"] ** 2
    assert pr.reference[-1, 0] / pr.scale == pytest.approx(want, rel=1e-6)
    assert pr.reference[0, 0] == 0.0


def test_cantilever_system_is_the_cantilever_studys():
    """The linearised system's stiffness has the eigenfrequencies of
    studies/cantilever.py's independent assembly, and its static tip
    deflection is the closed form sum over the bonds' hinges and shear
    springs."""
    p, b = wp.line(6, clamped=[0])
    A, y0, K, M = wp.linear_system(p, b)
    s = 1 / np.sqrt(M)
    w = np.sqrt(np.abs(np.linalg.eigvalsh(K * np.outer(s, s))))
    np.testing.assert_allclose(w, cantilever_study.frequencies(5), rtol=1e-9)
    force = np.zeros(len(M))
    tip_y = wp._columns_of(wp.dofs(p), [5], 1)[0]
    force[tip_y] = 1e-6
    deflection = np.linalg.solve(K, force)[tip_y]
    assert deflection == pytest.approx(cantilever_study.static_deflection(5, 1e-6), rel=1e-9)


def test_axial_chain_frequencies():
    """Fixed-free chain of lumped masses (REFERENCE.md "Cantilever chain"):
    w_j = 2 sqrt(k_a / m) sin((2j - 1) pi / (2 (2 N_b + 1))); dt_crit is
    2 / w_{N_b}, and the elastic axial system has exactly those frequencies."""
    n = 20
    pr = wp.axial_chain(n, wp.sweep(4, wp.SMOKE_SPAN))
    p, b, _ = pr.make()
    w0 = math.sqrt(bond_stiffness(b)["k_a"][0] / p.mass[0])
    nb = n - 1
    w_max = 2 * w0 * math.sin((2 * nb - 1) * math.pi / (2 * (2 * nb + 1)))
    assert pr.dt_crit == pytest.approx(2 / w_max, rel=1e-10)


# -- the sweep ---------------------------------------------------------------------------
def test_observed_orders(smoke):
    _, ds, _ = smoke
    order = ds.order
    for p in wp.PROBLEMS:
        assert abs(float(order.sel(problem=p, variant="trapezoidal")) - 2) <= ORDER_TOL, p
        if p != "axial_ramp":
            assert abs(float(order.sel(problem=p, variant="exponential")) - 2) <= ORDER_TOL, p
        if p != "cantilever":
            assert abs(float(order.sel(problem=p, variant="explicit")) - 1) <= ORDER_TOL, p
    # the ramp's exponential update is the continuous answer: round-off, no order
    assert math.isnan(float(order.sel(problem="axial_ramp", variant="exponential")))
    assert float(ds.error.sel(problem="axial_ramp", variant="exponential").max()) < 1e-13
    # cantilever, explicit: between the orders, and first order taking over as dt shrinks
    e = ds.error.sel(problem="cantilever", variant="explicit").values
    slopes = np.diff(np.log(e)) / np.diff(np.log(ds.dt_ratio.values))
    assert 1.0 < float(order.sel(problem="cantilever", variant="explicit")) < 1.6
    assert slopes[-1] < slopes[:-1].min() and slopes[-1] < 1.3, slopes


def test_errors_decrease_with_dt(smoke):
    _, ds, _ = smoke
    for p in wp.PROBLEMS:
        for v in wp.VARIANTS:
            if (p, v) == ("axial_ramp", "exponential"):
                continue  # round-off
            d = ds.sel(problem=p, variant=v)
            e = d.error.values[d.stable.values == 1]
            assert e.size >= 3 and np.all(np.diff(e) < 0), (p, v, e)


def test_exponential_is_more_accurate_than_explicit_at_equal_dt(smoke):
    """At every dt where the explicit update is stable, on every problem
    (all of them creep or relax through the Maxwell bonds)."""
    _, ds, _ = smoke
    for p in wp.PROBLEMS:
        d = ds.sel(problem=p)
        ok = d.stable.sel(variant="explicit").values == 1
        explicit = d.error.sel(variant="explicit").values[ok]
        exponential = d.error.sel(variant="exponential").values[ok]
        assert ok.sum() >= 3 and np.all(exponential < explicit), (p, explicit, exponential)


def test_unstable_points_are_kept_and_marked(smoke):
    """Creep pair, w0 tau = 2: explicit relaxation is stable only below
    dt w0 = 2 r with 4 r^2 + 2 r (2 / (w0 tau)) = 4, r = (sqrt(17) - 1) / 4
    = 0.78 of dt_crit, so its 0.8 point is unstable (kept, flagged, its error
    far beyond the threshold), while the other updates are stable there;
    every other point of the sweep is stable."""
    _, ds, _ = smoke
    r_limit = (math.sqrt(17) - 1) / 4
    assert ds.attrs["creep_pair_explicit_unstable_above_ratio"] == pytest.approx(r_limit,
                                                                                  rel=1e-6)
    stable = ds.stable.values.astype(bool)
    beyond = ds.dt_ratio.values > r_limit
    creep = list(ds.problem.values).index("creep_pair")
    explicit = list(ds.variant.values).index("explicit")
    assert beyond.sum() == 1
    want = np.ones_like(stable)
    want[creep, explicit, beyond] = False
    np.testing.assert_array_equal(stable, want)
    assert ds.error.values[creep, explicit, beyond][0] > 10 * ds.attrs["unstable_error"]


def test_cantilever_is_linear_to_far_below_its_errors(smoke):
    _, ds, _ = smoke
    smallest = float(ds.error.sel(problem="cantilever").min())
    assert ds.attrs["cantilever_nonlinearity"] < 1e-3 * smallest


def test_exponential_needs_fewer_steps_at_equal_error(smoke):
    """The noise-free form of the work-precision claim: every variant costs
    the same per step, so the steps each needs for an error measure the work.
    At every error level both curves reach (bounds included), the exponential
    and the trapezoidal update need fewer steps than the explicit one, on
    every problem."""
    _, ds, _ = smoke
    for v in ("exponential", "trapezoidal"):
        x = ds.speedup_steps.sel(variant=v)
        kind = ds.speedup_steps_kind.sel(variant=v)
        defined = np.isfinite(x.values)
        for p in wp.PROBLEMS:
            assert defined[list(ds.problem.values).index(p)].any(), (v, p)
        # an upper bound (-1) could hide a loss; none occurs: explicit never
        # reaches a level at its coarsest stable point before the others
        assert not np.any(kind.values[defined] == -1)
        assert np.all(x.values[defined] > 1), (v, x.values)


def test_cantilever_diagnosis_shows_why_its_gain_is_small(smoke):
    """Cantilever: the bending moments do not relax by default, and the
    relaxing springs carry ~1/200 of the deflection, so at the coarsest dt the
    explicit error is hardly above the exponential one (leapfrog's error
    dominates both). With relax_moments=True the whole deflection relaxes and
    the explicit update's O(z) error dominates at every dt of the sweep."""
    _, ds, _ = smoke
    a = ds.attrs
    d = ds.sel(problem="cantilever", dt_ratio=ds.dt_ratio.values[0])
    default = float(d.error.sel(variant="explicit") / d.error.sel(variant="exponential"))
    ratios = np.atleast_1d(a["cantilever_relax_moments_explicit_error"]) / \
        np.atleast_1d(a["cantilever_relax_moments_exponential_error"])
    assert np.atleast_1d(a["cantilever_relax_moments_dt_ratio"])[0] == pytest.approx(0.8)
    assert 1 < default < 2 and np.all(ratios > 20), (default, ratios)


def test_time_to_reach_skips_times_below_resolution():
    """A stepping time at or below the call-overhead subtraction's resolution
    (0 after clamping) has no log: it is left out, not a math domain error."""
    from viscobond.studies.work_precision import time_to_reach

    error = np.array([0.249, 0.055, 0.0149])
    ok = np.ones(3, bool)
    assert time_to_reach(0.1, error, np.array([0.0, 6.5e-4, 2.8e-3]), ok) == (6.5e-4, True)
    t, bound = time_to_reach(0.03, error, np.array([1e-4, 6.5e-4, 2.8e-3]), ok)
    assert 6.5e-4 < t < 2.8e-3 and not bound
