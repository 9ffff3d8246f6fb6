import numpy as np
import xarray as xr

from studies import STUDIES, compression


def test_smoke_compression_breaks_the_agglomerate(tmp_path):
    ds = compression.run(out=tmp_path, smoke=True)
    assert STUDIES["compression"] is compression.run
    assert (tmp_path / "compression.png").stat().st_size > 1000
    with xr.open_dataset(tmp_path / "compression.nc") as disk:
        assert disk.sizes["wall"] == 2 and disk.sizes["bond"] == ds.sizes["bond"]
    force, broken = ds.top_force.values, ds.broken_fraction.values
    assert np.all(np.diff(broken) >= 0)  # bonds never heal
    assert broken[0] == 0 and broken[-1] > 0.1
    peak = int(np.argmax(force))
    # most bonds break after the peak force, and the crushed agglomerate carries little
    assert force[peak] > 0 and broken[peak] < 0.5 * broken[-1]
    assert force[-1] < 0.5 * force[peak]
    # the wall travels at its prescribed speed
    np.testing.assert_allclose(ds.displacement, ds.attrs["speed_m_s"] * ds.time, rtol=1e-9)
