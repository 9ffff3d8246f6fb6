"""LAMMPS driver of the cantilever chain (see ``studies.peers.chain``).

Run as ``python lammps_chain.py IN.npz OUT.json steps [repeats]`` with the
PyPI ``lammps`` module (one rank). IN.npz is ``studies.peers.chain()``.

The scene in LAMMPS (``units si``), built as the block's (lammps_block.py):

* ``atom_style bpm/sphere`` from a data file (diameter 2 R, density rho:
  m = rho 4/3 pi R^3, I = 2/5 m R^2); the clamped sphere is left out of the
  integration (``fix nve/bpm/sphere`` on the group ``free``) and starts at
  rest, so it never moves nor turns.
* ``bond_style bpm/rotational break no smooth no``, one bond type: Kr = kn,
  Ks = ks, Kt = ktw, Kb = kr, the beam values of the bond's surface length
  (E A / L_init, ...: viscobond's elastic bond), no bond damping, critical
  forces and torques 1e3 (far above the chain's ~1e-3 N). Total-form law
  (Wang's), viscobond's incremental: the same for small rotations.
* ``pair_style zero`` with a cut-off of half the spacing: no contacts.
* The end load: ``fix addforce`` on the tip, defined before the damping so
  that the damping sees it, as YADE's and viscobond's do.
* ``fix damping/cundall c c`` (GRANULAR package): per component F (1 - c
  sign(F v)), T (1 - c sign(T w)), as YADE's; but LAMMPS applies it after
  the force computation, where velocity Verlet's v is the half-step
  v(n + 1/2), while YADE and viscobond take the sign of F (v(n - 1/2) +
  F dt / (2 m)), an estimate of v(n); and sign(0) is +1, not 0. c = 0
  leaves the fix out.
* dt = 1e-7 s; ``run N pre no post no`` chunks after an untimed ``run 0``.

The result holds the tip's position after the steps and its displacement
along the load.
"""

from __future__ import annotations

import json
import os
import sys


def write_data(path, scene):
    """Write the chain as a LAMMPS data file for atom_style bpm/sphere."""
    import numpy as np

    x, pairs = scene["positions"], scene["pairs"]
    r = float(scene["radius"])
    lo, hi = x.min(0) - 4 * r, x.max(0) + 4 * r
    n = len(x)
    ids = np.arange(1, n + 1)
    with open(path, "w") as f:
        f.write("viscobond benchmark chain\n\n")
        f.write(f"{n} atoms\n1 atom types\n{len(pairs)} bonds\n1 bond types\n\n")
        for k, axis in enumerate("xyz"):
            f.write(f"{float(lo[k])!r} {float(hi[k])!r} {axis}lo {axis}hi\n")
        f.write("\nAtoms # bpm/sphere\n\n")
        # atom-ID molecule-ID atom-type diameter density x y z
        atoms = np.column_stack([ids, np.zeros(n), np.ones(n), np.full(n, 2 * r),
                                 np.full(n, float(scene["density"])), x])
        np.savetxt(f, atoms, fmt=["%d", "%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g",
                                  "%.17g"])
        f.write("\nBonds\n\n")
        np.savetxt(f, np.column_stack([np.arange(1, len(pairs) + 1), np.ones(len(pairs)),
                                       pairs + 1]), fmt="%d")


def commands(scene, data_path):
    """The LAMMPS input that builds the chain (a list of commands)."""
    tip, clamped = int(scene["tip"]) + 1, int(scene["clamped"]) + 1
    damping = float(scene["damping"])
    fx, fy, fz = (float(c) for c in scene["load"])
    spacing = float(scene["distance"])
    out = [
        "units si",
        "atom_style bpm/sphere",
        "boundary f f f",
        f"comm_modify vel yes cutoff {2 * spacing!r}",
        f"read_data {data_path}",
        "special_bonds lj 0 1 1 coul 1 1 1",
        f"pair_style zero {0.5 * spacing!r}",
        "pair_coeff * *",
        f"neighbor {0.05 * spacing!r} bin",
        "bond_style bpm/rotational break no smooth no",
        "bond_coeff 1 {kn!r} {ks!r} {ktw!r} {kr!r} 1e3 1e3 1e3 1e3 0 0 0 0".format(
            **{k: float(scene[k]) for k in ("kn", "ks", "ktw", "kr")}),
        f"group clamped id {clamped}",
        "group free subtract all clamped",
        f"group tip id {tip}",
        "fix integrate free nve/bpm/sphere",
        f"fix load tip addforce {fx!r} {fy!r} {fz!r}",
    ]
    if damping:
        out.append(f"fix damp free damping/cundall {damping!r} {damping!r}")
    return out + [f"timestep {float(scene['dt'])!r}", "thermo 0", "run 0 post no"]


def main(argv):
    import time

    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import common
    from lammps_block import _gather, open_lammps

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    repeats = int(argv[3]) if len(argv) > 3 else 1
    scene = dict(np.load(scene_path))
    lmp = open_lammps()
    data_path = os.path.join(os.path.dirname(os.path.abspath(out_path)), "chain.data")
    write_data(data_path, scene)
    start = time.perf_counter()
    lmp.commands_list(commands(scene, data_path))
    setup = time.perf_counter() - start
    sizes = common.chunks(steps, repeats)
    walls, cpus = common.timed(lambda n: lmp.command(f"run {n} pre no post no"), sizes)
    wall = common.median_wall(walls, sizes, steps)
    tip = int(scene["tip"])
    x = _gather(lmp, "x")[tip]
    load = scene["load"] / np.linalg.norm(scene["load"])
    try:
        from importlib.metadata import version as package_version
        wheel = package_version("lammps")
    except Exception:
        wheel = "unknown"
    result = dict(peer="lammps", version=f"LAMMPS {lmp.version()} (PyPI lammps {wheel})",
                  particles=int(lmp.get_natoms()), bonds=int(lmp.extract_global("nbonds")),
                  steps=steps, ranks=1, damping=float(scene["damping"]), wall_s=wall,
                  step_s=wall / steps if steps else float("nan"), chunk_steps=sizes,
                  chunk_wall_s=walls, chunk_cpu_s=cpus, setup_s=setup, tip_position=x.tolist(),
                  tip_deflection=float((x - scene["positions"][tip]) @ load))
    with open(out_path, "w") as out:
        json.dump(result, out, indent=1)
    lmp.finalize()


if __name__ == "__main__":
    main(sys.argv[1:])
