"""The law comparison study (studies/compare_laws.py): its closed forms
against the laws' own equations solved independently (scipy), and its smoke
run through ``viscobond study compare-laws``: NetCDF and PNG written, every
exported law (and relaxation update) along ``law``, every creep and
relaxation error within 1e-3, and round-off where the update is exact.
"""

import math

import mpmath
import numpy as np
import pytest
import xarray as xr
from scipy.integrate import quad

from viscobond import studies
import viscobond.systems.bond_laws as bond_laws
from conftest import run_study_cli
from viscobond.engine.cli import main
from viscobond.studies import compare_laws as cl
from viscobond.systems.bond_laws.base import RELAXATION, BondLaw

#: Relaxation runs whose update is exact for the ramp's constant velocity
#: over every step: the laws with no viscous state (F from the positions and
#: the step's velocity) and the exponential updates. Everything else is a
#: first-order (explicit updates, Kelvin-Voigt's dashpot on the half-step
#: velocity under inertia) or second-order (leapfrog) approximation.
EXACT_RELAXATION = {"Elastic", "KelvinVoigt", "Maxwell-exponential", "Burgers-exponential"}


def expected_laws():
    """What the study must cover: every BondLaw class systems.bond_laws
    exports, once per relaxation update where it has the option."""
    names = set()
    for name in bond_laws.__all__:
        cls = getattr(bond_laws, name)
        if isinstance(cls, type) and issubclass(cls, BondLaw) and cls is not BondLaw:
            names |= ({f"{name}-{m}" for m in RELAXATION} if "relaxation" in cls.options
                      else {name})
    return names


def springs(name):
    """(k, c, k_K, c_K) [N/m, N s/m] of the study's pair for law ``name``."""
    c = cl.constants()
    law = getattr(bond_laws, name)()
    columns = cl.material(law)
    to_bond = lambda modulus: modulus * c["area"] / c["length_init"]
    return (c["k"], to_bond(columns["viscosity"]), to_bond(columns["kelvin_young"]),
            to_bond(columns["kelvin_viscosity"]))


# -- the closed forms ----------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-3, 1.0, 10.0, 30.0])
def test_expm_matches_mpmath(scale):
    """Random matrices, and stiff stable ones (rates 0.01 ... 10 times the
    scale in a random orthonormal basis: a fast dashpot next to a slow spring),
    against mpmath's expm in 50 digits. (scipy's expm was the reference once:
    on the random 2 x 2 of scale 30 it is 2300 eps off, half the tolerance,
    where the study's is 100 eps off.) Each of the s squarings of a / 2^s
    about doubles the relative error: with s <= 10 here, 2^10 eps = 2.3e-13,
    and the largest error seen is 540 eps, on the stiff 2 x 2 of scale 30."""
    rng = np.random.default_rng(int(scale * 7))
    for n in (2, 4, 6):
        q = np.linalg.qr(rng.normal(0, 1, (n, n)))[0]
        for a in (rng.normal(0, scale, (n, n)),
                  q @ np.diag(-scale * np.logspace(-2, 1, n)) @ q.T):
            with mpmath.workdps(50):
                want = np.array(mpmath.expm(mpmath.matrix(a.tolist())).tolist(), dtype=float)
            assert np.abs(cl.expm(a) - want).max() <= 1e-12 * np.abs(want).max()
    assert np.array_equal(cl.expm(np.zeros((3, 3))), np.eye(3))


def law_matrix(name, k, c, kK, cK, mass, load):
    """The law's own equations (its docstring) with the mass under the pull,
    as y' = A y for y = (x, x', [F, [x_K]], 1) from y = (0, .., 0, 1), the
    elongation y[0], in mpmath numbers: Elastic m x'' = P - k x; Kelvin-Voigt
    m x'' = P - k x - c x'; Maxwell F' = k x' - F k / c; Burgers
    x_K' = (F - k_K x_K) / c_K, F' = k (x' - x_K') - F k / c; m x'' = P - F
    for the last two."""
    k, c, kK, cK, m, P = (mpmath.mpf(v) for v in (k, c, kK, cK, mass, load))
    rows = {
        "Elastic": [[0, 1, 0], [-k / m, 0, P / m], [0, 0, 0]],
        "KelvinVoigt": [[0, 1, 0], [-k / m, -c / m, P / m], [0, 0, 0]],
        "Maxwell": [[0, 1, 0, 0], [0, 0, -1 / m, P / m], [0, k, -k / c, 0], [0, 0, 0, 0]],
        "Burgers": [[0, 1, 0, 0, 0], [0, 0, -1 / m, 0, P / m],
                    [0, k, -k / c - k / cK, k * kK / cK, 0], [0, 0, 1 / cK, -kK / cK, 0],
                    [0, 0, 0, 0, 0]],
    }[name]
    return mpmath.matrix(rows)


@pytest.mark.parametrize("name", sorted(cl.LAWS))
def test_creep_closed_form_solves_the_law_with_inertia(name):
    """The creep closed form (Prony form of the relaxation modulus, float64
    matrix exponential) against the law's own linear ODE solved exactly in
    40-digit arithmetic (mpmath's expm of the sample-to-sample propagator),
    over the study's run: 1e-12 of the largest elongation. The closed form's
    round-off measures 1e-14 to 4e-14 (Kelvin-Voigt); scipy's DOP853 at
    rtol 1e-12, the reference before, was 2e-9 off on the overdamped
    Kelvin-Voigt pair and cannot check this bound."""
    c = cl.constants()
    k, eta, kK, cK = springs(name)
    load = cl.STRAIN * k * c["length_init"]
    t = np.linspace(0, cl.END * c["tau"], 401)
    got = cl.creep(cl.model(name, k, eta, kK, cK), c["mass"], load, t)
    with mpmath.workdps(40):
        A = law_matrix(name, k, eta, kK, cK, c["mass"], load)
        step = mpmath.expm(A * mpmath.mpf(t[1]))  # equal steps: t[s] = s t[1] to round-off
        y = mpmath.matrix([0] * (A.rows - 1) + [1])
        want = [0.0]
        for _ in t[1:]:
            y = step * y
            want.append(float(y[0]))
    want = np.array(want)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
    assert want.max() > 0.9 * load / k  # the pull really stretched it


def burgers_relaxation_modulus(t, k, c, kK, cK):
    """Burgers' G(t), literally as the law's docstring writes it."""
    p1, p2 = c / k + c / kK + cK / kK, c * cK / (k * kK)
    q1, q2 = c, c * cK / kK
    D = math.sqrt(p1**2 - 4 * p2)
    r1, r2 = (p1 - D) / (2 * p2), (p1 + D) / (2 * p2)
    return ((q1 - q2 * r1) * np.exp(-r1 * t) - (q1 - q2 * r2) * np.exp(-r2 * t)) / D


@pytest.mark.parametrize("name", sorted(cl.LAWS))
def test_relaxation_closed_form_is_boltzmanns_integral(name):
    """F(t) of the ramp (x0 over t_r at v, then hold) against
    v int_0^min(t, t_r) G(t - s) ds by quadrature, with G from the laws'
    docstrings (Maxwell k e^{-t k / c}, Burgers' Findley form), plus k x and
    Kelvin-Voigt's dashpot c v over the ramp (0 < t <= t_r)."""
    c = cl.constants()
    k, eta, kK, cK = springs(name)
    x0, ramp = cl.STRAIN * c["length_init"], cl.RAMP * c["tau"]
    v = x0 / ramp
    G = {"Maxwell": lambda t: k * np.exp(-t * k / eta),
         "Burgers": lambda t: burgers_relaxation_modulus(t, k, eta, kK, cK)}.get(name)
    t = np.concatenate([[0.0], np.linspace(0.2, 1.0, 5) * ramp, np.linspace(1.5, 40, 8) * ramp])
    got = cl.relaxation(cl.model(name, k, eta, kK, cK), x0, ramp, t)
    want = []
    for s in t:
        stretch = v * min(s, ramp)
        force = k * stretch if name in ("Elastic", "KelvinVoigt") else 0.0
        if name == "KelvinVoigt" and 0 < s <= ramp:
            force += eta * v
        if G is not None and s > 0:
            force += v * quad(lambda u: G(s - u), 0, min(s, ramp), epsabs=0, epsrel=1e-13)[0]
        want.append(force)
    want = np.array(want)
    assert got[0] == 0.0
    assert np.abs(got - want).max() <= 1e-11 * np.abs(want).max()
    if name != "Elastic" and name != "KelvinVoigt":
        assert got[-1] < 0.5 * got[6]  # it relaxed


def test_quasi_static_creep_is_the_textbook_one():
    """P J(t) of the study against the formulas of the issue and the laws'
    docstrings: Kelvin-Voigt P / k (1 - exp(-t k / c)), Burgers
    P / k_M + P t / c_M + P / k_K (1 - exp(-k_K t / c_K)), Maxwell P / k + P t / c,
    Elastic P / k."""
    t = np.linspace(0, 4e-4, 9)
    for name, want in (
            ("KelvinVoigt", lambda k, c, kK, cK: (1 - np.exp(-t * k / c)) / k),
            ("Burgers", lambda k, c, kK, cK: 1 / k + t / c + (1 - np.exp(-kK * t / cK)) / kK),
            ("Maxwell", lambda k, c, kK, cK: 1 / k + t / c),
            ("Elastic", lambda k, c, kK, cK: np.full_like(t, 1 / k))):
        s = springs(name)
        np.testing.assert_allclose(cl.compliance(name, t, *s), want(*s), rtol=1e-13, atol=0)


# -- the smoke run ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset, stdout)."""
    out = tmp_path_factory.mktemp("compare_laws")
    ds, printed = run_study_cli("compare-laws", out)
    return out, ds, printed


def test_registered():
    assert studies.STUDIES["compare-laws"] is cl.run


def test_plot_axes_carry_units(smoke, saved_plots):
    saved_plots.assert_units("compare_laws.png")


def test_smoke_writes_netcdf_and_png_with_every_law(smoke):
    out, ds, printed = smoke
    assert (out / "compare_laws.png").stat().st_size > 1000
    with xr.open_dataset(out / "compare_laws.nc") as nc:
        names = set(nc.law.values.tolist())
        assert names == expected_laws() == set(ds.law.values.tolist())
        assert {"Maxwell-explicit", "Maxwell-exponential", "Elastic", "KelvinVoigt"} <= names
        for name in names:
            law = name.replace("-", "_")
            assert nc.attrs[f"law_{law}"].startswith(name.split("-")[0] + "(")
            if "-" in name:
                assert nc.attrs[f"law_{law}_relaxation"] == name.split("-")[1]
                assert nc.relaxation_mode.sel(law=name) == name.split("-")[1]
        for var in ("creep_elongation", "creep_exact", "creep_quasi_static",
                    "relaxation_force", "relaxation_exact"):
            assert nc[var].dims == ("law", "time")
            np.testing.assert_array_equal(nc[var].values, ds[var].values)
        assert np.isinf(nc.kelvin_young.sel(law="Maxwell-explicit"))
        assert np.isfinite(nc.viscosity.sel(law="KelvinVoigt"))
    assert "creep error" in printed and "relaxation error" in printed
    for name in names:
        assert name in printed


def test_smoke_errors_against_the_closed_forms(smoke):
    """Recomputed from the file: every creep and relaxation error within 1e-3
    of the closed form's largest value, the exact updates (EXACT_RELAXATION)
    to round-off (1e-10), and the explicit ones visibly not (so the 1e-10
    tells the updates apart)."""
    out, _, _ = smoke
    with xr.open_dataset(out / "compare_laws.nc") as nc:
        errors = {}
        for test, sim in (("creep", "creep_elongation"), ("relaxation", "relaxation_force")):
            exact = nc[f"{test}_exact"].values
            err = np.abs(nc[sim].values - exact).max(axis=1) / np.abs(exact).max(axis=1)
            np.testing.assert_allclose(nc[f"{test}_error"].values, err, rtol=1e-12)
            errors[test] = dict(zip(nc.law.values.tolist(), err))
        tau, dt = nc.attrs["tau_s"], nc.attrs["dt_s"]
    for test, values in errors.items():
        for name, err in values.items():
            assert err <= 1e-3, (test, name, err)
    for name in EXACT_RELAXATION & set(errors["relaxation"]):
        assert errors["relaxation"][name] <= 1e-10, (name, errors["relaxation"][name])
    for name, err in errors["relaxation"].items():
        if name.endswith("explicit"):
            assert err > 0.05 * dt / tau, (name, err)  # first order: about z / 2


def test_smoke_maxwell_relaxation_is_the_exponential(smoke):
    """Maxwell-exponential's recorded tension against the textbook response to
    the ramp from the file's set-up alone: k v tau (1 - e^{-t / tau}) up to
    t_r, then that times e^{-(t - t_r) / tau}."""
    out, _, _ = smoke
    with xr.open_dataset(out / "compare_laws.nc") as nc:
        a = nc.attrs
        t = nc.time.values
        F = nc.relaxation_force.sel(law="Maxwell-exponential").values
    tau, ramp, k = a["tau_s"], a["ramp_s"], a["k_N_m"]
    v = a["stretch_m"] / ramp
    peak = k * v * tau * (1 - np.exp(-ramp / tau))
    want = np.where(t <= ramp, k * v * tau * (1 - np.exp(-t / tau)),
                    peak * np.exp(-(t - ramp) / tau))
    assert np.abs(F - want).max() <= 1e-12 * peak


def test_smoke_file_renders_one_law(smoke, capsys):
    """The file stacks the laws' creep tests: their positions (law, time,
    particle, xyz) and the pair's geometry, so ``viscobond render
    compare_laws.nc --select law=NAME`` draws one, its bond coloured by the
    strain, which is the recorded elongation over L_init."""
    from viscobond.studies import visual

    out, ds, _ = smoke
    with xr.open_dataset(out / "compare_laws.nc") as nc:
        assert nc.position.dims == ("law", "time", "particle", "xyz")
        run = visual.select_run(nc.load(), {"law": "Maxwell-exponential"})
    strain = visual.bond_mesh(run, -1).cell_data["strain"]
    np.testing.assert_allclose(strain * run.length_init.values,
                               ds.creep_elongation.sel(law="Maxwell-exponential")[-1],
                               rtol=1e-14)
    capsys.readouterr()
    assert main(["render", str(out / "compare_laws.nc"), "--select", "law=Maxwell-exponential",
                 "--out", str(out / "render"), "--size", "160", "120"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed[-1].endswith(f"compare_laws_law-Maxwell-exponential_"
                                f"{ds.sizes['time'] - 1:04d}.png")
