"""LAMMPS driver of the bonded-block benchmark (issue 7; see ``studies/peers``).

Run as ``python lammps_block.py IN.npz OUT.json steps [repeats]`` (under
``mpiexec -np N`` for N ranks) with the PyPI ``lammps`` module in that Python
(``pip install lammps mpich``: the wheel links ``libmpi.so.12``, which the
``mpich`` wheel puts in ``sys.prefix/lib``, off the loader's path, so
:func:`open_lammps` loads it first). IN.npz is ``studies.peers.block(n)``.

The scene in LAMMPS (``units si``):

* ``atom_style bpm/sphere`` (spheres with an orientation quaternion), read
  from a data file written by rank 0 (LAMMPS reads data files on rank 0
  only); diameter 2 R and density rho give m = rho 4/3 pi R^3, and
  ``fix nve/bpm/sphere`` integrates with I = 2/5 m R^2 (velocity Verlet).
* ``bond_style bpm/rotational break no smooth no`` with one bond type whose
  coefficients are, in the source's order (src/BPM/bond_bpm_rotational.cpp,
  ``coeff``): Kr Ks Kt Kb Fcr Fcs Tct Tcb gn gs gr gt. The law is
  total-form: F_r = Kr (r - r0) and the shear force Ks r gamma (gamma the
  bond's angle from its reference direction) are forces per length [N/m];
  the twist and bending torques Kt psi and Kb theta are torques per radian
  [N m/rad]. So Kr = kn = E A / l, Ks = ks = G A / l, Kt = ktw = G J / l,
  Kb = kr = E I / l. The damping coefficients gn gs gr gt are 0. The
  critical forces and torques (Fcr Fcs Tct Tcb) are 1e3 (N, N m): with
  ``break no`` a bond reaching them stops the run with an error, and
  max(1, Fcr / Kr) scales the bonds' ghost cut-off estimate
  (``max_stretch``, src/BPM/bond_bpm.cpp), so huge values would inflate
  it; 1e3 is many orders above the bonds' loads (~1e-2 N) and leaves the
  estimate at its floor. ``break no`` also allows ``newton on`` (the
  default). The law is total-form where viscobond's is incremental; for
  the benchmark's small rotations they agree to a few 1e-6 in the energy.
* ``special_bonds lj 0 1 1 coul 1 1 1`` (BPM's requirement),
  ``comm_modify vel yes cutoff 4e-3`` (ghosts carry velocities, as
  bpm/rotational requires, and reach every bonded partner), ``pair_style
  zero`` with a cut-off of 1e-3 m, half the spacing, so the neighbour list
  is empty and nothing but the bonds acts (no contacts).
* No gravity, no damping, ``timestep 1e-7``.
* Every rank calls ``lmp.finalize()`` (MPI_Finalize) at the end: the
  ``lammps`` module does not, and a rank that exits without it makes the
  wheel's mpiexec (hydra) kill the others, silently and with exit status 0.

The steps run in ``repeats`` chunks (``run N pre no post no``), each timed
on rank 0 after an untimed ``run 0`` setup. The kinetic energy is
reported twice: ``kinetic_energy`` of velocity Verlet's full-step v(N), w(N),
and ``kinetic_energy_half`` of v(N) - F(N) dt / (2 m), w(N) - T(N) dt / (2 I),
the leapfrog half-step values viscobond and YADE report.
"""

from __future__ import annotations

import ctypes
import json
import os
import sys
import time


def open_lammps(args=("-log", "none", "-nocite")):
    """A ``lammps.lammps`` instance, loading the mpich wheel's libmpi first."""
    for name in ("libmpi.so.12", "libmpi.so"):
        path = os.path.join(sys.prefix, "lib", name)
        if os.path.exists(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            break
    try:
        import lammps
    except ImportError as error:
        raise RuntimeError("the lammps module is not installed: pip install lammps mpich") \
            from error
    return lammps.lammps(cmdargs=list(args))


def write_data(path, scene):
    """Write the block as a LAMMPS data file for atom_style bpm/sphere."""
    import numpy as np

    x, v, pairs = scene["positions"], scene["velocities"], scene["pairs"]
    r = float(scene["radius"])
    lo, hi = x.min(0) - 2 * r, x.max(0) + 2 * r
    n = len(x)
    ids = np.arange(1, n + 1)
    with open(path, "w") as f:
        f.write("viscobond benchmark block\n\n")
        f.write(f"{n} atoms\n1 atom types\n{len(pairs)} bonds\n1 bond types\n\n")
        for k, axis in enumerate("xyz"):
            f.write(f"{float(lo[k])!r} {float(hi[k])!r} {axis}lo {axis}hi\n")
        f.write("\nAtoms # bpm/sphere\n\n")
        # atom-ID molecule-ID atom-type diameter density x y z
        atoms = np.column_stack([ids, np.zeros(n), np.ones(n), np.full(n, 2 * r),
                                 np.full(n, float(scene["density"])), x])
        np.savetxt(f, atoms, fmt=["%d", "%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g",
                                  "%.17g"])
        f.write("\nVelocities\n\n")
        np.savetxt(f, np.column_stack([ids, v, np.zeros((n, 3))]),
                   fmt=["%d"] + ["%.17g"] * 6)
        f.write("\nBonds\n\n")
        np.savetxt(f, np.column_stack([np.arange(1, len(pairs) + 1), np.ones(len(pairs)),
                                       pairs + 1]), fmt="%d")


def _gather(lmp, name):
    import numpy as np

    n = lmp.get_natoms()
    return np.ctypeslib.as_array(lmp.gather_atoms(name, 1, 3)).reshape(n, 3).copy()


def main(argv):
    import numpy as np

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    repeats = int(argv[3]) if len(argv) > 3 else 1
    scene = dict(np.load(scene_path))
    lmp = open_lammps()
    rank, size = lmp.extract_setting("world_rank"), lmp.extract_setting("world_size")
    data_path = os.path.join(os.path.dirname(os.path.abspath(out_path)), "block.data")
    if rank == 0:
        write_data(data_path, scene)
    start = time.perf_counter()
    strength = 1e3
    lmp.commands_list([
        "units si",
        "atom_style bpm/sphere",
        "boundary f f f",
        "comm_modify vel yes cutoff 4e-3",
        f"read_data {data_path}",
        "special_bonds lj 0 1 1 coul 1 1 1",
        "pair_style zero 1e-3",
        "pair_coeff * *",
        "neighbor 1e-4 bin",
        "neigh_modify binsize 2e-3",
        "bond_style bpm/rotational break no smooth no",
        "bond_coeff 1 {kn!r} {ks!r} {ktw!r} {kr!r} {s} {s} {s} {s} 0 0 0 0".format(
            s=strength, **{k: float(scene[k]) for k in ("kn", "ks", "ktw", "kr")}),
        "fix integrate all nve/bpm/sphere",
        f"timestep {float(scene['dt'])!r}",
        "thermo 0",
        "run 0 post no",
    ])
    setup = time.perf_counter() - start
    chunks = [steps // repeats + (k < steps % repeats) for k in range(repeats)]
    walls, cpus = [], []
    for chunk in chunks:
        start, cpu = time.perf_counter(), time.process_time()
        lmp.command(f"run {chunk} pre no post no")
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    run = dict(scene=scene, steps=steps, chunks=chunks, walls=walls, cpus=cpus, setup=setup,
               size=size,
               v=_gather(lmp, "v"), w=_gather(lmp, "omega"), f=_gather(lmp, "f"),
               t=_gather(lmp, "torque"), nbonds=int(lmp.extract_global("nbonds")),
               natoms=lmp.get_natoms(), version=lmp.version())
    if rank == 0:
        _write(out_path, run)
    # every rank finalises MPI: a rank that exits without it makes mpiexec kill the others
    lmp.finalize()


def _write(out_path, run):
    """Rank 0: write what :func:`main` gathered in ``run`` as JSON."""
    import numpy as np

    scene, steps, chunks, walls = run["scene"], run["steps"], run["chunks"], run["walls"]
    v, w, f, t, nbonds = run["v"], run["w"], run["f"], run["t"], run["nbonds"]
    m, inertia, dt = float(scene["mass"]), float(scene["inertia"]), float(scene["dt"])

    def energy(v, w):
        return float(0.5 * m * np.sum(v**2) + 0.5 * inertia * np.sum(w**2))

    per_step = [wall / c for wall, c in zip(walls, chunks) if c]
    wall = float(np.median(per_step) * steps) if per_step else 0.0
    try:
        from importlib.metadata import version as package_version
        wheel = package_version("lammps")
    except Exception:
        wheel = "unknown"
    result = dict(peer="lammps", version=f"LAMMPS {run['version']} (PyPI lammps {wheel})",
                  particles=int(run["natoms"]), bonds=nbonds, steps=steps, ranks=run["size"],
                  wall_s=wall, chunk_wall_s=walls, chunk_cpu_s=run["cpus"], setup_s=run["setup"],
                  bond_updates_per_s=nbonds * steps / wall if wall > 0 else float("nan"),
                  kinetic_energy=energy(v, w),
                  kinetic_energy_half=energy(v - 0.5 * dt / m * f, w - 0.5 * dt / inertia * t))
    with open(out_path, "w") as out:
        json.dump(result, out, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
