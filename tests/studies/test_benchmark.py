"""The benchmark study (studies/benchmark.py), its smoke run through
``viscobond study benchmark``: structure and physics only (the plan, the
numpy twin's agreement, the shares, the memory of the tables), never speed:
timings are what the study measures, not what a test asserts.
"""

import numba
import numpy as np
import pytest
import xarray as xr

from viscobond import studies
from conftest import run_study_cli
from viscobond.studies import benchmark
from viscobond.studies.numpy_reference import STATE, NumpyStep, stresses

#: the numpy twin follows viscobond to round-off
AGREE = 1e-12


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run through the command line; (folder, returned Dataset, stdout)."""
    out = tmp_path_factory.mktemp("benchmark")
    ds, printed = run_study_cli("benchmark", out)
    return out, ds, printed


def test_plot_axes_have_units(smoke, saved_plots):
    saved_plots.assert_units("benchmark.png")


def test_registered():
    assert studies.STUDIES["benchmark"] is benchmark.run


def test_smoke_writes_netcdf_and_png(smoke):
    out, ds, printed = smoke
    png = out / "benchmark.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    with xr.open_dataset(out / "benchmark.nc") as nc:
        n = nc["size"].values
        np.testing.assert_array_equal(n, benchmark.SMOKE_SIZES)
        np.testing.assert_array_equal(nc.bonds.values, 3 * n**2 * (n - 1))
        np.testing.assert_array_equal(nc.particles.values, n**3)
        assert nc.share.dims == ("size", "system")
        assert nc.step_s_repeats.dims == ("size", "repeat")
        for name in ("step_s", "bond_updates_per_s", "build_s", "setup_s"):
            assert nc[name].dims == ("size",) and np.all(np.isfinite(nc[name]) & (nc[name] > 0))
        np.testing.assert_allclose(nc.bond_updates_per_s, nc.bonds / nc.step_s, rtol=1e-12)
        assert list(nc.peer.values) == [p[0] for p in benchmark.PEERS]
        assert all(s == "not run (smoke)" for s in nc.peer_status.values)
        np.testing.assert_array_equal(nc.numpy_relative_difference.values,
                                      ds.numpy_relative_difference.values)
        assert nc.attrs["threads"] == numba.get_num_threads()
        assert nc.attrs["relaxation"] == "exponential"
        assert "exponential" in nc.attrs["law"] and nc.attrs["strength_pa"] == 1e30
        assert nc.attrs["machine_cpus"] >= 1
        assert np.isfinite(nc.attrs["scaling_exponent"])
        assert np.isfinite(nc.attrs["jit_cached_load_s"])
    assert "benchmark:" in printed and "scaling exponent" in printed and "numpy" in printed


def test_numpy_step_agrees_with_viscobond(smoke):
    """The plain numpy step's state after the same steps as viscobond's, at
    the largest smoke size, to round-off; the study's comparison runs both."""
    _, ds, _ = smoke
    diff = ds.numpy_relative_difference
    assert set(diff.quantity.values) == {"displacement", "velocity", "angular_velocity",
                                         "normal", *STATE}
    assert float(diff.max()) <= AGREE, diff.to_series().to_dict()
    assert ds.attrs["compare_size"] == max(benchmark.SMOKE_SIZES)


def test_shuffled_block_is_the_same_physics(smoke):
    """The block with its particles and bonds shuffled (the locality check's
    scene) steps to the same state as in order, particle for particle, to
    round-off: here at 16^3 (11,520 bonds: blocks, colours, Z-order), and in
    the study's own check at the smoke size."""
    _, ds, _ = smoke
    assert ds.attrs["shuffled_kinetic_energy_relative_difference"] <= 1e-12
    assert ds.attrs["shuffled_step_s"] > 0 and ds.attrs["ordered_step_s"] > 0
    n = 16
    ordered, mixed = benchmark.scene(n), benchmark.scene(n, shuffle=benchmark.SHUFFLE)
    order = np.random.default_rng(benchmark.SHUFFLE).permutation(n**3)
    assert not np.array_equal(mixed.particles.position, ordered.particles.position)
    np.testing.assert_array_equal(mixed.particles.position, ordered.particles.position[order])
    start = mixed.particles.position.copy()
    for s in (ordered, mixed):
        s.run(steps=30, dt=1e-7, progress=False)
    for c in ("position", "velocity", "angular_velocity"):
        want, got = getattr(ordered.particles, c)[order], getattr(mixed.particles, c)
        ref = want - start if c == "position" else want  # positions: the displacements
        assert np.abs(got - want).max() <= 1e-12 * np.abs(ref).max() + 1e-300, c


def test_plan_is_fused_and_has_no_neighbour_search(smoke):
    """The shares of each size sum to 1 (the engine loop included); the
    fused bond pass and the leapfrog run, and no neighbour search or contact."""
    _, ds, _ = smoke
    np.testing.assert_allclose(ds.share.sum("system"), 1.0, rtol=1e-9)
    assert np.all(ds.share.values >= 0)
    systems = [str(s) for s in ds.system.values]
    assert not any("Neighbour" in s or "Contact" in s for s in systems)
    assert ds.attrs["neighbour_search_systems"] == 0
    fused = ds.attrs["fused_system"]
    assert fused.startswith("BondKinematics() + BondForce(Maxwell(relaxation='exponential'")
    assert "BondBreakage" in fused and fused in systems
    assert "Leapfrog()" in systems and benchmark.LOOP in systems
    assert ds.share.sel(system=fused).min() > 0


def test_memory_of_the_tables_is_within_the_limits(smoke):
    """Every column of the tables plus the fused pass's scratch: at most 500
    bytes per bond and 300 per particle; the subprocess's resident memory
    was measured."""
    _, ds, _ = smoke
    assert np.all(ds.bytes_per_bond <= benchmark.MEMORY_LIMITS[0])
    assert np.all(ds.bytes_per_particle <= benchmark.MEMORY_LIMITS[1])
    assert np.all(ds.scratch_bytes_per_bond < ds.bytes_per_bond)
    a = ds.attrs
    assert a["rss_growth_per_bond"] > 0 and a["peak_rss_growth_per_bond"] > 0


def test_numpy_step_breaks_the_same_bonds():
    """With strengths the bonds reach, the numpy step breaks the same bonds at
    the same steps as viscobond's fused pass and follows its state."""
    steps, dt = 30, 1e-7
    scene = benchmark.scene(4, seed=2)
    scene.particles.velocity = 100 * scene.particles.velocity  # 1 m/s
    probe = NumpyStep(scene.particles, scene.bonds, relaxation="exponential", breakage=False)
    probe.run(steps, dt)
    sigma, tau = stresses(
        tuple(getattr(probe, s) for s in STATE), probe.normal, probe.bond_radius)
    scene.bonds.sigma_max = np.median(np.abs(sigma))
    scene.bonds.tau_max = np.median(tau)
    twin = NumpyStep(scene.particles, scene.bonds, relaxation="exponential")
    scene.run(steps=steps, dt=dt, progress=False)
    twin.run(steps, dt)
    broken = ~scene.bonds.intact
    assert 0 < broken.sum() < len(broken)
    np.testing.assert_array_equal(twin.intact, scene.bonds.intact)
    np.testing.assert_allclose(twin.broken_time[broken], scene.bonds.broken_time[broken],
                               rtol=1e-12)
    p = scene.particles
    for got, want in ((p.velocity, twin.velocity), (p.angular_velocity, twin.angular_velocity),
                      (scene.bonds.force_normal, twin.force_normal)):
        assert benchmark.relative(got, want) <= AGREE


def test_smoke_has_the_chain_impact_and_profile_tables(smoke):
    """The chain, impact and where-the-time-goes tables are in the NetCDF
    file and the printout; viscobond's rows ran (the peers do not in smoke);
    the impact broke bonds and made contacts, the same bonds at 1 and 2
    threads."""
    out, ds, printed = smoke
    with xr.open_dataset(out / "benchmark.nc") as nc:
        assert list(nc.chain_run.values) == [r[0] for r in benchmark.CHAIN_RUNS]
        assert list(nc.impact_run.values) == [r[0] for r in benchmark.IMPACT_RUNS]
        for name, code in (("chain", [r[1] for r in benchmark.CHAIN_RUNS]),
                           ("impact", [r[1] for r in benchmark.IMPACT_RUNS])):
            status = nc[f"{name}_status"].values
            step = nc[f"{name}_step_s"].values
            for s, c, t in zip(status, code, step):
                if c == "viscobond" and s == "ok":
                    assert np.isfinite(t) and t > 0
                else:
                    assert s != "ok" and np.isnan(t)
            assert all(s == "not run (smoke)" for s, c in zip(status, code) if c != "viscobond")
        tip = nc.chain_tip_deflection.sel(chain_run="viscobond elastic")
        assert 0 < float(tip) < 2 * nc.attrs["chain_static_deflection_m"]
        one = nc.sel(impact_run="viscobond 1 thread")
        assert int(one.impact_broken) > 0 and int(one.impact_contact_samples[-1]) > 0
        assert int(one.impact_wall_contact_samples.max()) > 0
        assert nc.attrs["impact_same_bonds_broken_at_1_and_2_threads"] == 1
        if numba.config.NUMBA_NUM_THREADS >= 2:
            assert (nc.attrs["impact_broken_viscobond_1_thread"]
                    == nc.attrs["impact_broken_viscobond_2_threads"] == int(one.impact_broken))
        np.testing.assert_array_equal(nc.sample_step.values[-1], benchmark.IMPACT_STEPS[1])
        assert nc.case_share.dims == ("case", "case_system")
        np.testing.assert_allclose(nc.case_share.sum("case_system"), 1.0, rtol=1e-9)
        cases = list(nc.case.values)
        assert cases[0].startswith("block") and any(c.startswith("chain") for c in cases)
        assert any(c.startswith("two spheres") for c in cases)
        impact = nc.case_system_s.sel(case="impact (1 thread)")
        systems = [str(s) for s in nc.case_system.values]
        assert impact.sel(case_system=next(s for s in systems
                                           if s.startswith("NeighbourSearch"))) > 0
        assert benchmark.LOOP in systems
        assert nc.attrs["pair_step_s"] > 0 and nc.attrs["pair_run_overhead_s"] > 0
    for text in ("cantilever chain", "impact (876 spheres", "almost empty pipeline",
                 "where the step goes", "viscobond broke"):
        assert text in printed
