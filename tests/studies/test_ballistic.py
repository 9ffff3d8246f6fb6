"""The ballistic study (studies/ballistic.py): its file renders on its own."""

import numpy as np
import xarray as xr

from viscobond.engine.cli import main
from viscobond.studies import ballistic


def test_smoke_file_has_the_radii_and_renders(tmp_path, capsys, saved_plots):
    ds = ballistic.run(out=tmp_path, smoke=True)
    saved_plots.assert_units("ballistic.png")
    with xr.open_dataset(tmp_path / "ballistic.nc") as disk:
        np.testing.assert_array_equal(disk.radius.values, ballistic.build().particles.radius)
        np.testing.assert_array_equal(disk.position.values, ds.position.values)
        assert disk.attrs["max_abs_error_m"] == ds.attrs["max_abs_error_m"] < 1e-12
    capsys.readouterr()
    assert main(["render", str(tmp_path / "ballistic.nc"), "--out", str(tmp_path / "render"),
                 "--size", "160", "120"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "render" / f"ballistic_{ds.sizes['time'] - 1:04d}.png")]
