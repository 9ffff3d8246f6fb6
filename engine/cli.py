"""The ``viscobond`` command line."""

from __future__ import annotations

import argparse
import os
import runpy
import sys


def _study(name, out, smoke, threads):
    import studies

    if threads:
        import numba

        numba.set_num_threads(threads)
    if name not in studies.STUDIES:
        raise SystemExit(f"viscobond study: unknown study {name!r}; "
                         f"choose from {', '.join(sorted(studies.STUDIES))}")
    studies.STUDIES[name](out=out, smoke=smoke)
    print(f"results in {os.path.abspath(out)}")


def _scenes_of(script):
    from engine import Scene

    namespace = runpy.run_path(script, run_name="__viscobond_plan__")
    return [v for v in namespace.values() if isinstance(v, Scene)]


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

    p = sub.add_parser("run", help="run a scene script",
                       description="Run a Python script as __main__.")
    p.add_argument("script")

    p = sub.add_parser("plan", help="print the plan of the scenes a script builds",
                       description="Run SCRIPT with __name__ == '__viscobond_plan__' "
                                   "(so its `if __name__ == '__main__':` block does not "
                                   "run) and print the plan of every Scene it defines.")
    p.add_argument("script")

    args = parser.parse_args(argv)
    if args.command == "demo":
        import studies

        _study(studies.DEMO, args.out, False, 0)
    elif args.command == "study":
        _study(args.name, args.out, args.smoke, args.threads)
    elif args.command == "run":
        sys.argv = [args.script]
        runpy.run_path(args.script, run_name="__main__")
    elif args.command == "plan":
        scenes = _scenes_of(args.script)
        if not scenes:
            raise SystemExit(f"viscobond plan: {args.script} defines no Scene at top level")
        for scene in scenes:
            scene.plan()
    return 0


if __name__ == "__main__":
    sys.exit(main())
