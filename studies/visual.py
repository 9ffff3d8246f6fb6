"""Pictures and ParaView files of recorded runs: off-screen pyvista scenes
(spheres of their true radii, bonds as tubes coloured by a quantity), numbered
PNGs and an animated GIF or MP4 of a time series, and a VTK time series
(``.vtp`` files and ``.pvd`` collections) for ParaView.

Everything reads the ``xarray.Dataset`` a :class:`systems.Recorder` returned
(or its NetCDF file): the ``position`` of every sample, and whatever else was
recorded. The constants (the particle ``radius``, the bond ends ``i``, ``j``
and the bond ``radius``) come from the tables the scene was built from, passed
as ``particles`` and ``bonds``, or from the Dataset itself: :func:`with_geometry`
(:func:`studies.analysis.with_geometry`, also importable from here) adds them
once, as ``radius`` (particle,), ``i``, ``j`` and ``bond_radius`` (bond,), so
that a NetCDF file written from it renders on its own (``viscobond render
RUN.nc``); the studies write their files so. Recorded columns of those names
(timed or not) serve as well. A file that stacks several runs along a
dimension of ``position`` besides (time, particle, xyz), such as
``compare_laws.nc`` (``law``) or a sweep's ``sweep.nc`` (``case``), renders
one of them, chosen with ``select`` (``--select law=Maxwell-exponential``).

Off-screen rendering needs no display: the VTK wheels (>= 9.4) pick an EGL or
OSMesa render window at run time when there is no X server; where no
``DISPLAY`` is set this module asks for EGL directly (Mesa's ``libEGL``, the
Debian package ``libegl1``/``libegl-mesa0``), unless ``VTK_DEFAULT_OPENGL_WINDOW``
already names a window class (``vtkOSMesaRenderWindow`` for OSMesa).
"""

from __future__ import annotations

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
_PARTICLE_VARIABLES = ("velocity", "angular_velocity")


def geometry(ds, particles=None, bonds=None):
    """The constants a picture needs, from the tables or the Dataset.

    Returns
    -------
    types.SimpleNamespace
        ``radius`` (particle,) [m]; ``i``, ``j`` (bond,) int and
        ``bond_radius`` (bond,) [m], empty where the run has no bonds (or
        they were recorded nowhere).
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
    return SimpleNamespace(radius=radius, i=i, j=j, bond_radius=np.asarray(rb, np.float64))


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
    sample (``force_normal`` [N], ``intact`` 1/0, ...), ``bond_radius`` [m],
    and where the Dataset allows it ``strain`` [1] and the stresses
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
    if "intact" not in mesh.cell_data and ("broken_time" in ds or bonds is not None):
        mesh.cell_data["intact"] = analysis.intact(sample, bonds)[0].astype(np.uint8)
    table = _bond_table(ds, geom, bonds)
    if "position" in ds and hasattr(table, "length_init") and hasattr(table, "distance_init"):
        mesh.cell_data["strain"] = analysis.bond_strain(sample, table).values[0]
    if "position" in ds and all(name in ds for name in analysis._STATE):
        stress = analysis.bond_stress(sample, table)
        mesh.cell_data["normal_stress"] = stress.normal.values[0]
        mesh.cell_data["sigma"] = stress.sigma.values[0]
        mesh.cell_data["tau"] = stress.tau.values[0]
    return mesh


def export_vtk(ds, folder, name="run", particles=None, bonds=None, select=None):
    """Write the run as a VTK time series for ParaView: per sample
    ``NAME_particles_KKKK.vtp`` (see :func:`particle_mesh`) and
    ``NAME_bonds_KKKK.vtp`` (see :func:`bond_mesh`), collected by
    ``NAME_particles.pvd`` and ``NAME_bonds.pvd`` on the sample times [s].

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
        ``particles`` and ``bonds``: the paths of the two ``.pvd`` files
        (``bonds`` None for a run without bonds).
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds)
    os.makedirs(folder, exist_ok=True)
    kinds = {"particles": lambda k: particle_mesh(ds, k, geom)}
    if geom.i.size:
        kinds["bonds"] = lambda k: bond_mesh(ds, k, geom, bonds)
    written = {"particles": None, "bonds": None}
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


def scene_plotter(ds, index=-1, colour="auto", particles=None, bonds=None,
                  window_size=(800, 600), camera=None, clim=None, bounds=None,
                  particle_colour="lightgrey", particle_opacity=0.35, plotter=None,
                  select=None):
    """An off-screen ``pyvista.Plotter`` showing sample ``index``: the
    particles as spheres of their radii (translucent, so that the bonds inside
    touching spheres show), the bonds as tubes of their radii coloured by
    ``colour`` (a key of :data:`QUANTITIES` or a recorded bond variable;
    ``"auto"``: the first of :data:`AUTO_COLOURS` the run allows; None for no
    bonds) with a scalar bar in its units; ``"intact"`` shows intact bonds
    blue and broken ones red, any other quantity hides the broken bonds.

    Parameters
    ----------
    camera : pyvista camera position, optional
        ``[(position), (focal point), (view up)]``; default: looking along
        the axis over which the scene is thinnest, framing ``bounds``.
    clim : (float, float), optional
        Colour range (default: the range of this sample, symmetric about 0
        for signed quantities).
    bounds : 6 floats, optional
        Box the default camera frames (default: the particles of this sample).
    plotter : pyvista.Plotter, optional
        Draw into this one (cleared first) instead of a new one.
    select : dict, optional
        The run to draw from a file of several (see :func:`select_run`).
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds)
    index = index % ds.sizes["time"]
    colour = _colour(ds, index, geom, bonds, colour)
    if plotter is None:
        plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    else:  # keep the lights: Plotter.clear() would remove them
        plotter.clear_actors()
        plotter.scalar_bars.clear()
    plotter.set_background("white")
    spheres = particle_mesh(ds, index, geom).glyph(
        geom=pv.Sphere(radius=1.0, theta_resolution=24, phi_resolution=24), scale="radius",
        factor=1.0, orient=False)
    # render=False: a window that has rendered once would render on every add
    plotter.add_mesh(spheres, color=particle_colour, opacity=particle_opacity,
                     smooth_shading=True, render=False)
    if geom.i.size and colour is not None:
        _add_bonds(plotter, bond_mesh(ds, index, geom, bonds), colour, clim)
    if camera is None:
        box = _bounds(ds.position.values[index], geom.radius) if bounds is None else bounds
        plotter.camera_position = _default_camera(box)
        plotter.renderer.ResetCamera(*box)
    else:
        plotter.camera_position = camera
    t = float(ds.time.values[index])
    plotter.add_text(f"t = {t:.4g} s", position="upper_left", font_size=10, color="black",
                     render=False)
    plotter.render()  # a screenshot alone would return the window's previous image
    return plotter


def render(ds, out=".", times=None, name="scene", colour="auto", particles=None,
           bonds=None, movie=None, window_size=(800, 600), fps=10, select=None):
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
        What the bonds are coloured by (see :func:`scene_plotter`).
    movie : str, optional
        File name in ``out`` of an animation of the frames: ``.gif`` or
        ``.mp4`` (see :func:`animate`).
    select : dict, optional
        The run to render from a file of several (see :func:`select_run`).

    Returns
    -------
    list of str
        The PNG paths (``NAME_KKKK.png``, K the sample index), then the movie's.

    The camera, the colour range and the framing are fixed over the series:
    the colour range from all rendered samples, the frame from all their
    particle positions.
    """
    ds = _open(ds, select)
    geom = geometry(ds, particles, bonds)
    indices = _indices(ds, times)
    colour = _colour(ds, indices[0], geom, bonds, colour)
    os.makedirs(out, exist_ok=True)
    box = _bounds(ds.position.values[indices].reshape(-1, 3), np.tile(geom.radius, len(indices)))
    clim = _series_clim(ds, indices, geom, bonds, colour)
    paths, plotter = [], None
    for k in indices:
        # one render window for the series: opening one costs more than a frame
        plotter = scene_plotter(ds, k, colour, particles, bonds, window_size, clim=clim,
                                bounds=box, plotter=plotter)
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


def _colour(ds, index, geom, bonds, colour):
    """``colour``, with "auto" resolved on sample ``index`` (None without bonds)."""
    if colour != "auto":
        return colour
    if not geom.i.size:
        return None
    mesh = bond_mesh(ds, index, geom, bonds)
    return next(c for c in AUTO_COLOURS if c in mesh.cell_data)


def _add_bonds(plotter, mesh, colour, clim):
    label, units = _quantity(mesh, colour)
    keep = np.arange(mesh.n_cells)
    if colour == "intact":
        values = mesh.cell_data["intact"].astype(np.float64)
        cmap, clim = ["tab:red", "tab:blue"], (0.0, 1.0)
    else:
        if "intact" in mesh.cell_data:
            keep = np.flatnonzero(mesh.cell_data["intact"])
        values = _cell_values(mesh, colour)[keep]
        clim = _clim(values, colour) if clim is None else clim
        cmap = "coolwarm" if _signed(colour) else "viridis"
    if keep.size == 0:
        return
    tubes = _tubes(mesh, keep, values)
    bar = dict(title=f"{label} [{units}]" if units else label, color="black", fmt="%.3g",
               vertical=True, position_x=0.85, position_y=0.1, height=0.8, width=0.06)
    extra = {}
    if colour == "intact":
        bar.update(n_labels=0)
        extra = dict(annotations={0.25: "broken", 0.75: "intact"}, n_colors=2)
    plotter.add_mesh(tubes, scalars="colour", cmap=cmap, clim=clim, scalar_bar_args=bar,
                     render=False, **extra)


def _tubes(mesh, keep, values):
    """Tubes of the bonds ``keep`` coloured by ``values``; every bond gets its
    own two points so that the tube radius can vary bond by bond."""
    ends = mesh.lines.reshape(-1, 3)[keep, 1:]
    nb = ends.shape[0]
    lines = np.column_stack([np.full(nb, 2), 2 * np.arange(nb), 2 * np.arange(nb) + 1]).ravel()
    split = pv.PolyData(mesh.points[ends.ravel()], lines=lines)
    split.point_data["bond_radius"] = np.repeat(mesh.cell_data["bond_radius"][keep], 2)
    split.cell_data["colour"] = values
    return split.tube(scalars="bond_radius", absolute=True, n_sides=16, capping=True,
                      preference="point")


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
        keep = mesh.cell_data["intact"].astype(bool) if "intact" in mesh.cell_data else True
        values.append(_cell_values(mesh, colour)[keep])
    return _clim(np.concatenate(values), colour)


def _bounds(points, radius):
    low = (points - radius[:, None]).min(axis=0)
    high = (points + radius[:, None]).max(axis=0)
    return [low[0], high[0], low[1], high[1], low[2], high[2]]


def _default_camera(box):
    """Look along the axis over which the scene is thinnest (z up in side
    views, y up looking down z)."""
    low, high = np.array(box[0::2]), np.array(box[1::2])
    centre, extent = 0.5 * (low + high), high - low
    thin = int(np.argmin(extent))
    view, up = np.zeros(3), np.zeros(3)
    view[thin] = 1.0
    up[1 if thin == 2 else 2] = 1.0
    return [tuple(centre + 3.0 * extent.max() * view), tuple(centre), tuple(up)]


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
    if not isinstance(ds, xr.Dataset):
        with xr.open_dataset(ds) as disk:
            ds = disk.load()
    return select_run(ds, select)
