"""The ``viscobond`` command line."""

from __future__ import annotations

import argparse
import os
import runpy
import sys


def _study(name, out, smoke, threads, laws=()):
    from viscobond import studies

    if threads:
        import numba

        numba.set_num_threads(threads)
    if name not in studies.STUDIES:
        raise SystemExit(f"viscobond study: unknown study {name!r}; "
                         f"choose from {', '.join(sorted(studies.STUDIES))}")
    if laws and name != "compare-laws":
        raise SystemExit(f"viscobond study: --law is an option of compare-laws, not of {name}")
    options = {}
    if laws:
        options["laws"] = [_law(spec) for spec in laws]
        try:
            studies.compare_laws.named(options["laws"])
        except TypeError as error:
            raise SystemExit(f"viscobond study: --law: {error}") from None
    studies.STUDIES[name](out=out, smoke=smoke, **options)
    print(f"results in {os.path.abspath(out)}")


def _law(spec):
    """The bond law named by SCRIPT.py:NAME: NAME() from the script (a class
    called without arguments, or a law object; the study checks that it is
    a bond law)."""
    path, _, name = spec.rpartition(":")
    if not path or not name:
        raise SystemExit(f"viscobond study: --law: expected SCRIPT.py:NAME, got {spec!r}")
    import importlib.util
    from pathlib import Path

    # imported as a module of its own name: the law's kernels are imported
    # by name into the generated bond pass
    module_name = Path(path).stem
    spec_ = importlib.util.spec_from_file_location(module_name, path)
    if spec_ is None:
        raise SystemExit(f"viscobond study: --law: cannot import {path}")
    module = importlib.util.module_from_spec(spec_)
    sys.modules[module_name] = module
    spec_.loader.exec_module(module)
    if not hasattr(module, name):
        raise SystemExit(f"viscobond study: --law: {path} defines no {name!r}")
    law = getattr(module, name)
    return law() if isinstance(law, type) else law


def _scenes_of(script):
    from viscobond.engine import Scene

    namespace = runpy.run_path(script, run_name="__viscobond_plan__")
    return [v for v in namespace.values() if isinstance(v, Scene)]


def _render(args):
    from viscobond.studies import visual

    times = args.time
    if times is not None and times != ["all"]:
        times = [float(t) for t in times]
    elif times is not None:
        times = "all"
    select = {}
    for entry in args.select:
        dim, sep, value = entry.partition("=")
        if not sep or not dim:
            raise SystemExit(f"viscobond render: --select {entry!r} is not NAME=VALUE")
        select[dim] = value
    name = os.path.splitext(os.path.basename(args.result))[0]
    if select:
        name += "_" + "_".join(f"{dim}-{value}" for dim, value in select.items())
    colour = None if args.colour == "none" else args.colour
    try:
        paths = visual.render(args.result, args.out, times=times, name=name,
                              colour=colour, movie=args.movie,
                              window_size=tuple(args.size), select=select, view=args.view,
                              azimuth=args.azimuth, elevation=args.elevation,
                              broken=args.broken)
        for path in paths:
            print(path)
        if args.vtk:
            for path in visual.export_vtk(args.result, os.path.join(args.out, f"{name}_vtk"),
                                          name=name, select=select).values():
                if path:
                    print(path)
    except (KeyError, ValueError) as error:  # what the file lacks, or an unclear choice
        raise SystemExit(f"viscobond render: {error.args[0]}") from None
    except OSError as error:  # a file that is missing or cannot be read
        raise SystemExit(f"viscobond render: {error.filename or args.result}: "
                         f"{error.strerror or error}") from None


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="viscobond",
        description="Discrete-element simulation of bonded spheres with Maxwell "
                    "viscoelastic solid bonds.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="run the flagship demo study",
                       description="Run the demo study; write its NetCDF and PNG.")
    p.add_argument("--out", default=".", help="output folder (default: current)")

    p = sub.add_parser("study", help="run a named study",
                       description="Run a study; write its NetCDF and PNG files.")
    p.add_argument("name", help="study name")
    p.add_argument("--out", default=".", help="output folder (default: current)")
    p.add_argument("--smoke", action="store_true", help="a small size that runs in seconds")
    p.add_argument("--threads", type=int, default=0, help="numba threads")
    p.add_argument("--law", action="append", default=[], metavar="SCRIPT.py:NAME",
                   help="compare-laws: add a bond law of your own (repeatable)")

    p = sub.add_parser("sweep", help="run a study script's build() over a parameter grid",
                       description="Run build(**params) of STUDY for every case of the grid "
                                   "on Dask distributed (studies.sweep); cases already in "
                                   "--out are skipped.")
    p.add_argument("script", metavar="STUDY.py")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2",
                   help="values of one parameter (Python literals, else strings); repeat "
                        "for more; replaces that name in the script's GRID")
    p.add_argument("--scheduler", default=None, help="scheduler address (default: a "
                   "LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers "
                   "(default: the usable cores)")
    p.add_argument("--threads", type=int, default=1, help="numba threads per case")
    p.add_argument("--out", default="sweep", help="output folder (default: sweep)")

    p = sub.add_parser("calibrate", help="fit bond parameters to a measured test curve",
                       description="Fit the PARAMETERS of SCRIPT's build(**params) (a "
                                   "studies.characterisation Specimen) so that its TEST "
                                   "(creep, relaxation or dma) matches the target curve "
                                   "(studies.calibration); the simulations run on Dask "
                                   "distributed.")
    p.add_argument("script", metavar="SCRIPT.py")
    p.add_argument("--target", required=True, metavar="DATA.nc|DATA.csv",
                   help="the target curve: NetCDF, or CSV with a header (time,strain; "
                        "time,stress; frequency,storage,loss)")
    p.add_argument("--test", choices=("creep", "relaxation", "dma"), default=None,
                   help="the test (default: the script's TEST, else creep)")
    p.add_argument("--scheduler", default=None, help="scheduler address, or 'serial' (in "
                   "this process; default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers "
                   "(default: the usable cores)")
    p.add_argument("--threads", type=int, default=1, help="numba threads per simulation")
    p.add_argument("--out", default="calibration", help="output folder (default: "
                   "calibration)")

    p = sub.add_parser("run", help="run a scene script",
                       description="Run a Python script as __main__.")
    p.add_argument("script")

    p = sub.add_parser("plan", help="print the plan of the scenes a script builds",
                       description="Run SCRIPT with __name__ == '__viscobond_plan__' "
                                   "(so its `if __name__ == '__main__':` block does not "
                                   "run) and print the plan of every Scene it defines.")
    p.add_argument("script")

    p = sub.add_parser("render", help="pictures and ParaView files of a recorded run",
                       description="Render a recorded run (NetCDF with position, particle "
                                   "radius and, for bonds, i and j, for walls their "
                                   "normals and points, as the studies write it: see "
                                   "studies.visual.with_geometry) off-screen to numbered "
                                   "PNGs, and optionally a movie and a VTK time series.")
    p.add_argument("result", help="RESULT.nc")
    p.add_argument("--time", nargs="+", default=None,
                   help="sample times [s] (the nearest samples) or 'all' (default: the last)")
    p.add_argument("--out", default=".", help="output folder (default: current)")
    p.add_argument("--colour", default="auto",
                   help="bond colour: normal_stress, sigma, tau, strain, intact or a "
                        "recorded bond variable; default auto: normal_stress where the bond "
                        "forces and moments are recorded, else strain, else intact; "
                        "none: no bonds. Broken bonds are drawn thin and grey (see --broken)")
    p.add_argument("--broken", choices=("thin", "hide"), default="thin",
                   help="broken bonds as thin grey tubes (default) or not at all")
    p.add_argument("--view", choices=("auto", "side", "top", "iso"), default="auto",
                   help="camera: side (horizontal, z up, along the walls' planes: "
                        "perpendicular to the first wall's normal, else looking along +y), "
                        "top (looking down z) or iso (from above at an angle); default auto: "
                        "side when the run has walls, else along the thinnest axis")
    p.add_argument("--azimuth", type=float, default=None, metavar="DEG",
                   help="turn the camera of --view about z by DEG degrees")
    p.add_argument("--elevation", type=float, default=None, metavar="DEG",
                   help="raise the camera DEG degrees above the horizontal (90: from above)")
    p.add_argument("--select", action="append", default=[], metavar="NAME=VALUE",
                   help="the run to draw from a file of several stacked along NAME (the "
                        "law of compare_laws.nc, the case of a sweep.nc): its label, or "
                        "its index where NAME has no coordinate; repeat for more")
    p.add_argument("--movie", default=None,
                   help="also write this .gif or .mp4 (H.264) of the frames in --out")
    p.add_argument("--size", type=int, nargs=2, default=(800, 600), metavar=("W", "H"),
                   help="picture size in pixels (default: 800 600)")
    p.add_argument("--vtk", action="store_true",
                   help="also write a VTK time series (.vtp + .pvd) of every sample")

    args = parser.parse_args(argv)
    if args.command == "demo":
        from viscobond import studies

        _study(studies.DEMO, args.out, False, 0)
    elif args.command == "study":
        _study(args.name, args.out, args.smoke, args.threads, args.law)
    elif args.command == "sweep":
        import importlib

        result = importlib.import_module("viscobond.studies.sweep").run_script(
            args.script, args.grid, out=args.out, scheduler=args.scheduler,
            workers=args.workers, threads=args.threads)
        print(f"results in {os.path.abspath(args.out)}")
        return 1 if result.errors else 0
    elif args.command == "calibrate":
        import importlib

        calibration = importlib.import_module("viscobond.studies.calibration")
        try:
            result = calibration.run_script(args.script, args.target, test=args.test,
                                            scheduler=args.scheduler, workers=args.workers,
                                            threads=args.threads, out=args.out, progress=True)
        except (ValueError, OSError) as error:  # a bad target file or script setting
            raise SystemExit(f"viscobond calibrate: {error}") from None
        print(f"results in {os.path.abspath(args.out)}")
        return 0 if result.success else 1
    elif args.command == "run":
        sys.argv = [args.script]
        runpy.run_path(args.script, run_name="__main__")
    elif args.command == "render":
        _render(args)
    elif args.command == "plan":
        scenes = _scenes_of(args.script)
        if not scenes:
            raise SystemExit(f"viscobond plan: {args.script} defines no Scene at top level")
        for scene in scenes:
            scene.plan()
    return 0


if __name__ == "__main__":
    sys.exit(main())
