"""Calibration (studies/calibration.py): known bond parameters recovered from
synthetic curves made by the same simulation (so the model is exact and
only the noise and the optimiser stand between the fit and the truth): a
Maxwell creep curve with 1 % noise (E, eta within 2 %, and within 2 sigma
of the Jacobian's uncertainty), a Burgers DMA sweep without noise (all four
parameters within 2 %, in fact to the optimiser's tolerance); the Dask
path gives the serial path's answer and reuses its case files; ``viscobond
calibrate`` from a script and a CSV; bad input refused before any run."""

import textwrap

import distributed
import numpy as np
import pytest
import xarray as xr

from viscobond.engine.cli import main
from viscobond.studies import characterisation as ch
from viscobond.studies.calibration import calibrate, read_target
from viscobond.systems.bond_laws import Burgers, Maxwell

TRUE = {"young": 3e8, "viscosity": 2e6}
TAU = TRUE["viscosity"] / TRUE["young"]
BOUNDS = {"young": (1e8, 1e9), "viscosity": (5e5, 1e7)}
START = {"young": 6e8, "viscosity": 8e5}
CREEP = {"stress": 1e5, "samples": 60}


def maxwell_bond(young, viscosity):
    return ch.bond(Maxwell(relaxation="exponential"), young=young, viscosity=viscosity)


@pytest.fixture(scope="module")
def creep_target():
    """The creep curve of the true bond over 2 tau, each sample times (1 +
    0.01 N(0, 1)), seeded."""
    truth = ch.creep(maxwell_bond(**TRUE), duration=2 * TAU, **CREEP)
    noise = np.random.default_rng(20).standard_normal(truth.time.size)
    return truth[["strain"]].assign(strain=truth.strain * (1 + 0.01 * noise))


@pytest.fixture(scope="module")
def creep_fit(creep_target):
    return calibrate(maxwell_bond, creep_target, BOUNDS, "creep", start=START,
                     scheduler="serial", progress=False, **CREEP)


def test_creep_recovers_young_and_viscosity_within_2_sigma(creep_fit):
    fit = creep_fit
    for name, value in TRUE.items():
        assert abs(fit.parameters[name] / value - 1) < 0.02, fit.table()
        assert abs(fit.parameters[name] - value) < 2 * fit.uncertainty[name], fit.table()
        # 59 samples of 1 % noise: sigma of a few tenths of a percent, not zero
        assert 1e-4 < fit.uncertainty[name] / value < 1e-2
    assert fit.residual == pytest.approx(0.01, rel=0.3)    # the noise level
    assert fit.success and fit.simulations == fit.cases_used == fit.cases.case.size
    assert 3 <= fit.simulations < 60
    assert abs(fit.correlation[0, 1]) < 1 and fit.correlation[0, 0] == pytest.approx(1)
    ds = fit.dataset()
    assert ds.attrs["simulations"] == fit.simulations
    assert ds.fit_strain.dims == ("target_time",)
    assert np.abs(ds.young.values / START["young"] - 1).min() < 1e-12   # the start is a case


def test_burgers_dma_recovers_all_four():
    law = Burgers(relaxation="exponential")

    def build(young, viscosity, kelvin_young, kelvin_viscosity):
        return ch.bond(law, young=young, viscosity=viscosity, kelvin_young=kelvin_young,
                       kelvin_viscosity=kelvin_viscosity)

    true = {"young": 1e8, "viscosity": 1e3, "kelvin_young": 1e8, "kelvin_viscosity": 5e2}
    # w tau = 0.1 .. 10 (tau = 1e-5 s) spans the Maxwell flow, the Kelvin arm's
    # retardation (eta_K / E_K = tau / 2) and the glassy 1 / E; a coarse step
    # is enough: the target is made by the same discretisation
    options = dict(steps_per_period=16, steps_per_tau=2, samples_per_period=8, periods=1)
    frequencies = np.logspace(-1, 1, 5) / 1e-5 / (2 * np.pi)
    target = ch.dma(build(**true), frequencies, **options)[["storage", "loss"]]
    start = {k: v * (1.4 if i % 2 else 0.7) for i, (k, v) in enumerate(true.items())}
    fit = calibrate(build, target, {k: (v / 3, v * 3) for k, v in true.items()}, "dma",
                    start=start, scheduler="serial", progress=False, **options)
    for name, value in true.items():
        assert abs(fit.parameters[name] / value - 1) < 0.02, fit.table()
    assert fit.residual < 1e-8 and fit.simulations >= 5


def test_dask_path_and_case_files(creep_target, tmp_path):
    """An in-process Dask client: the same simulations as the serial path, so
    the same fit, bit for bit; a rerun on the same folder finds every case
    file and runs none. (Started near the solution: a few iterations.)"""
    near = {"young": 3.3e8, "viscosity": 1.8e6}
    options = dict(start=near, progress=False, **CREEP)
    serial = calibrate(maxwell_bond, creep_target, BOUNDS, "creep", scheduler="serial",
                       **options)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=1,
                            dashboard_address=None) as client:
        first, again = (calibrate(maxwell_bond, creep_target, BOUNDS, "creep",
                                  scheduler=client, out=str(tmp_path), **options)
                        for _ in range(2))
    assert first.parameters == serial.parameters
    assert first.simulations == serial.simulations
    assert len(list(tmp_path.glob("case-*.nc"))) == first.simulations
    assert again.simulations == 0 and again.cases_used == first.cases_used
    assert again.parameters == first.parameters


def test_command_line(creep_target, tmp_path):
    script = tmp_path / "specimen.py"
    script.write_text(textwrap.dedent(f"""
        import viscobond as vb
        from viscobond.studies import characterisation as ch

        PARAMETERS = {BOUNDS!r}
        START = {START!r}
        TEST = "creep"
        OPTIONS = {CREEP!r}

        def build(young, viscosity):
            return ch.bond(vb.Maxwell(relaxation="exponential"), young=young,
                           viscosity=viscosity)
        """))
    csv = tmp_path / "creep.csv"
    np.savetxt(csv, np.c_[creep_target.time, creep_target.strain], delimiter=",",
               header="time,strain", comments="")
    assert read_target(csv, "creep").strain.equals(creep_target.strain.reset_coords(drop=True))
    out = tmp_path / "out"
    assert main(["calibrate", str(script), "--target", str(csv), "--scheduler", "serial",
                 "--out", str(out)]) == 0
    with xr.open_dataset(out / "calibration.nc") as ds:
        assert abs(ds.attrs["fitted_young"] / TRUE["young"] - 1) < 0.02
    assert "simulations run" in (out / "calibration.txt").read_text()


@pytest.mark.parametrize("change, message", [
    (dict(parameters={"young": (1e9, 1e8)}), r"parameters\['young'\] must be finite bounds"),
    (dict(parameters={"young": 3e8}), r"parameters\['young'\] must be \(lo, hi\)"),
    (dict(test="tensile"), "test must be one of"),
    (dict(start={"young": 5e9}), r"start\['young'\] = 5000000000.0 is outside"),
    (dict(error="squared"), "error must be"),
])
def test_bad_input_refused(creep_target, change, message):
    args = dict(build=maxwell_bond, target=creep_target, parameters=BOUNDS, test="creep",
                scheduler="serial", progress=False)
    args.update(change)
    with pytest.raises(ValueError, match=message):
        calibrate(**args)


def test_target_without_the_variable_refused(creep_target):
    with pytest.raises(ValueError, match="the creep target has no 'strain'"):
        calibrate(maxwell_bond, creep_target.rename(strain="stress"), BOUNDS, "creep",
                  scheduler="serial")
