"""Off-screen pictures and the VTK time series of recorded runs."""

import numpy as np
import pytest
import pyvista as pv
import xarray as xr
from scipy import ndimage

from viscobond.engine.cli import main
from viscobond.studies import visual

CENTRES = np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 0.0], [-2.0, 2.5, 0.5]])
RADII = np.array([0.5, 0.8, 0.6])


def recorded(times=(0.0, 1.0, 2.0)):
    """A small recorded run written by hand: four particles drifting along x,
    three bonds with known forces, bond 2 breaking at t = 1."""
    nt = len(times)
    x0 = np.array([[0.0, 0, 0], [2.0, 0, 0], [4.0, 0, 0], [2.0, 2.0, 0]])
    drift = np.asarray(times)[:, None, None] * np.array([0.5, 0.0, 0.0])
    rng = np.random.default_rng(1)
    force = rng.normal(size=(nt, 3, 3))
    broken_time = np.array([np.nan, np.nan, 1.0])
    ds = xr.Dataset(
        {"position": (("time", "particle", "xyz"), x0 + drift, {"units": "m"}),
         "velocity": (("time", "particle", "xyz"), np.broadcast_to([0.5, 0, 0], (nt, 4, 3))),
         "force_normal": (("time", "bond", "xyz"), force, {"units": "N"}),
         "force_tangential": (("time", "bond", "xyz"), 0.1 * force),
         "moment_normal": (("time", "bond", "xyz"), np.zeros((nt, 3, 3))),
         "moment_tangential": (("time", "bond", "xyz"), 0.01 * force),
         "intact": (("time", "bond"), ~(np.asarray(times)[:, None] >= broken_time)),
         "broken_time": ("bond", broken_time)},
        coords={"time": ("time", np.asarray(times, float), {"units": "s"}),
                "step": ("time", np.arange(nt))})
    particles = type("P", (), {"radius": np.array([1.0, 1.0, 1.0, 0.7])})
    bonds = type("B", (), {"i": np.array([0, 1, 1]), "j": np.array([1, 2, 3]),
                           "radius": np.array([0.5, 0.4, 0.3]),
                           "distance_init": np.array([2.0, 2.0, 2.0]),
                           "length_init": np.array([0.27, 0.27, 0.58])})
    return visual.with_geometry(ds, particles, bonds), bonds


def test_rendered_spheres_sit_at_their_projected_centres_with_their_radii():
    ds = xr.Dataset({"position": (("time", "particle", "xyz"), CENTRES[None])},
                    coords={"time": [0.0]})
    ds = visual.with_geometry(ds, type("P", (), {"radius": RADII}))
    size = (400, 300)
    camera = [(0.5, 1.0, 12.0), (0.5, 1.0, 0.0), (0.0, 1.0, 0.0)]
    plotter = visual.scene_plotter(ds, 0, colour=None, window_size=size, camera=camera,
                                   particle_colour="black", particle_opacity=1.0)
    image = plotter.screenshot(return_img=True)
    cam = plotter.camera
    m = cam.GetCompositeProjectionTransformMatrix(size[0] / size[1], -1, 1)
    matrix = np.array([[m.GetElement(r, c) for c in range(4)] for r in range(4)])
    plotter.close()

    def pixel(points):
        h = np.c_[points, np.ones(len(points))] @ matrix.T
        ndc = h[:, :2] / h[:, 3:]
        return np.c_[(ndc[:, 0] + 1) / 2 * size[0], (1 - ndc[:, 1]) / 2 * size[1]]

    blobs, count = ndimage.label(image.mean(axis=-1) < 128)
    areas = ndimage.sum(np.ones_like(blobs), blobs, range(1, count + 1))
    spheres = [k + 1 for k in np.flatnonzero(areas > 300)]  # not the caption's letters
    assert len(spheres) == 3
    found = np.array(ndimage.center_of_mass(np.ones_like(blobs), blobs, spheres))[:, ::-1]
    expected = pixel(CENTRES) - 0.5  # pixel k covers [k, k + 1)
    for centre, area in zip(expected, areas[np.array(spheres) - 1]):
        k = np.argmin(np.linalg.norm(found - centre, axis=1))
        assert np.linalg.norm(found[k] - centre) < 1.5
    # true radii: the disc of each sphere has the projected radius (the silhouette
    # of a sphere seen in perspective is a hair larger than its equator)
    right = np.array([1.0, 0.0, 0.0])
    radius_px = np.linalg.norm(pixel(CENTRES + RADII[:, None] * right) - pixel(CENTRES), axis=1)
    order = [np.argmin(np.linalg.norm(found - c, axis=1)) for c in expected]
    disc = np.sqrt(areas[np.array(spheres)[order] - 1] / np.pi)
    np.testing.assert_allclose(disc, radius_px, rtol=0.05)


def test_vtk_time_series_reopens_with_the_recorded_values(tmp_path):
    ds, _ = recorded()
    ds.to_netcdf(tmp_path / "run.nc")
    paths = visual.export_vtk(tmp_path / "run.nc", tmp_path / "vtk", name="run")
    for kind, cells in (("particles", 0), ("bonds", 3)):
        reader = pv.get_reader(paths[kind])
        np.testing.assert_allclose(reader.time_values, ds.time.values)
        for k, t in enumerate(ds.time.values):
            reader.set_active_time_value(t)
            mesh = reader.read()[0]
            assert mesh.n_points == 4 and mesh.n_lines == cells
            np.testing.assert_allclose(mesh.points, ds.position.values[k])
            if kind == "particles":
                np.testing.assert_allclose(mesh.point_data["radius"], ds.radius.values)
                np.testing.assert_allclose(mesh.point_data["velocity"], ds.velocity.values[k])
            else:
                np.testing.assert_array_equal(mesh.lines.reshape(-1, 3)[:, 1:],
                                              np.c_[ds.i.values, ds.j.values])
                np.testing.assert_allclose(mesh.cell_data["force_normal"],
                                           ds.force_normal.values[k])
                np.testing.assert_array_equal(mesh.cell_data["intact"], ds.intact.values[k])
                assert {"strain", "normal_stress", "sigma", "tau"} <= set(mesh.cell_data)


def test_bond_mesh_stresses_match_the_analysis_helpers():
    from viscobond.studies import analysis

    ds, bonds = recorded()
    mesh = visual.bond_mesh(ds, 1)  # the constants from the Dataset
    stress = analysis.bond_stress(ds, bonds)
    np.testing.assert_allclose(mesh.cell_data["normal_stress"], stress.normal.values[1])
    np.testing.assert_allclose(mesh.cell_data["sigma"], stress.sigma.values[1])
    assert mesh.cell_data["normal_stress"][2] == 0.0  # bond 2 broke at t = 1
    np.testing.assert_allclose(mesh.cell_data["strain"],
                               analysis.bond_strain(ds, bonds).values[1])


def test_render_cli_writes_frames_and_a_gif(tmp_path, capsys):
    import imageio.v3 as iio

    ds, _ = recorded()
    ds.to_netcdf(tmp_path / "run.nc")
    assert main(["render", str(tmp_path / "run.nc"), "--time", "all", "--out",
                 str(tmp_path / "out"), "--colour", "sigma", "--movie", "run.gif",
                 "--size", "320", "240"]) == 0
    printed = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in printed] == [
        "run_0000.png", "run_0001.png", "run_0002.png", "run.gif"]
    frames = iio.imread(tmp_path / "out" / "run.gif")
    assert frames.shape[0] == 3
    image = iio.imread(tmp_path / "out" / "run_0001.png")
    assert image.shape[:2] == (240, 320)
    assert (image[..., :3] < 250).any(axis=-1).mean() > 0.02  # something drawn


def test_missing_geometry_is_named():
    ds = xr.Dataset({"position": (("time", "particle", "xyz"), CENTRES[None])},
                    coords={"time": [0.0]})
    with pytest.raises(KeyError, match="particles.radius"):
        visual.geometry(ds)
    ds = recorded()[0].drop_vars(["length_init", "distance_init"])
    with pytest.raises(KeyError, match="cannot colour by 'strain'"):
        visual.render(ds, colour="strain")


def test_render_writes_an_mp4_of_every_frame(tmp_path):
    """H.264 wants frames of whole 16-pixel blocks: an odd size is padded
    with white, not stretched, and the picture survives the lossy codec."""
    import imageio.v3 as iio

    ds, _ = recorded()
    paths = visual.render(ds, tmp_path, times="all", name="run", colour="sigma",
                          movie="run.mp4", window_size=(321, 241), fps=5)
    assert paths[-1].endswith("run.mp4")
    frames = iio.imread(paths[-1])
    assert frames.shape == (3, 256, 336, 3)
    for k, png in enumerate(paths[:-1]):
        image = iio.imread(png)[..., :3].astype(float)
        assert image.shape[:2] == (241, 321)
        assert np.abs(frames[k, :241, :321] - image).mean() < 4.0
    assert frames[:, 244:, :].min() >= 250 and frames[:, :, 324:].min() >= 250
    with pytest.raises(ValueError, match=r"\.gif or an \.mp4"):
        visual.animate(paths[:1], tmp_path / "run.avi")


def test_auto_colour_is_the_first_the_run_allows():
    ds, bonds = recorded()
    cases = [(ds, "normal stress [Pa]"),
             (ds.drop_vars("moment_normal"), "axial strain [1]"),
             (ds.drop_vars(["moment_normal", "length_init"]), "")]
    for data, title in cases:
        plotter = visual.scene_plotter(data, 1, window_size=(160, 120))
        assert list(plotter.scalar_bars.keys()) == [title]  # "" is the intact/broken bar
        plotter.close()


def test_select_one_run_of_a_stacked_file(tmp_path, capsys):
    """A file with runs stacked along a dimension (compare_laws.nc's law):
    --select picks one by its label; without it the choices are named; a
    dimension of length one (a sweep's case file) needs no choice."""
    ds, _ = recorded()
    moved = ds.assign(position=ds.position + np.array([0.0, 10.0, 0.0]))
    stacked = xr.concat([ds, moved], dim="law", data_vars="different", compat="equals")
    stacked = stacked.assign_coords(law=["Elastic", "Maxwell-exponential"])
    assert stacked.position.dims == ("law", "time", "particle", "xyz")
    assert stacked.radius.dims == ("particle",)
    stacked.to_netcdf(tmp_path / "laws.nc")
    with xr.open_dataset(tmp_path / "laws.nc") as disk:
        picked = visual.select_run(disk.load(), {"law": "Maxwell-exponential"})
    np.testing.assert_array_equal(picked.position.values, moved.position.values)
    with pytest.raises(SystemExit, match=r"2 runs along 'law' \(Elastic, Maxwell-exponential\)"):
        main(["render", str(tmp_path / "laws.nc"), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="no such dimension"):
        main(["render", str(tmp_path / "laws.nc"), "--select", "case=0"])
    capsys.readouterr()
    assert main(["render", str(tmp_path / "laws.nc"), "--select", "law=Maxwell-exponential",
                 "--out", str(tmp_path / "out"), "--size", "160", "120"]) == 0
    assert capsys.readouterr().out.split()[-1].endswith("laws_law-Maxwell-exponential_0002.png")
    single = visual.select_run(ds.expand_dims(case=["3f2a"]))
    assert single.position.dims == ("time", "particle", "xyz")


def crushed(times=(0.0, 1.0, 2.0), moving=True):
    """``recorded()`` between two walls, as the compression study writes it:
    a floor at z = -1 (normal +z) and a lid at z = 1 coming down at 0.25 m/s
    (normal -z), their points recorded (``wall_point``), their normals added
    by with_geometry."""
    ds, bonds = recorded(times)
    t = np.asarray(times)[:, None]
    point = np.stack([np.broadcast_to([1.0, 1.0, -1.0], (len(times), 3)),
                      np.c_[np.ones_like(t), np.ones_like(t), 1.0 - 0.25 * t]], axis=1)
    if moving:
        ds["wall_point"] = (("time", "wall", "xyz"), point)
    walls = type("W", (), {"point": point[0], "normal": np.array([[0, 0, 1.0], [0, 0, -1.0]]),
                           "velocity": np.array([[0, 0, 0], [0, 0, -0.25 * moving]])})
    return visual.with_geometry(ds, type("P", (), {"radius": ds.radius.values}), walls=walls), \
        bonds


def wall_pixels(image):
    """Where the picture shows the walls: the translucent tan over white or
    over the grey spheres (the spheres and the background are grey, R = B)."""
    rgb = image[..., :3].astype(int)
    return (rgb[..., 0] - rgb[..., 2]) > 25


def test_walls_are_patches_of_their_planes_where_the_run_recorded_them():
    ds, _ = crushed()
    box = visual._bounds(ds.position.values.reshape(-1, 3), np.tile(ds.radius.values, 3))
    for k in range(3):
        quads = visual.wall_mesh(ds, k, bounds=box)
        assert quads.n_cells == 2
        corners = quads.points.reshape(2, 4, 3)
        np.testing.assert_allclose(corners[0, :, 2], -1.0)
        np.testing.assert_allclose(corners[1, :, 2], 1.0 - 0.25 * ds.time.values[k])
        for w in range(2):  # the patch covers the particles' box seen along z, and more
            assert corners[w, :, 0].min() < box[0] and corners[w, :, 0].max() > box[1]
            assert corners[w, :, 1].min() < box[2] and corners[w, :, 1].max() > box[3]
        np.testing.assert_array_equal(quads.cell_data["normal"], ds.wall_normal.values)
        slabs = visual.scene_meshes(ds, k, bounds=box)["walls"]
        lid = slabs.extract_cells(np.flatnonzero(slabs.cell_data["wall"] == 1))
        floor = slabs.extract_cells(np.flatnonzero(slabs.cell_data["wall"] == 0))
        # thickened behind the plane, into the solid
        assert floor.bounds[5] == pytest.approx(-1.0) and floor.bounds[4] < -1.0
        assert lid.bounds[4] == pytest.approx(1.0 - 0.25 * ds.time.values[k])
        assert lid.bounds[5] > lid.bounds[4]
    # static walls need no recorded points; moving ones do
    static, _ = crushed(moving=False)
    assert static.wall_point.dims == ("wall", "xyz")
    np.testing.assert_allclose(visual.wall_mesh(static, 2).points[4:, 2], 1.0)
    ds, _ = recorded()
    lid = type("W", (), {"point": [[0, 0, 1.0]], "normal": [[0, 0, -1.0]],
                         "velocity": [[0, 0, -1.0]]})
    with pytest.raises(ValueError, match="walls.point"):
        visual.with_geometry(ds, type("P", (), {"radius": ds.radius.values}), walls=lid)
    with pytest.raises(KeyError, match="walls.point"):
        visual.geometry(ds, walls=lid)


def test_rendered_walls_show_above_and_below_the_particles(tmp_path):
    """The default view of a run with walls looks along their planes: the
    floor shows below the particles, the lid above them, lower at the end."""
    import imageio.v3 as iio

    ds, _ = crushed()
    paths = visual.render(ds, tmp_path, times="all", colour=None, window_size=(320, 240))
    image = iio.imread(paths[0])[30:, :, :3].astype(int)  # below the caption
    walls = wall_pixels(image)
    spheres = (image.max(axis=-1) < 215) & (np.ptp(image, axis=-1) < 12)
    rows = np.flatnonzero(spheres.sum(axis=1) > 20)
    assert rows.size > 20
    assert walls[:rows.min()].sum() > 200 and walls[rows.max() + 1:].sum() > 200
    assert not walls[rows.min() + 10:rows.max() - 10].any()  # none across the particles

    def lid_bottom(png):
        upper = wall_pixels(iio.imread(png)[:120])
        return np.flatnonzero(upper.any(axis=1)).max()

    assert lid_bottom(paths[-1]) > lid_bottom(paths[0]) + 3  # the lid came down
    plain = visual.render(ds.drop_vars(["wall_point", "wall_normal"]), tmp_path / "plain",
                          times=[0.0], colour=None, window_size=(320, 240))
    assert not wall_pixels(iio.imread(plain[0])).any()


def test_views_look_from_where_they_say_and_give_different_pictures():
    ds, _ = crushed()
    images, cameras = {}, {}
    for view, azimuth, elevation in (("side", None, None), ("top", None, None),
                                     ("iso", None, None), ("side", 90.0, None),
                                     ("auto", None, None), ("side", None, 45.0)):
        plotter = visual.scene_plotter(ds, 0, window_size=(200, 150), view=view,
                                       azimuth=azimuth, elevation=elevation)
        key = (view, azimuth, elevation)
        images[key] = plotter.screenshot(return_img=True).astype(float)
        position, focal, up = (np.array(v) for v in plotter.camera_position)
        cameras[key] = ((position - focal) / np.linalg.norm(position - focal), up)
        plotter.close()
    side, top = cameras[("side", None, None)], cameras[("top", None, None)]
    np.testing.assert_allclose(side[0], [0, -1, 0], atol=1e-12)  # along the walls' planes
    np.testing.assert_allclose(side[1], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(top[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(cameras[("side", 90.0, None)][0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(cameras[("side", None, 45.0)][0], [0, -0.5**0.5, 0.5**0.5],
                               atol=1e-12)
    iso = cameras[("iso", None, None)][0]
    assert iso[0] > 0 and iso[1] < 0 and iso[2] > 0
    np.testing.assert_allclose(cameras[("auto", None, None)][0], side[0])  # auto: side
    keys = [k for k in images if k[0] != "auto"]
    for a in range(len(keys)):
        for b in range(a + 1, len(keys)):
            assert np.abs(images[keys[a]] - images[keys[b]]).mean() > 2.0, (keys[a], keys[b])
    # without walls auto keeps looking along the thinnest axis (z here)
    plain, _ = recorded()
    plotter = visual.scene_plotter(plain, 0, window_size=(200, 150))
    position, focal, _ = (np.array(v) for v in plotter.camera_position)
    plotter.close()
    np.testing.assert_allclose((position - focal) / np.linalg.norm(position - focal), [0, 0, 1])
    with pytest.raises(ValueError, match="view must be"):
        visual.scene_plotter(ds, 0, view="front")


def test_broken_bonds_are_drawn_thin_and_apart_from_the_intact_ones():
    """Bond 2 breaks at t = 1: at t = 2 the coloured tubes are bonds 0 and
    1, bond 2 is a thin tube of its own (grey), or gone with broken="hide"."""
    ds, bonds = recorded()
    for colour in ("sigma", "strain", "intact"):
        meshes = visual.scene_meshes(ds, 2, colour=colour)
        assert set(np.unique(meshes["bonds"].cell_data["bond"])) == {0, 1}
        assert set(np.unique(meshes["broken"].cell_data["bond"])) == {2}
        thick = np.ptp(np.array(meshes["bonds"].extract_cells(
            np.flatnonzero(meshes["bonds"].cell_data["bond"] == 1)).points)[:, 2])
        thin = np.ptp(np.array(meshes["broken"].points)[:, 2])
        assert thin == pytest.approx(2 * visual.BROKEN_RADIUS * bonds.radius[2], rel=0.02)
        assert thick == pytest.approx(2 * bonds.radius[1], rel=0.02)
        early = visual.scene_meshes(ds, 0, colour=colour)  # before: all intact, one mesh
        assert "broken" not in early and set(np.unique(early["bonds"].cell_data["bond"])) \
            == {0, 1, 2}
    assert "broken" not in visual.scene_meshes(ds, 2, colour="sigma", broken="hide")
    assert set(visual.scene_meshes(ds, 2, colour=None)) == {"spheres"}
    # in the picture: looking down z, the broken bond's middle is grey (R = G = B),
    # the intact bond's middle is coloured (viridis)
    camera = [(2.5, 1.0, 12.0), (2.5, 1.0, 0.0), (0.0, 1.0, 0.0)]
    size = (400, 300)
    plotter = visual.scene_plotter(ds, 2, colour="sigma", window_size=size, camera=camera,
                                   particle_opacity=0.0)
    image = plotter.screenshot(return_img=True).astype(int)
    m = plotter.camera.GetCompositeProjectionTransformMatrix(size[0] / size[1], -1, 1)
    matrix = np.array([[m.GetElement(r, c) for c in range(4)] for r in range(4)])
    plotter.close()
    x = ds.position.values[2]
    for bond, grey in ((2, True), (1, False)):
        middle = 0.5 * (x[bonds.i[bond]] + x[bonds.j[bond]])
        h = matrix @ np.r_[middle, 1.0]
        col = int((h[0] / h[3] + 1) / 2 * size[0])
        row = int((1 - h[1] / h[3]) / 2 * size[1])
        pixel = image[row, col, :3]
        assert pixel.max() < 235, (bond, pixel)  # something drawn there
        assert (np.ptp(pixel) < 12) == grey, (bond, pixel)


def test_vtk_walls_and_intact_cells(tmp_path):
    ds, _ = crushed()
    paths = visual.export_vtk(ds, tmp_path / "vtk", name="crush")
    reader = pv.get_reader(paths["walls"])
    np.testing.assert_allclose(reader.time_values, ds.time.values)
    for k, t in enumerate(ds.time.values):
        reader.set_active_time_value(t)
        walls = reader.read()[0]
        assert walls.n_cells == 2
        np.testing.assert_allclose(walls.points.reshape(2, 4, 3)[:, :, 2],
                                   ds.wall_point.values[k, :, 2:].repeat(4, axis=1))
        np.testing.assert_allclose(walls.cell_data["normal"], ds.wall_normal.values)
        np.testing.assert_allclose(walls.cell_data["point"], ds.wall_point.values[k])
    # a run that recorded no breakage: every bond intact, said so
    plain = ds.drop_vars(["intact", "broken_time", "wall_point", "wall_normal"])
    paths = visual.export_vtk(plain, tmp_path / "plain", name="plain")
    assert paths["walls"] is None
    reader = pv.get_reader(paths["bonds"])
    reader.set_active_time_value(reader.time_values[-1])
    np.testing.assert_array_equal(reader.read()[0].cell_data["intact"], [1, 1, 1])


def test_render_cli_views_and_files_it_cannot_read(tmp_path, capsys):
    import imageio.v3 as iio

    ds, _ = crushed()
    ds.to_netcdf(tmp_path / "crush.nc")
    common = ["--out", str(tmp_path / "out"), "--size", "160", "120", "--time", "0"]
    assert main(["render", str(tmp_path / "crush.nc"), *common, "--vtk"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed[-1].endswith("crush_walls.pvd")
    side = iio.imread(printed[0])
    assert main(["render", str(tmp_path / "crush.nc"), *common, "--view", "top",
                 "--azimuth", "30", "--elevation", "60", "--broken", "hide"]) == 0
    top = iio.imread(capsys.readouterr().out.split()[0])
    assert np.abs(side.astype(float) - top).mean() > 2.0
    (tmp_path / "notes.txt").write_text("not a NetCDF file\n")
    with pytest.raises(SystemExit, match=r"notes\.txt is not a NetCDF file"):
        main(["render", str(tmp_path / "notes.txt")])
    with pytest.raises(SystemExit, match=r"missing\.nc: no such file"):
        main(["render", str(tmp_path / "missing.nc")])
    with pytest.raises(SystemExit):
        main(["render", str(tmp_path / "crush.nc"), "--view", "front"])
    assert "argument --view: invalid choice: 'front'" in capsys.readouterr().err
