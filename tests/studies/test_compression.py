import numpy as np
import pytest
import xarray as xr

from viscobond.engine.cli import main
from viscobond.studies import STUDIES, compression


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, saved_plots):
    """One smoke run; (folder, returned Dataset, the saved figures' axis labels)."""
    out = tmp_path_factory.mktemp("compression")
    return out, compression.run(out=out, smoke=True), saved_plots


def test_smoke_compression_breaks_the_agglomerate(smoke):
    tmp_path, ds, plots = smoke
    assert STUDIES["compression"] is compression.run
    assert (tmp_path / "compression.png").stat().st_size > 1000
    plots.assert_units("compression.png")
    with xr.open_dataset(tmp_path / "compression.nc") as disk:
        assert disk.sizes["wall"] == 2 and disk.sizes["bond"] == ds.sizes["bond"]
        for name in ("displacement", "strain", "top_force", "broken_fraction"):
            np.testing.assert_array_equal(disk[name].values, ds[name].values)
    force, broken = ds.top_force.values, ds.broken_fraction.values
    assert np.all(np.diff(broken) >= 0)  # bonds never heal
    assert broken[0] == 0 and broken[-1] > 0.1
    peak = int(np.argmax(force))
    # most bonds break after the peak force, and the crushed agglomerate carries little
    assert force[peak] > 0 and broken[peak] < 0.5 * broken[-1]
    assert force[-1] < 0.5 * force[peak]
    # the wall travels at its prescribed speed
    np.testing.assert_allclose(ds.displacement, ds.attrs["speed_m_s"] * ds.time, rtol=1e-9)


def test_broken_fraction_counts_the_recorded_intact_flags(smoke):
    _, ds, _ = smoke
    intact = ds.intact.values
    np.testing.assert_allclose(ds.broken_fraction.values,
                               (~intact).sum(axis=1) / intact.shape[1], rtol=0, atol=1e-15)
    # the broken times recorded with them tell the same
    broken = ~(ds.time.values[:, None] >= ds.broken_time.values[None, :])
    np.testing.assert_array_equal(intact, broken)


def test_written_file_renders_the_crushing(smoke, capsys):
    """``viscobond render compression.nc``: positions and geometry are in
    the file, the walls' normals and recorded points too; the intact bonds
    are coloured by their strain (no bond forces are recorded), the broken
    ones thin and grey."""
    import imageio.v3 as iio

    out, ds, _ = smoke
    with xr.open_dataset(out / "compression.nc") as disk:
        assert disk.position.dims == ("time", "particle", "xyz")
        assert disk.radius.sizes["particle"] == ds.attrs["particles"]
        assert disk.i.sizes["bond"] == ds.attrs["bonds"]
        assert disk.wall_normal.dims == ("wall", "xyz")
        assert disk.wall_point.dims == ("time", "wall", "xyz")
    capsys.readouterr()
    assert main(["render", str(out / "compression.nc"), "--out", str(out / "render"),
                 "--size", "320", "240", "--movie", "crush.gif", "--time", "0", "1"]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == 3 and printed[-1].endswith("crush.gif")
    assert iio.imread(printed[-1]).shape[0] == 2
    image = iio.imread(printed[1])
    assert (image[..., :3] < 250).any(axis=-1).mean() > 0.02  # something drawn
