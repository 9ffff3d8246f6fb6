"""Pictures and ParaView files of recorded runs: off-screen pyvista scenes
(spheres of their true radii, bonds as tubes coloured by a quantity, broken
bonds thin and grey, walls as translucent slabs), numbered PNGs and an
animated GIF or MP4 of a time series, and a VTK time series (``.vtp`` files
and ``.pvd`` collections) for ParaView.

Everything reads the ``xarray.Dataset`` a :class:`systems.Recorder` returned
(or its NetCDF file): the ``position`` of every sample, and whatever else was
recorded. The constants (the particle ``radius``, the bond ends ``i``, ``j``
and the bond ``radius``, the wall normals) come from the tables the scene was
built from, passed as ``particles``, ``bonds`` and ``walls``, or from the
Dataset itself: :func:`with_geometry` (:func:`studies.analysis.with_geometry`,
also importable from here) adds them once, as ``radius`` (particle,), ``i``,
``j`` and ``bond_radius`` (bond,), ``wall_normal`` (wall, xyz), so that a
NetCDF file written from it renders on its own (``viscobond render RUN.nc``);
the studies write their files so. Recorded columns of those names (timed or
not) serve as well. A file that stacks several runs along a dimension of
``position`` besides (time, particle, xyz), such as ``compare_laws.nc``
(``law``) or a sweep's ``sweep.nc`` (``case``), renders one of them, chosen
with ``select`` (``--select law=Maxwell-exponential``).

Triangle meshes (:class:`components.meshes.Meshes`) are drawn from the
Dataset's ``triangle_vertices``, (triangle, corner, xyz) [m] for a mesh that
does not move or (time, triangle, corner, xyz) at every sample (the drum
study writes them so), as translucent surfaces with their sharp edges.

Walls are drawn where the run recorded them, sample by sample: the
``wall_point`` (time, wall, xyz) of ``Recorder(..., "walls.point")``; walls
that do not move may give their ``wall_point`` once, (wall, xyz), as
:func:`with_geometry` writes it. Each wall, an infinite half-space, is drawn
as a finite patch of its plane sized to the particles' bounding box (of the
whole rendered series) plus a margin, with a thin slab behind it on the solid
side.

The camera: ``view="side"`` looks horizontally (z up) along a wall's plane,
perpendicular to the first wall's normal (along +y when that normal is
vertical or there are no walls), so that an impact on a floor or a crushing
between two plates shows; ``"top"`` looks down -z; ``"iso"`` from above at an
angle; ``azimuth`` and ``elevation`` [degrees] turn the camera from the
view's own (about z from the side view's direction, and up from the
horizontal). The default, ``"auto"``, is ``"side"`` for a run with walls and
else looks along the axis over which the scene is thinnest.

Off-screen rendering needs no display: the VTK wheels (>= 9.4) pick an EGL or
OSMesa render window at run time when there is no X server; where no
``DISPLAY`` is set this module asks for EGL directly (Mesa's ``libEGL``, the
Debian package ``libegl1``/``libegl-mesa0``), unless ``VTK_DEFAULT_OPENGL_WINDOW``
already names a window class (``vtkOSMesaRenderWindow`` for OSMesa).
"""

from __future__ import annotations

import errno
import os
from types import SimpleNamespace

import numpy as np
import xarray as xr

from viscobond.studies import analysis
from viscobond.studies.analysis import with_geometry  # noqa: F401  (documented as visual.with_geometry)

if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    # without it VTK first tries X, warns "bad X server connection", then falls back
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import pyvista as pv  # noqa: E402

#: Bond quantities :func:`scene_plotter` colours by: name -> (label, units).
#: Any other recorded bond variable (its magnitude for vectors) works too.
QUANTITIES = {"normal_stress": ("normal stress", "Pa"), "sigma": ("sigma", "Pa"),
              "tau": ("tau", "Pa"), "strain": ("axial strain", "1"),
              "intact": ("", "")}
#: What ``colour="auto"`` colours the bonds by: the first of these the run
#: allows (the stresses need the four bond force and moment variables, the
#: strain ``distance_init`` and ``length_init``).
AUTO_COLOURS = ("normal_stress", "strain", "intact", "bond_radius")
#: The named views: (azimuth, elevation) [degrees] of the camera (see the module).
VIEWS = {"side": (0.0, 0.0), "top": (0.0, 90.0), "iso": (45.0, 30.0)}
#: How the walls and the broken bonds look.
WALL_COLOUR, WALL_EDGE_COLOUR, WALL_OPACITY = "#c08040", "#7a4a1c", 0.35
#: The opacity of a wall between the camera and the scene (seen from its solid side).
WALL_VEILED_OPACITY = 0.06
#: How the triangle meshes look: their fill, and the edges sharper than
#: MESH_EDGE_ANGLE degrees drawn as lines.
MESH_COLOUR, MESH_EDGE_COLOUR, MESH_OPACITY, MESH_EDGE_ANGLE = "#5080c0", "#2a4a7a", 0.12, 30.0
BROKEN_COLOUR, BROKEN_OPACITY = "grey", 0.6
#: A broken bond's tube, as a share of its radius (``broken="thin"``).
BROKEN_RADIUS = 0.2
#: The wall patch reaches this share of the particles' box size beyond it;
#: the slab behind the plane is this share of it thick.
WALL_MARGIN, WALL_THICKNESS = 0.15, 0.04
_PARTICLE_VARIABLES = ("velocity", "angular_velocity")
_VIEW_ANGLE = 30.0  # degrees, VTK's default


def geometry(ds, particles=None, bonds=None, walls=None):
    """The constants a picture needs, from the tables or the Dataset.

    Returns
    -------
    types.SimpleNamespace
        ``radius`` (particle,) [m]; ``i``, ``j`` (bond,) int and
        ``bond_radius`` (bond,) [m], empty where the run has no bonds (or
        they were recorded nowhere); ``wall_point`` and ``wall_normal``
        (time, wall, xyz) [m] and [1] at every sample, no walls where the
        run has none or the Dataset lacks the points or the normals;
        ``triangles`` (time, triangle, corner, xyz) [m], the meshes' triangles
        at every sample (none without ``triangle_vertices``).
    """
    radius = (particles.radius if particles is not None
              else _static(ds, ("radius", "particle_radius"), "particle"))
    if radius is None:
        raise KeyError("studies.visual: no particle radius; pass the Particles table, "
                       "record 'particles.radius' or add it with with_geometry(ds, particles)")
    radius = np.asarray(radius, dtype=np.float64)
    if bonds is not None:
        i, j, rb = bonds.i, bonds.j, bonds.radius
    else:
        i, j = _static(ds, ("i",), "bond"), _static(ds, ("j",), "bond")
        rb = _static(ds, ("bond_radius", "radius"), "bond")
    if i is None or j is None:
        i = j = np.zeros(0, dtype=np.int64)
    i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    if rb is None:  # unknown bond radius: a fixed share of the smaller sphere
        rb = 0.3 * np.minimum(radius[i], radius[j])
    point, normal = _wall_geometry(ds, walls)
    return SimpleNamespace(radius=radius, i=i, j=j, bond_radius=np.asarray(rb, np.float64),
                           wall_point=point, wall_normal=normal,
                           triangles=_triangle_geometry(ds))


def _triangle_geometry(ds):
    """``triangle_vertices`` of ``ds`` as (time, triangle, corner, xyz)."""
    nt = ds.sizes["time"]
    if "triangle_vertices" not in ds:
        return np.zeros((nt, 0, 3, 3))
    var = ds["triangle_vertices"]
    values = np.asarray(var.values, np.float64)
    # (corner, xyz) by any names: a Recorder of "triangles.vertices" writes (xyz, xyz_)
    if var.shape[-2:] != (3, 3) or var.dims[:-2] not in (("triangle",), ("time", "triangle")):
        raise ValueError(f"studies.visual: triangle_vertices must be (triangle, corner, xyz) "
                         f"or (time, triangle, corner, xyz), got {var.dims} {var.shape}")
    if var.dims[0] == "triangle":
        return np.broadcast_to(values, (nt, *values.shape))
    return values


def triangle_mesh(ds, index, geom=None):
    """The triangle meshes at sample ``index`` (``pyvista.PolyData``, one
    triangle per cell, cell data ``triangle``: its row); empty where the
    Dataset has no ``triangle_vertices``."""
    geom = geometry(ds) if geom is None else geom
    corners = geom.triangles[index % ds.sizes["time"]]
    return _polygons(corners, "triangle")


def _polygons(corners, name):
    """PolyData of the polygons ``corners`` (polygon, corner, xyz), cell data
    ``name``: each polygon's row (empty PolyData for none)."""
    n, k = corners.shape[:2]
    if not n:
        return pv.PolyData()
    faces = np.column_stack([np.full(n, k), np.arange(k * n).reshape(n, k)]).ravel()
    mesh = pv.PolyData(corners.reshape(-1, 3), faces=faces)
    mesh.cell_data[name] = np.arange(n)
    return mesh


def particle_mesh(ds, index, geom=None):
    """The particles of sample ``index`` as points (``pyvista.PolyData`` with
    one vertex cell each), point data ``radius`` [m] and every recorded
    particle variable of that sample (``velocity``, ``angular_velocity``,
    ``speed`` [m s-1], ...)."""
    geom = geometry(ds) if geom is None else geom
    sample = ds.isel(time=index)
    mesh = pv.PolyData(np.asarray(sample.position.values, dtype=np.float64))
    mesh.point_data["radius"] = geom.radius
    for name, var in sample.data_vars.items():
        if var.dims and var.dims[0] == "particle" and name not in ("position", "radius"):
            mesh.point_data[name] = _vtk_array(var.values)
    if "velocity" in sample:
        mesh.point_data["speed"] = np.linalg.norm(sample.velocity.values, axis=-1)
    return mesh


def bond_mesh(ds, index, geom=None, bonds=None):
    """The bonds of sample ``index`` as lines between the particle centres
    (``pyvista.PolyData``), cell data every recorded bond variable of that
    sample (``force_normal`` [N], ...), ``intact`` (1 intact, 0 broken: as
    recorded, else from ``broken_time``, else all intact), ``bond_radius``
    [m], and where the Dataset allows it ``strain`` [1] and the stresses
    ``normal_stress``, ``sigma``, ``tau`` [Pa] of :mod:`studies.analysis`."""
    geom = geometry(ds, bonds=bonds) if geom is None else geom
    sample = ds.isel(time=[index])
    points = np.asarray(sample.position.values[0], dtype=np.float64)
    nb = geom.i.size
    lines = np.column_stack([np.full(nb, 2), geom.i, geom.j]).ravel()
    mesh = pv.PolyData(points, lines=lines if nb else None)
    mesh.cell_data["bond_radius"] = geom.bond_radius
    for name, var in sample.data_vars.items():
        dims = var.dims[1:] if var.dims[:1] == ("time",) else var.dims
        if dims[:1] == ("bond",) and name not in ("i", "j", "bond_radius", "radius"):
            mesh.cell_data[name] = _vtk_array(var.values[0] if var.dims[0] == "time"
                                              else var.values)
    if "intact" in mesh.cell_data:
        mesh.cell_data["intact"] = np.asarray(mesh.cell_data["intact"]).astype(np.uint8)
    elif "broken_time" in ds or hasattr(bonds, "broken_time"):
        mesh.cell_data["intact"] = analysis.intact(sample, bonds)[0].astype(np.uint8)
    else:
        mesh.cell_data["intact"] = np.ones(nb, dtype=np.uint8)
    table = _bond_table(ds, geom, bonds)
    if "position" in ds and hasattr(table, "length_init") and hasattr(table, "distance_init"):
        mesh.cell_data["strain"] = analysis.bond_strain(sample, table).values[0]
    if "position" in ds and all(name in ds for name in analysis._STATE):
        stress = analysis.bond_stress(sample, table)
        mesh.cell_data["normal_stress"] = stress.normal.values[0]
        mesh.cell_data["sigma"] = stress.sigma.values[0]
        mesh.cell_data["tau"] = stress.tau.values[0]
    return mesh


def wall_mesh(ds, index, geom=None, bounds=None, walls=None):
    """The walls at sample ``index`` as patches of their planes
    (``pyvista.PolyData``, one quad per wall) covering the box ``bounds``
    (6 floats; default: the particles of this sample) seen along the wall's
    normal, with a margin of :data:`WALL_MARGIN` of the box size; cell data
    ``wall`` (its row), ``normal`` and every other recorded wall variable of
    that sample without its ``wall_`` prefix (``force`` [N], ...). Empty
    where the run has no walls (see :func:`geometry`)."""
    geom = geometry(ds, walls=walls) if geom is None else geom
    index = index % ds.sizes["time"]
    box = _bounds(ds.position.values[index], geom.radius) if bounds is None else bounds
    normal = geom.wall_normal[index]
    corners = _wall_corners(geom.wall_point[index], normal, box)
    mesh = _polygons(corners, "wall")
    if not corners.shape[0]:
        return mesh
    mesh.cell_data["normal"] = normal
    for name, var in ds.data_vars.items():
        dims = var.dims[1:] if var.dims[:1] == ("time",) else var.dims
        if dims[:1] == ("wall",) and name not in ("wall_normal",):
            values = var.values[index] if var.dims[0] == "time" else var.values
            mesh.cell_data[name.removeprefix("wall_")] = _vtk_array(values)
    return mesh


def export_vtk(ds, folder, name="run", particles=None, bonds=None, select=None, walls=None):
    """Write the run as a VTK time series for ParaView: per sample
    ``NAME_particles_KKKK.vtp`` (see :func:`particle_mesh`),
    ``NAME_bonds_KKKK.vtp`` (see :func:`bond_mesh`: cell data ``intact`` 1/0
    tells the broken bonds), ``NAME_walls_KKKK.vtp`` (see
    :func:`wall_mesh`: the walls where they were, patches sized to the
    particles of all samples) and ``NAME_meshes_KKKK.vtp`` (see
    :func:`triangle_mesh`), collected by ``NAME_particles.pvd``,
    ``NAME_bonds.pvd``, ``NAME_walls.pvd`` and ``NAME_meshes.pvd`` on the
    sample times [s].

    Parameters
    ----------
    ds : xarray.Dataset or str or PathLike
        The recorded run, or its NetCDF file.
    folder : str or PathLike
        Output folder (created).
    select : dict, optional
        The run to export from a file of several (see :func:`select_run`).

    Returns
    -------
    dict
        ``particles``, ``bonds``, ``walls`` and ``meshes``: the paths of the
        ``.pvd`` files (``bonds``, ``walls``, ``meshes`` None for a run
        without them).
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds, walls)
    os.makedirs(folder, exist_ok=True)
    box = _bounds(ds.position.values.reshape(-1, 3), np.tile(geom.radius, ds.sizes["time"]))
    kinds = {"particles": lambda k: particle_mesh(ds, k, geom)}
    if geom.i.size:
        kinds["bonds"] = lambda k: bond_mesh(ds, k, geom, bonds)
    if geom.wall_point.shape[1]:
        kinds["walls"] = lambda k: wall_mesh(ds, k, geom, box)
    if geom.triangles.shape[1]:
        kinds["meshes"] = lambda k: triangle_mesh(ds, k, geom)
    written = {"particles": None, "bonds": None, "walls": None, "meshes": None}
    for kind, mesh_of in kinds.items():
        entries = []
        for k, t in enumerate(np.asarray(ds.time.values, dtype=np.float64)):
            file = f"{name}_{kind}_{k:04d}.vtp"
            mesh_of(k).save(os.path.join(folder, file))
            entries.append(f'    <DataSet timestep="{float(t)!r}" part="0" file="{file}"/>')
        path = os.path.join(folder, f"{name}_{kind}.pvd")
        with open(path, "w") as f:
            f.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                    "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
        written[kind] = path
    return written


def scene_meshes(ds, index=-1, colour="auto", particles=None, bonds=None, walls=None,
                 bounds=None, clim=None, broken="thin", select=None):
    """The pyvista meshes a picture of sample ``index`` is drawn from (what
    :func:`scene_plotter` shows), by name, each only where the scene has it:

    ``spheres``
        the particles as spheres of their radii;
    ``bonds``
        the intact bonds as tubes of their radii, cell data ``colour`` (the
        quantity ``colour``, see :func:`scene_plotter`), and with
        ``colour="intact"`` the broken ones too unless ``broken="hide"``;
    ``broken``
        the broken bonds as thin tubes (:data:`BROKEN_RADIUS` of their
        radius): drawn grey, or red with ``colour="intact"``; none with
        ``broken="hide"`` (or ``colour=None``, which draws no bonds);
    ``walls``
        one slab per wall, its face the patch of :func:`wall_mesh` (sized
        to ``bounds``, default the particles of this sample) and
        :data:`WALL_THICKNESS` of the box size thick behind it, cell data
        ``wall``;
    ``meshes``
        the triangle meshes (:func:`triangle_mesh`).
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds, walls)
    index = index % ds.sizes["time"]
    colour = _colour(ds, index, geom, bonds, colour)
    return _scene(ds, index, geom, bonds, colour, bounds, clim, broken)[0]


def scene_plotter(ds, index=-1, colour="auto", particles=None, bonds=None,
                  window_size=(800, 600), camera=None, clim=None, bounds=None,
                  particle_colour="lightgrey", particle_opacity=0.35, plotter=None,
                  select=None, walls=None, view="auto", azimuth=None, elevation=None,
                  broken="thin"):
    """An off-screen ``pyvista.Plotter`` showing sample ``index`` (the
    meshes of :func:`scene_meshes`): the particles as spheres of their radii
    (translucent, so that the bonds inside touching spheres show), the
    intact bonds as tubes of their radii coloured by ``colour`` (a key of
    :data:`QUANTITIES` or a recorded bond variable; ``"auto"``: the first of
    :data:`AUTO_COLOURS` the run allows; None for no bonds) with a scalar bar
    in its units, the broken ones as thin grey tubes (``broken="hide"``:
    not drawn); ``"intact"`` colours intact bonds blue and broken ones red.
    The walls are translucent slabs (see :func:`scene_meshes`). A caption
    gives the time and the number of intact and broken bonds.

    Parameters
    ----------
    camera : pyvista camera position, optional
        ``[(position), (focal point), (view up)]``; default: the camera of
        ``view``, ``azimuth`` and ``elevation`` (see the module), framing
        ``bounds`` and the walls.
    view : "auto", "side", "top" or "iso"
    azimuth, elevation : float, optional
        Degrees: turn the camera of ``view`` about z, and up from the
        horizontal (``view="auto"`` then means ``"side"``).
    clim : (float, float), optional
        Colour range (default: the range of this sample, symmetric about 0
        for signed quantities).
    bounds : 6 floats, optional
        Box the walls are sized to and the default camera frames (default:
        the particles of this sample).
    plotter : pyvista.Plotter, optional
        Draw into this one (cleared first) instead of a new one.
    select : dict, optional
        The run to draw from a file of several (see :func:`select_run`).
    walls : components.Walls, optional
        The wall normals (and the points of walls that do not move) where
        the Dataset lacks them.
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds, walls)
    index = index % ds.sizes["time"]
    colour = _colour(ds, index, geom, bonds, colour)
    box = _bounds(ds.position.values[index], geom.radius) if bounds is None else bounds
    meshes, bar, caption = _scene(ds, index, geom, bonds, colour, box, clim, broken)
    if plotter is None:
        plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    else:  # keep the lights: Plotter.clear() would remove them
        plotter.clear_actors()
        plotter.scalar_bars.clear()
    plotter.set_background("white")
    if camera is None:
        camera = _camera(_frame(box, meshes.get("walls"), meshes.get("meshes")), geom, view,
                         azimuth, elevation, window_size, bar=bool(bar))
    # render=False: a window that has rendered once would render on every add
    if "walls" in meshes:
        slabs = meshes["walls"]
        # a wall between the camera and the particles (the camera in its solid)
        # would veil them: only its outline and a faint fill
        point, normal = geom.wall_point[index], geom.wall_normal[index]
        behind = np.einsum("wk,wk->w", np.asarray(camera[0]) - point, normal) < 0
        for veiled, opacity in ((False, WALL_OPACITY), (True, WALL_VEILED_OPACITY)):
            part = slabs.extract_cells(np.flatnonzero(behind[slabs.cell_data["wall"]] == veiled))
            if part.n_cells:
                plotter.add_mesh(part, color=WALL_COLOUR, opacity=opacity, render=False)
                plotter.add_mesh(part.extract_feature_edges(
                    boundary_edges=True, feature_edges=True, manifold_edges=False),
                    color=WALL_EDGE_COLOUR, line_width=1.5, render=False)
    if "meshes" in meshes:
        plotter.add_mesh(meshes["meshes"], color=MESH_COLOUR, opacity=MESH_OPACITY,
                         render=False)
        # corners merged: each triangle has its own three points
        plotter.add_mesh(meshes["meshes"].clean().extract_feature_edges(
            feature_angle=MESH_EDGE_ANGLE, boundary_edges=True, feature_edges=True,
            manifold_edges=False), color=MESH_EDGE_COLOUR, line_width=1.5, render=False)
    plotter.add_mesh(meshes["spheres"], color=particle_colour, opacity=particle_opacity,
                     smooth_shading=True, render=False)
    if "broken" in meshes:
        plotter.add_mesh(meshes["broken"], render=False, opacity=BROKEN_OPACITY,
                         color="tab:red" if colour == "intact" else BROKEN_COLOUR)
    if "bonds" in meshes:
        plotter.add_mesh(meshes["bonds"], scalars="colour", render=False, **bar)
    plotter.camera_position = camera
    plotter.camera.view_angle = _VIEW_ANGLE
    plotter.renderer.ResetCameraClippingRange()
    plotter.add_text(caption, position="upper_left", font_size=10, color="black",
                     render=False)
    plotter.render()  # a screenshot alone would return the window's previous image
    return plotter


def render(ds, out=".", times=None, name="scene", colour="auto", particles=None,
           bonds=None, movie=None, window_size=(800, 600), fps=10, select=None,
           walls=None, view="auto", azimuth=None, elevation=None, broken="thin"):
    """Render samples of a run to numbered PNGs (and a movie) off-screen.

    Parameters
    ----------
    ds : xarray.Dataset or str or PathLike
        The recorded run, or its NetCDF file.
    out : str or PathLike
        Output folder (created).
    times : None, "all", or sequence of float
        Which samples: the last (default), all, or the nearest to each time [s].
    colour : str or None
        What the intact bonds are coloured by (see :func:`scene_plotter`).
    movie : str, optional
        File name in ``out`` of an animation of the frames: ``.gif`` or
        ``.mp4`` (see :func:`animate`).
    select : dict, optional
        The run to render from a file of several (see :func:`select_run`).
    walls : components.Walls, optional
        See :func:`scene_plotter`.
    view, azimuth, elevation
        The camera (see the module): ``"auto"`` is ``"side"`` (horizontal,
        along the walls' planes) for a run with walls, else along the
        thinnest axis.
    broken : "thin" or "hide"
        Broken bonds as thin grey tubes, or not at all.

    Returns
    -------
    list of str
        The PNG paths (``NAME_KKKK.png``, K the sample index), then the movie's.

    The camera, the colour range and the framing are fixed over the series:
    the colour range from all rendered samples, the frame from all their
    particle positions and walls; the walls are sized to the particles of all
    rendered samples.
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds, walls)
    indices = _indices(ds, times)
    colour = _colour(ds, indices[0], geom, bonds, colour)
    os.makedirs(out, exist_ok=True)
    box = _bounds(ds.position.values[indices].reshape(-1, 3), np.tile(geom.radius, len(indices)))
    frame = box
    if geom.wall_point.shape[1]:
        for k in indices:
            frame = _frame(frame, _wall_slabs(wall_mesh(ds, k, geom, box), box))
    if geom.triangles.shape[1]:
        for k in indices:
            frame = _frame(frame, triangle_mesh(ds, k, geom))
    clim = _series_clim(ds, indices, geom, bonds, colour)
    camera = _camera(frame, geom, view, azimuth, elevation, window_size,
                     bar=bool(geom.i.size) and colour is not None)
    paths, plotter = [], None
    for k in indices:
        # one render window for the series: opening one costs more than a frame
        plotter = scene_plotter(ds, k, colour, particles, bonds, window_size, camera=camera,
                                clim=clim, bounds=box, plotter=plotter, walls=walls,
                                broken=broken)
        path = os.path.join(out, f"{name}_{k:04d}.png")
        plotter.screenshot(path)
        paths.append(path)
    plotter.close()
    if movie is not None:
        paths.append(animate(paths, os.path.join(out, movie), fps=fps))
    return paths


def animate(frames, path, fps=10):
    """Join PNG frames (of one size) into a movie at ``path``: an animated
    GIF (looping) or an H.264 MP4 (imageio's ffmpeg plugin, the
    ``imageio-ffmpeg`` package), ``fps`` frames per second.

    H.264 in the yuv420p pixel format that players expect works on blocks of
    16 pixels, so ffmpeg pads the MP4's frames with white to a multiple of 16
    (800 x 600 becomes 800 x 608) rather than stretching them.
    """
    import imageio.v3 as iio

    kind = os.path.splitext(str(path))[1].lower()
    if kind not in (".gif", ".mp4"):
        raise ValueError(f"studies.visual: a movie is a .gif or an .mp4, not {path!r}")
    images = np.stack([iio.imread(f)[..., :3] for f in frames])
    if kind == ".gif":
        iio.imwrite(path, images, duration=1000.0 / fps, loop=0)
    else:
        iio.imwrite(path, images, plugin="FFMPEG", fps=fps, codec="libx264",
                    pixelformat="yuv420p", macro_block_size=1,
                    output_params=["-vf", "pad=ceil(iw/16)*16:ceil(ih/16)*16:color=white"])
    return str(path)


def view_direction(view="auto", azimuth=None, elevation=None, normals=None, bounds=None):
    """The camera's direction (unit vector from the focal point to the
    camera) and its view up, for ``view``, ``azimuth`` and ``elevation``
    (see the module); ``normals`` (wall, xyz) the wall normals, ``bounds``
    the box the thinnest-axis view of ``"auto"`` without walls looks at.

    Examples
    --------
    >>> direction, up = view_direction("side")  # from -y, z up
    >>> (direction.round(12) + 0.0).tolist(), up.tolist()
    ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0])
    >>> (view_direction("top")[0].round(12) + 0.0).tolist()  # from above
    [0.0, 0.0, 1.0]
    >>> (view_direction("side", azimuth=90)[0].round(12) + 0.0).tolist()  # from +x
    [1.0, 0.0, 0.0]
    >>> (view_direction("side", normals=[[1.0, 0.0, 0.0]])[0].round(12) + 0.0).tolist()
    [0.0, -1.0, 0.0]
    """
    if view not in ("auto", *VIEWS):
        raise ValueError(f"studies.visual: view must be auto, side, top or iso, got {view!r}")
    normals = np.zeros((0, 3)) if normals is None else np.asarray(normals, np.float64)
    if view == "auto" and azimuth is None and elevation is None and not len(normals):
        if bounds is None:
            bounds = [-1, 1, -1, 1, -1, 1]
        # along the axis over which the scene is thinnest (y up looking down z)
        extent = np.array(bounds[1::2]) - np.array(bounds[0::2])
        thin = int(np.argmin(extent))
        direction, up = np.zeros(3), np.zeros(3)
        direction[thin] = 1.0
        up[1 if thin == 2 else 2] = 1.0
        return direction, up
    a, e = VIEWS["side" if view == "auto" else view]
    a = np.radians(a if azimuth is None else float(azimuth))
    e = np.radians(e if elevation is None else float(elevation))
    z = np.array([0.0, 0.0, 1.0])
    forward = np.array([0.0, 1.0, 0.0])  # the side view looks along it
    if len(normals):
        across = np.cross(z, normals[0])
        if np.linalg.norm(across) > 1e-9 * np.linalg.norm(normals[0]):
            forward = across / np.linalg.norm(across)
            if forward[1] < -1e-12 or (abs(forward[1]) <= 1e-12 and forward[0] < 0):
                forward = -forward
    right = np.cross(forward, z)
    level = -np.cos(a) * forward + np.sin(a) * right  # turned by the azimuth about z
    direction = np.cos(e) * level + np.sin(e) * z
    up = -np.sin(e) * level + np.cos(e) * z
    return direction, up


def select_run(ds, select=None):
    """One run of a Dataset that holds several along dimensions of
    ``position`` besides (time, particle, xyz): ``compare_laws.nc`` stacks
    its laws along ``law``, a sweep its cases along ``case``.

    Parameters
    ----------
    ds : xarray.Dataset
    select : dict, optional
        Dimension -> a label of its coordinate (converted to the
        coordinate's type, so that strings from the command line do), or an
        index where the dimension has no coordinate. A dimension of length
        one needs no entry.

    Examples
    --------
    >>> ds = xr.Dataset({"position": (("law", "time", "particle", "xyz"),
    ...                               np.arange(12.0).reshape(2, 1, 2, 3))},
    ...                 coords={"law": ["Elastic", "Maxwell"], "time": [0.0]})
    >>> select_run(ds, {"law": "Maxwell"}).position.values[0, 1].tolist()
    [9.0, 10.0, 11.0]
    """
    select = dict(select or {})
    if "position" not in ds:
        if "viscobond_checkpoint" in ds.attrs:
            raise KeyError("studies.visual: the file is a checkpoint (Scene.save), not a "
                           "recorded run; render the file a Recorder wrote (Recorder(..., "
                           "'position', path=...))")
        raise KeyError("studies.visual: the Dataset has no 'position'; record it "
                       "(Recorder(..., 'position', ...))")
    for dim in select:
        if dim not in ds.dims:
            raise KeyError(f"studies.visual: cannot select {dim!r}: the Dataset has no such "
                           f"dimension (it has {', '.join(map(str, ds.dims))})")
    for dim in ds.position.dims:
        if dim in ("time", "particle", "xyz") or dim in select:
            continue
        if ds.sizes[dim] != 1:
            values = ds[dim].values.tolist() if dim in ds.coords else range(ds.sizes[dim])
            shown = ", ".join(map(str, list(values)[:8])) + (", ..." if len(values) > 8 else "")
            raise ValueError(f"studies.visual: the file holds {ds.sizes[dim]} runs along "
                             f"{dim!r} ({shown}); choose one with select={{{dim!r}: VALUE}} "
                             f"(viscobond render --select {dim}=VALUE)")
        ds = ds.isel({dim: 0})
    for dim, value in select.items():
        if dim in ds.indexes:
            kind = ds.indexes[dim].dtype
            label = str(value) if kind.kind in "OSU" else np.asarray(value).astype(kind)[()]
            ds = ds.sel({dim: label})
        else:
            ds = ds.isel({dim: int(value)})
    return ds


def _scene(ds, index, geom, bonds, colour, box, clim, broken):
    """(meshes of scene_meshes, add_mesh keywords of the coloured bonds or
    {}, the caption)."""
    if broken not in ("thin", "hide"):
        raise ValueError(f"studies.visual: broken must be 'thin' or 'hide', got {broken!r}")
    box = _bounds(ds.position.values[index], geom.radius) if box is None else box
    meshes = {"spheres": particle_mesh(ds, index, geom).glyph(
        geom=pv.Sphere(radius=1.0, theta_resolution=24, phi_resolution=24), scale="radius",
        factor=1.0, orient=False)}
    caption = f"t = {float(ds.time.values[index]):.4g} s"
    bar = {}
    if geom.i.size and colour is not None:
        mesh = bond_mesh(ds, index, geom, bonds)
        label, units = _quantity(mesh, colour)
        intact = mesh.cell_data["intact"].astype(bool)
        if colour == "intact":
            values = intact.astype(np.float64)
            cmap, clim = ["tab:red", "tab:blue"], (0.0, 1.0)
        else:
            values = _cell_values(mesh, colour)
            clim = _clim(values[intact], colour) if clim is None else clim
            cmap = "coolwarm" if _signed(colour) else "viridis"
        shown = np.flatnonzero(intact)
        if shown.size:
            meshes["bonds"] = _tubes(mesh, shown, values[shown])
        if broken == "thin" and shown.size < intact.size:
            meshes["broken"] = _tubes(mesh, np.flatnonzero(~intact), values[~intact],
                                      scale=BROKEN_RADIUS)
        title = f"{label} [{units}]" if units else label
        bar = dict(cmap=cmap, clim=clim, scalar_bar_args=dict(
            title=title, color="black", fmt="%.3g", vertical=True, position_x=0.85,
            position_y=0.1, height=0.8, width=0.06))
        if colour == "intact":
            bar["scalar_bar_args"].update(n_labels=0)
            bar.update(annotations={0.25: "broken", 0.75: "intact"}, n_colors=2)
        if "bonds" not in meshes:  # no intact bond left: no bar
            bar = {}
        nb = intact.size
        caption += (f"\n{nb} bond{'s' * (nb != 1)}: {shown.size} intact, "
                    f"{nb - shown.size} broken")
        if broken == "thin" and shown.size < nb:
            caption += " (thin, red)" if colour == "intact" else " (thin, grey)"
    if geom.wall_point.shape[1]:
        meshes["walls"] = _wall_slabs(wall_mesh(ds, index, geom, box), box)
    if geom.triangles.shape[1]:
        meshes["meshes"] = triangle_mesh(ds, index, geom)
    return meshes, bar, caption


def _colour(ds, index, geom, bonds, colour):
    """``colour``, with "auto" resolved on sample ``index`` (None without bonds)."""
    if colour != "auto":
        return colour
    if not geom.i.size:
        return None
    mesh = bond_mesh(ds, index, geom, bonds)
    return next(c for c in AUTO_COLOURS if c in mesh.cell_data)


def _tubes(mesh, keep, values, scale=1.0):
    """Tubes of the bonds ``keep`` coloured by ``values``, ``scale`` times
    their radius; every bond gets its own two points so that the tube radius
    can vary bond by bond."""
    ends = mesh.lines.reshape(-1, 3)[keep, 1:]
    nb = ends.shape[0]
    lines = np.column_stack([np.full(nb, 2), 2 * np.arange(nb), 2 * np.arange(nb) + 1]).ravel()
    split = pv.PolyData(mesh.points[ends.ravel()], lines=lines)
    split.point_data["bond_radius"] = scale * np.repeat(mesh.cell_data["bond_radius"][keep], 2)
    split.cell_data["colour"] = values
    split.cell_data["bond"] = keep
    return split.tube(scalars="bond_radius", absolute=True, n_sides=16, capping=True,
                      preference="point")


def _wall_corners(point, normal, box):
    """The corners (wall, 4, xyz) of each wall's patch: the box ``box``
    projected onto the wall's plane along its normal, in two in-plane axes
    (along the coordinate axes where the normal is one), plus the margin."""
    low, high = np.array(box[0::2], np.float64), np.array(box[1::2], np.float64)
    centre, half = 0.5 * (low + high), 0.5 * (high - low)
    pad = WALL_MARGIN * 2.0 * max(float(half.max()), 1e-300)
    corners = np.empty((len(point), 4, 3))
    for k, (p, n) in enumerate(zip(point, normal)):
        axis = np.zeros(3)
        axis[np.argmin(np.abs(n))] = 1.0
        u = axis - (axis @ n) * n
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        c = centre - ((centre - p) @ n) * n
        hu, hv = np.abs(u) @ half + pad, np.abs(v) @ half + pad
        corners[k] = [c - hu * u - hv * v, c + hu * u - hv * v, c + hu * u + hv * v,
                      c - hu * u + hv * v]
    return corners


def _wall_slabs(quads, box):
    """Each wall patch of :func:`wall_mesh` thickened into a slab behind its
    plane (against the normal, into the solid), cell data ``wall``."""
    if not quads.n_cells:
        return quads
    size = max(np.array(box[1::2]) - np.array(box[0::2]))
    thickness = WALL_THICKNESS * size
    top = quads.points.reshape(-1, 4, 3)
    normal = np.asarray(quads.cell_data["normal"], np.float64)
    bottom = top - thickness * normal[:, None, :]
    nw = top.shape[0]
    points = np.concatenate([top, bottom], axis=1).reshape(-1, 3)  # per wall a0-a3, b0-b3
    faces = np.array([[0, 1, 2, 3], [7, 6, 5, 4], [0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3],
                      [3, 7, 4, 0]])
    cells = (faces[None] + 8 * np.arange(nw)[:, None, None]).reshape(-1, 4)
    slabs = pv.PolyData(points, faces=np.column_stack([np.full(len(cells), 4), cells]).ravel())
    slabs.cell_data["wall"] = np.repeat(np.arange(nw), 6)
    return slabs


def _frame(box, *meshes):
    """The box of ``box`` and the bounds of ``meshes`` (None or empty skipped)."""
    low, high = np.array(box[0::2], np.float64), np.array(box[1::2], np.float64)
    for mesh in meshes:
        if mesh is not None and mesh.n_points:
            b = np.array(mesh.bounds)
            low, high = np.minimum(low, b[0::2]), np.maximum(high, b[1::2])
    return [low[0], high[0], low[1], high[1], low[2], high[2]]


def _camera(frame, geom, view, azimuth, elevation, window_size, bar):
    """The camera position of the view, framing the box ``frame`` in the
    window: in perspective, every corner of the box inside the part of the
    window left of the scalar bar (where there is one) and below the caption."""
    normals = geom.wall_normal[0] if geom.wall_normal.shape[1] else None
    direction, up = view_direction(view, azimuth, elevation, normals, frame)
    low, high = np.array(frame[0::2], np.float64), np.array(frame[1::2], np.float64)
    centre = 0.5 * (low + high)
    rel = 0.5 * (high - low) * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                         for z in (-1, 1)])
    right = np.cross(-direction, up)
    depth = rel @ direction  # towards the camera
    tan = np.tan(np.radians(_VIEW_ANGLE) / 2)
    aspect = window_size[0] / window_size[1]
    # the part of the window the scene may fill, in normalised coordinates [-1, 1]
    x0, x1 = -0.96, (0.62 if bar else 0.96)
    y0, y1 = -0.94, 0.84
    distance, shift = 0.0, np.zeros(3)
    for axis, scale, lo, hi in ((right, tan * aspect, x0, x1), (up, tan, y0, y1)):
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        across = rel @ axis
        # a corner at (across, depth) from the centre shows at
        # (across + mid D scale) / ((D - depth) scale), which must lie in [lo, hi]
        need = np.maximum((across + hi * scale * depth) / (scale * half),
                          (-across - lo * scale * depth) / (scale * half))
        distance = max(distance, float(np.max(need)), float(np.max(depth)) * 1.01)
        shift -= mid * scale * axis
    distance = max(distance, 1e-12)
    focal = centre + distance * shift
    return [tuple(focal + distance * direction), tuple(focal), tuple(up)]


def _wall_geometry(ds, walls):
    """(point, normal), each (time, wall, xyz), of the walls at every sample."""
    nt = ds.sizes["time"]
    point, normal = _wall_column(ds, "wall_point", nt), _wall_column(ds, "wall_normal", nt)
    if walls is not None:
        normal = _per_sample(walls.normal, nt)
        if point is None:
            if np.any(np.asarray(walls.velocity)):
                raise KeyError("studies.visual: the walls move and the run did not record "
                               "where: record 'walls.point' (Recorder(..., 'walls.point'))")
            point = _per_sample(walls.point, nt)
    if point is None or normal is None:
        return np.zeros((nt, 0, 3)), np.zeros((nt, 0, 3))
    if point.shape != normal.shape:
        raise ValueError(f"studies.visual: {point.shape[1]} wall points but "
                         f"{normal.shape[1]} wall normals")
    size = np.linalg.norm(normal, axis=-1, keepdims=True)
    if not np.all(size > 0):
        raise ValueError("studies.visual: a wall normal is zero")
    return np.asarray(point, np.float64), normal / size


def _per_sample(values, nt):
    """A table's (wall, xyz) column, the same at each of ``nt`` samples."""
    values = np.asarray(values, np.float64).reshape(-1, 3)
    return np.broadcast_to(values, (nt, *values.shape))


def _wall_column(ds, name, nt):
    """A (wall, xyz) or (time, wall, xyz) variable of ``ds`` as (time, wall,
    xyz); None where it is missing."""
    if name not in ds:
        return None
    var = ds[name]
    if var.dims == ("time", "wall", "xyz"):
        return np.asarray(var.values, np.float64)
    if var.dims == ("wall", "xyz"):
        return np.broadcast_to(np.asarray(var.values, np.float64), (nt, *var.shape))
    return None


def _quantity(mesh, colour):
    if colour in QUANTITIES:
        if colour not in mesh.cell_data:
            raise KeyError(f"studies.visual: cannot colour by {colour!r}: it needs "
                           + ("'intact' or 'broken_time'" if colour == "intact"
                              else "position and the four bond force and moment variables")
                           + " recorded")
        return QUANTITIES[colour]
    if colour not in mesh.cell_data:
        raise KeyError(f"studies.visual: no bond variable {colour!r}; choose from "
                       f"{', '.join(sorted(set(QUANTITIES) | set(mesh.cell_data)))}")
    return colour.replace("_", " "), ""


def _cell_values(mesh, colour):
    values = np.asarray(mesh.cell_data[colour], dtype=np.float64)
    return np.linalg.norm(values, axis=-1) if values.ndim > 1 else values


def _signed(colour):
    return colour in ("normal_stress", "strain")


def _clim(values, colour):
    if values.size == 0:
        return (0.0, 1.0)
    if _signed(colour):
        top = float(np.max(np.abs(values))) or 1.0
        return (-top, top)
    low, high = float(np.min(values)), float(np.max(values))
    return (low, high) if high > low else (low - 0.5, low + 0.5)


def _series_clim(ds, indices, geom, bonds, colour):
    if not geom.i.size or colour in (None, "intact"):
        return None
    values = []
    for k in indices:
        mesh = bond_mesh(ds, k, geom, bonds)
        _quantity(mesh, colour)
        values.append(_cell_values(mesh, colour)[mesh.cell_data["intact"].astype(bool)])
    return _clim(np.concatenate(values), colour)


def _bounds(points, radius):
    low = (points - radius[:, None]).min(axis=0)
    high = (points + radius[:, None]).max(axis=0)
    return [low[0], high[0], low[1], high[1], low[2], high[2]]


def _indices(ds, times):
    n = ds.sizes["time"]
    if times is None:
        return [n - 1]
    if isinstance(times, str):
        if times != "all":
            raise ValueError(f"studies.visual: times must be None, 'all' or times, got {times!r}")
        return list(range(n))
    t = np.asarray(ds.time.values, dtype=np.float64)
    return list(dict.fromkeys(int(np.argmin(np.abs(t - float(s)))) for s in np.atleast_1d(times)))


def _bond_table(ds, geom, bonds):
    """What analysis.bond_strain and bond_stress read, from the Bonds table or
    the Dataset; bonds count as intact where neither records a breakage."""
    if bonds is not None:
        return bonds
    table = SimpleNamespace(i=geom.i, j=geom.j, radius=geom.bond_radius)
    for name in ("distance_init", "length_init"):
        value = _static(ds, (name,), "bond")
        if value is not None:
            setattr(table, name, value)
    if "intact" not in ds and "broken_time" not in ds:
        table.broken_time = np.full(geom.i.size, np.nan)
    return table


def _static(ds, names, dim):
    """A constant (dim,) column of the Dataset: untimed, or the first sample."""
    for name in names:
        if name in ds:
            var = ds[name]
            if var.dims == ("time", dim):
                return var.values[0]
            if var.dims == (dim,):
                return var.values
    return None


def _vtk_array(values):
    values = np.asarray(values)
    return values.astype(np.uint8) if values.dtype == np.bool_ else values


def _open(ds, select=None):
    """The Dataset, or the one in the NetCDF file ``ds`` (FileNotFoundError
    or ValueError naming a file that is missing or not NetCDF), one run of
    it (:func:`select_run`)."""
    if not isinstance(ds, xr.Dataset):
        path = os.fspath(ds)
        if not os.path.isfile(path):
            raise FileNotFoundError(errno.ENOENT, "no such file" if not os.path.exists(path)
                                    else "a folder, not a file", path)
        try:
            with xr.open_dataset(path) as disk:
                ds = disk.load()
        except (OSError, ValueError) as exc:
            what = ("not a NetCDF file" if "did not find a match" in str(exc)
                    else f"cannot be read as NetCDF ({exc})")
            raise ValueError(f"studies.visual: {path} is {what}") from exc
    return select_run(ds, select)
