"""The cantilever chain against its closed forms (studies/cantilever.py).

Static: elastic bonds, Cundall damping to rest; tip deflection, bond shear
forces and hinge moments against the statically determinate solution.
Creep: Maxwell bonds under a constant end load; steady tip rate against
N_b P L_init / (eta A). Both for an axis-aligned and an oblique chain.
"""

import numpy as np
import pytest
import xarray as xr

from viscobond import studies
from conftest import run_study_cli
from viscobond.engine.cli import main
from viscobond.studies import cantilever as cl

N_BONDS, LOAD = 4, 5e-6
OBLIQUE = (1.0, 2.0, 2.0)
AXES = [pytest.param((1.0, 0.0, 0.0), id="axis-x"), pytest.param(OBLIQUE, id="oblique")]


def test_closed_forms_by_hand():
    """The numbers of the formulas for the study's chain, worked out by hand:
    L = 2 r - 2 sqrt(r^2 - r^2 / 4) = (2 - sqrt 3) r, sum_b (N - b - 1/2)^2 = 21."""
    r, E, nu = 1e-3, 1e8, 0.3
    L, A, I = (2 - np.sqrt(3)) * r, np.pi * (r / 2) ** 2, np.pi * (r / 2) ** 4 / 4
    kb, ks = E * I / L, E / (2 * (1 + nu)) * A / L
    bending, shear = cl.static_deflection(N_BONDS, LOAD, parts=True)
    assert bending == pytest.approx(LOAD * (2 * r) ** 2 * 21 / kb, rel=1e-12)
    assert shear == pytest.approx(LOAD * N_BONDS / ks, rel=1e-12)
    assert cl.creep_rate(N_BONDS, LOAD, 7.0) == pytest.approx(N_BONDS * LOAD * L / (7.0 * A),
                                                              rel=1e-12)
    # Euler-Bernoulli over the chain length is far off (the spheres are rigid)
    assert LOAD * (N_BONDS * 2 * r) ** 3 / (3 * E * I) > 5 * (bending + shear)


@pytest.mark.parametrize("axis", AXES)
def test_closed_form_solves_the_linearised_chain(axis):
    """The derivation, checked against a 3-D linear solve of the same law."""
    K, _ = cl.linear_stiffness(N_BONDS, axis=axis)
    _, e = cl.directions(axis)
    f = np.zeros(len(K))
    f[-6:-3] = LOAD * e
    q = np.linalg.solve(K, f)
    assert q[-6:-3] @ e == pytest.approx(cl.static_deflection(N_BONDS, LOAD), rel=1e-10)


@pytest.mark.parametrize("axis", AXES)
def test_static_deflection_elastic(axis):
    """Damped to rest (15 first periods, Cundall 0.7): tip deflection within
    1e-4 of the closed form; every bond carries shear P and the hinge moment
    P (x_N - m_b)."""
    ts = cl.setup(N_BONDS)
    a, e = cl.directions(axis)
    scene = cl.build(N_BONDS, LOAD, np.inf, axis=axis, origin=(1e-3, -2e-3, 3e-3),
                     damping=0.7, sample=1000,
                     columns=("position", "velocity", "force_tangential",
                              "moment_tangential"))
    x0 = scene.particles.position[-1].copy()
    ds = scene.run(steps=int(15 * ts["period"] / ts["dt"]), dt=ts["dt"], progress=False)
    last = ds.isel(time=-1)
    u = float((last.position.values[-1] - x0) @ e)
    exact = cl.static_deflection(N_BONDS, LOAD)
    chain = 2 * N_BONDS * cl.MATERIAL["radius"]
    assert 0 < u / chain < 1e-4  # small deflection: geometric non-linearity negligible
    assert u / exact - 1 == pytest.approx(0, abs=1e-4)
    # at rest: the tip moves by far less than 1e-4 u per first period
    assert np.abs(last.velocity.values).max() * ts["period"] < 1e-4 * u
    # shear force P along e on every bond (action on sphere i is +P e: it is
    # pulled along the load by the sphere beyond it); the tilted bond frame
    # moves an O(u / d) ~ 1e-5 part of P into F_n, within the tolerance
    np.testing.assert_allclose(last.force_tangential.values, LOAD * np.tile(e, (N_BONDS, 1)),
                               rtol=0, atol=1e-4 * LOAD)
    # bending moment on sphere i: k_b (theta_j - theta_i) about a x e, = P (x_N - m_b)
    arm = 2 * cl.MATERIAL["radius"] * (N_BONDS - np.arange(N_BONDS) - 0.5)
    np.testing.assert_allclose(last.moment_tangential.values,
                               LOAD * arm[:, None] * np.cross(a, e)[None],
                               rtol=0, atol=1e-4 * LOAD * arm[0])


@pytest.mark.parametrize("axis,relaxation", [pytest.param((1.0, 0.0, 0.0), "explicit",
                                                          id="axis-x-explicit"),
                                             pytest.param(OBLIQUE, "exponential",
                                                          id="oblique-exponential")])
def test_creep_rate(axis, relaxation):
    """tau_t = 5 first periods, damping over the first 6, fit over periods
    8..25: the tip creeps at N_b P L_init / (eta A) within 1 %, and the line
    sits below u_static + rate t by less than one period of creep (start-up
    lag)."""
    _, res = cl.creep(N_BONDS, LOAD, tau_periods=5.0, periods=25.0, relaxation=relaxation,
                      axis=axis)
    assert res["rate"] == pytest.approx(
        N_BONDS * LOAD * cl.constants()["L_init"] / (res["viscosity"] * cl.constants()["A"]),
        rel=1e-12)
    assert abs(res["rate_error"]) < 1e-2
    assert 0 < res["lag_periods"] < 1


def test_registered():
    assert studies.STUDIES["cantilever"] is cl.run
    assert studies.STUDIES["ballistic"] is studies.ballistic.run
    assert studies.DEMO == "cantilever"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset,
    stdout, the saved figures' axis labels)."""
    out = tmp_path_factory.mktemp("cantilever")
    ds, printed = run_study_cli("cantilever", out)
    return out, ds, printed, saved_plots


def test_run_smoke(smoke):
    tmp_path, ds, printed, plots = smoke
    assert "creep rate" in printed
    assert (tmp_path / "cantilever.png").stat().st_size > 1000
    plots.assert_units("cantilever.png")
    with xr.open_dataset(tmp_path / "cantilever.nc") as nc:
        assert nc.sizes["particle"] == N_BONDS + 1 and nc.sizes["bond"] == N_BONDS
        assert nc.sizes["time"] == ds.sizes["time"]
        # measured from the file's positions, against the closed form
        u = (nc.position.values[:, -1] - nc.position.values[0, -1]) @ np.array([0, 1.0, 0])
        t = nc.time.values
        eta = float(nc.attrs["viscosity_Pa_s"])
        rate = cl.creep_rate(N_BONDS, LOAD, eta)
        assert float(nc.attrs["creep_rate_analytic_m_s"]) == pytest.approx(rate, rel=1e-12)
        np.testing.assert_allclose(nc.tip_deflection.values, u, rtol=0, atol=1e-20)
    window = t >= float(ds.attrs["fit_from_s"])
    slope = np.polyfit(t[window], u[window], 1)[0]
    assert slope / rate - 1 == pytest.approx(0, abs=1e-2)
    assert float(ds.attrs["creep_rate_rel_error"]) == pytest.approx(slope / rate - 1,
                                                                     abs=1e-9)
    assert float(ds.attrs["static_deflection_m"]) == pytest.approx(
        cl.static_deflection(N_BONDS, LOAD), rel=1e-12)


def test_written_file_renders_with_its_geometry(smoke, capsys):
    """``viscobond render cantilever.nc`` on the study's file alone: the
    geometry in it is the chain's, and the default colour is the normal
    stress (every bond force and moment is recorded), the bonds' stresses
    those of studies.analysis."""
    import imageio.v3 as iio

    from viscobond.studies import analysis, visual

    out, ds, _, _ = smoke
    scene = cl.build()
    with xr.open_dataset(out / "cantilever.nc") as nc:
        np.testing.assert_array_equal(nc.radius.values, scene.particles.radius)
        np.testing.assert_array_equal(np.c_[nc.i.values, nc.j.values],
                                      np.c_[scene.bonds.i, scene.bonds.j])
        np.testing.assert_array_equal(nc.length_init.values, scene.bonds.length_init)
        np.testing.assert_array_equal(nc.bond_radius.values, scene.bonds.radius)
        mesh = visual.bond_mesh(nc.load(), -1)
        stress = analysis.bond_stress(nc, scene.bonds)
    np.testing.assert_allclose(mesh.cell_data["sigma"], stress.sigma.values[-1], rtol=1e-12)
    assert np.all(stress.sigma.values[-1] > 0)
    capsys.readouterr()
    assert main(["render", str(out / "cantilever.nc"), "--time", "0", "1e9", "--out",
                 str(out / "render"), "--size", "320", "240"]) == 0
    printed = capsys.readouterr().out.split()
    last = ds.sizes["time"] - 1
    assert [p.rsplit("/", 1)[-1] for p in printed] == [
        "cantilever_0000.png", f"cantilever_{last:04d}.png"]
    image = iio.imread(out / "render" / f"cantilever_{last:04d}.png")
    assert image.shape[:2] == (240, 320)
    assert (image[..., :3] < 250).any(axis=-1).mean() > 0.02  # something drawn
    plotter = visual.scene_plotter(out / "cantilever.nc", window_size=(160, 120))
    assert list(plotter.scalar_bars.keys()) == ["normal stress [Pa]"]
    plotter.close()
