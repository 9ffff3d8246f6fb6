"""The drum study's smoke size, and the drum drawn by render and the VTK export."""

import numpy as np
import pytest
import xarray as xr

from viscobond.components.meshes import Triangles
from viscobond.studies import drum, visual


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("drum")
    return drum.run(out=str(out), smoke=True), out


def test_drum_smoke_runs_and_writes_its_files(smoke):
    ds, out = smoke
    for name in ("drum.stl", "drum.nc", "drum.png"):
        assert (out / name).is_file(), name
    on_disk = xr.open_dataset(out / "drum.nc")
    assert set(on_disk.data_vars) >= {"broken_fraction", "drive_torque", "triangle_vertices"}
    fraction = ds.broken_fraction.values
    assert np.all(np.diff(fraction) >= 0) and 0 <= fraction[-1] <= 1
    turns = ds.revolutions.values
    np.testing.assert_allclose(turns, ds.time.values * drum.SIZES[True]["omega"] / (2 * np.pi))
    assert turns[-1] >= 0.9 * drum.SIZES[True]["revolutions"] - turns[1]
    # the drum read back from the study's own STL is the one it turned
    t = Triangles()
    t.add_surface(out / "drum.stl", mesh=0)
    assert ds.sizes["triangle"] == len(t)
    # it turned rigidly: every corner kept its distance from the axis (y)
    radial = np.hypot(ds.triangle_vertices.values[..., 0], ds.triangle_vertices.values[..., 2])
    np.testing.assert_allclose(radial, radial[:1].repeat(len(radial), axis=0), rtol=1e-12,
                               atol=1e-15)
    assert ds.attrs["mesh_rebuilds"] >= 1


def test_render_and_vtk_draw_the_drum(smoke, tmp_path):
    import pyvista as pv

    ds, _ = smoke
    assert "meshes" in visual.scene_meshes(ds, -1)
    paths = visual.render(ds, tmp_path / "frames", name="drum")
    assert len(paths) == 1
    written = visual.export_vtk(ds, tmp_path / "vtk", name="drum")
    reader = pv.get_reader(written["meshes"])
    reader.set_active_time_value(reader.time_values[-1])
    mesh = reader.read()[0]
    np.testing.assert_allclose(mesh.points.reshape(-1, 3, 3), ds.triangle_vertices.values[-1],
                               rtol=1e-6)  # float32 in the VTK file
