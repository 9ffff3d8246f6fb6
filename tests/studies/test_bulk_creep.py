"""The bulk creep study's smoke size: a periodic bonded lattice crept under
the cell servo and relaxed, against the lattice's closed forms."""

import numpy as np
import pytest
import xarray as xr

from viscobond.studies import bulk_creep


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("bulk_creep")
    return bulk_creep.run(out=str(out), smoke=True), out


def test_bulk_creep_smoke_writes_its_files(smoke):
    ds, out = smoke
    for name in ("bulk_creep.nc", "bulk_creep.png"):
        assert (out / name).is_file(), name
    on_disk = xr.open_dataset(out / "bulk_creep.nc")
    assert set(on_disk.data_vars) >= {"strain", "stress", "hold_error", "creep_rate",
                                      "relaxation_time"}
    assert list(ds.law.values) == list(bulk_creep.LAWS)


def test_the_servo_holds_the_stress_for_every_update_and_burgers(smoke):
    ds, _ = smoke
    assert np.all(ds.hold_error.values <= 1e-3)
    # the proportional servo's lag, dt / (q tau) (Servo's docstring), doubled by Burgers'
    # Kelvin arm at the start of the creep
    lag = 1 / (bulk_creep.Q * bulk_creep.SIZES[True]["ratio"])
    maxwell = [str(n).startswith("maxwell") for n in ds.law.values]
    np.testing.assert_allclose(ds.hold_error.values[maxwell], lag, rtol=0.02)


def test_creep_rate_and_relaxation_time_match_the_lattice(smoke):
    ds, _ = smoke
    maxwell = ds.sel(law=[n for n in ds.law.values if str(n).startswith("maxwell")])
    assert np.all(maxwell.creep_rate_error.values <= 1e-3)
    assert np.all(maxwell.relaxation_time_error.values <= 1e-3)
    # the closed form itself: sigma d L_init / (A eta) at the target stress, to the lag
    m = bulk_creep.MATERIAL
    r, rb = m["radius"], m["radius_ratio"] * m["radius"]
    d, area = 2 * r, np.pi * rb**2
    l_init = d - 2 * np.sqrt(r**2 - rb**2)
    eta = m["young"] * ds.attrs["tau_s"]
    closed = bulk_creep.STRESS * d * l_init / (area * eta)
    np.testing.assert_allclose(maxwell.creep_rate.values, closed, rtol=1e-3)
    np.testing.assert_allclose(maxwell.relaxation_time_closed.values,
                               eta / m["young"], rtol=1e-12)


def test_bulk_creep_is_a_study():
    from viscobond import studies

    assert studies.STUDIES["bulk-creep"] is bulk_creep.run
