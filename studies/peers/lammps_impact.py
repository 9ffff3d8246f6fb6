"""LAMMPS driver of the impact (see ``studies.peers.impact``).

Run as ``python lammps_impact.py IN.npz OUT.json steps [samples]`` with the
PyPI ``lammps`` module (under ``mpiexec -np N`` for N ranks). IN.npz is
``studies.peers.impact()``.

The scene in LAMMPS (``units si``, ``boundary m m m``):

* ``atom_style bpm/sphere`` read from a data file that rank 0 writes (LAMMPS
  reads it on rank 0; its include files too):
  per-atom diameter 2 r and density rho (m = rho 4/3 pi r^3, I = 2/5 m r^2),
  every atom at the scene's velocity, ``fix nve/bpm/sphere`` (velocity
  Verlet; with no force at the start the positions follow leapfrog's).
* ``bond_style bpm/rotational break yes smooth no``, one bond type per bond
  (``bond_coeff`` commands from an included file): Kr = kn, Ks = ks, Kt = ktw, Kb = kr, the
  beam values of the bond's radius and surface length (viscobond's elastic
  bond: LAMMPS has no Maxwell bond, so its bonds do not relax), no bond
  damping, and the critical loads Fcr = sigma_max A, Fcs = tau_max A,
  Tct = tau_max J / R_b, Tcb = sigma_max I / R_b. LAMMPS breaks a bond when
  Fr / Fcr + |Fs| / Fcs + |Tt| / Tct + |Tb| / Tcb >= 1 (Fr > 0 in tension),
  the sum of all four loads: viscobond's criterion is max(Fr / Fcr + |Tb| /
  Tcb, |Fs| / Fcs + |Tt| / Tct) >= 1 (the same terms, the tensile and shear
  stresses apart), so LAMMPS breaks bonds that viscobond keeps. A broken
  bond is deleted and its pair joins the neighbour lists (``newton on off``,
  ``special_bonds lj 0 1 1 coul 1 1 1``, as BPM requires).
* Contacts: ``pair_style granular`` and, for the wall z = 0, ``fix
  wall/gran granular`` with the same model: ``hertz/material`` E nu (E* and
  R* as viscobond's, the wall rigid and of the particles' material),
  ``tangential mindlin/force NULL x mu`` (k_t = 8 G* a, the spring summed
  as force increments, as viscobond's), ``damping tsuji`` with the
  restitution ``lammps_restitution`` whose Tsuji factor alpha gives
  viscobond's normal dashpot (alpha sqrt(m* 4/3 E* a) = c sqrt(m* 2 E* a)),
  x = ``lammps_tangential_damping`` for viscobond's tangential dashpot, and
  ``limit_damping`` (no attraction, as viscobond's max(0, ...)).
* dt = 3.32e-7 s, no gravity or damping; neighbour skin a fifth of the
  smallest radius (viscobond's default).
* Every rank calls ``lmp.finalize()`` at the end (see lammps_block.py).

The steps run in ``samples`` chunks (``run N pre no post no``), each timed
on rank 0; after each (untimed) the bonds left (``gather_bonds``) and, by
``common.contact_counts``, the contacts are counted.
"""

from __future__ import annotations

import json
import os
import sys


def write_data(path, scene):
    """Write the impact as a LAMMPS data file for atom_style bpm/sphere,
    one bond type per bond with its coefficients."""
    import numpy as np

    x, r, pairs = scene["positions"], scene["radius"], scene["pairs"]
    v = np.tile(scene["velocity"], (len(x), 1))
    lo, hi = x.min(0) - 2 * r.max(), x.max(0) + 2 * r.max()
    lo[2] = min(lo[2], float(scene["wall_point"][2]) - r.max())
    n, nb = len(x), len(pairs)
    ids = np.arange(1, n + 1)
    with open(path, "w") as f:
        f.write("viscobond benchmark impact\n\n")
        f.write(f"{n} atoms\n1 atom types\n{nb} bonds\n{nb} bond types\n\n")
        for k, axis in enumerate("xyz"):
            f.write(f"{float(lo[k])!r} {float(hi[k])!r} {axis}lo {axis}hi\n")
        f.write("\nAtoms # bpm/sphere\n\n")
        atoms = np.column_stack([ids, np.zeros(n), np.ones(n), 2 * r,
                                 np.full(n, float(scene["density"])), x])
        np.savetxt(f, atoms, fmt=["%d", "%d", "%d"] + ["%.17g"] * 5)
        f.write("\nVelocities\n\n")
        np.savetxt(f, np.column_stack([ids, v, np.zeros((n, 3))]), fmt=["%d"] + ["%.17g"] * 6)
        f.write("\nBonds\n\n")
        np.savetxt(f, np.column_stack([np.arange(1, nb + 1), np.arange(1, nb + 1), pairs + 1]),
                   fmt="%d")


def write_coefficients(path, scene):
    """Write one ``bond_coeff`` command per bond type (= bond) into ``path``
    (an input file to ``include``; the bond style needs the box, so the data
    file cannot carry them): Kr Ks Kt Kb Fcr Fcs Tct Tcb gn gs gr gt."""
    import numpy as np

    nb = len(scene["pairs"])
    zero = np.zeros(nb)
    coeffs = np.column_stack([np.arange(1, nb + 1), scene["kn"], scene["ks"], scene["ktw"],
                              scene["kr"], scene["fcr"], scene["fcs"], scene["tct"],
                              scene["tcb"], zero, zero, zero, zero])
    with open(path, "w") as f:
        np.savetxt(f, coeffs, fmt=["bond_coeff %d"] + ["%.17g"] * 12)


def granular_model(scene):
    """The granular model words shared by pair granular and fix wall/gran."""
    return ("hertz/material {E!r} {e!r} {nu!r} tangential mindlin/force NULL {x!r} {mu!r} "
            "damping tsuji limit_damping").format(
        E=float(scene["young"]), e=float(scene["lammps_restitution"]),
        nu=float(scene["poisson"]), x=float(scene["lammps_tangential_damping"]),
        mu=float(scene["friction"]))


def commands(scene, data_path, coefficients_path):
    """The LAMMPS input that builds the impact (a list of commands)."""
    r = scene["radius"]
    normal = [float(c) for c in scene["wall_normal"]]
    if normal != [0.0, 0.0, 1.0]:
        raise ValueError(f"lammps_impact: the wall must be z = const, normal +z, got {normal}")
    model = granular_model(scene)
    cutoff = 2.5 * float(scene["distance_init"].max())
    return [
        "units si",
        "atom_style bpm/sphere",
        "boundary m m m",
        "newton on off",
        f"comm_modify vel yes cutoff {cutoff!r}",
        f"read_data {data_path}",
        "bond_style bpm/rotational break yes smooth no",
        f"include {coefficients_path}",
        "special_bonds lj 0 1 1 coul 1 1 1",
        "pair_style granular",
        f"pair_coeff * * {model}",
        f"neighbor {0.2 * float(r.min())!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        "fix integrate all nve/bpm/sphere",
        f"fix wall all wall/gran granular {model} zplane {float(scene['wall_point'][2])!r} NULL",
        f"timestep {float(scene['dt'])!r}",
        "thermo 0",
        "run 0 post no",
    ]


def intact_pairs(lmp):
    """(nb, 2) zero-based atom pairs of the bonds LAMMPS still holds."""
    import numpy as np

    count, data = lmp.gather_bonds()
    bonds = np.ctypeslib.as_array(data).reshape(-1, 3)[:count]
    pairs = np.sort(bonds[bonds[:, 0] > 0][:, 1:] - 1, axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else pairs.reshape(0, 2)


def main(argv):
    import time

    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import common
    from lammps_block import _gather, open_lammps

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    samples = int(argv[3]) if len(argv) > 3 else 1
    scene = dict(np.load(scene_path))
    lmp = open_lammps()
    rank, size = lmp.extract_setting("world_rank"), lmp.extract_setting("world_size")
    folder = os.path.dirname(os.path.abspath(out_path))
    data_path = os.path.join(folder, "impact.data")
    coefficients_path = os.path.join(folder, "impact.coeffs")
    if rank == 0:
        write_data(data_path, scene)
        write_coefficients(coefficients_path, scene)
    start = time.perf_counter()
    lmp.commands_list(commands(scene, data_path, coefficients_path))
    setup = time.perf_counter() - start
    nbonds = len(scene["pairs"])
    out = {"broken_samples": [], "contact_samples": [], "wall_contact_samples": []}

    def sample(_):
        pairs = intact_pairs(lmp)  # collective: every rank calls it
        x = _gather(lmp, "x")
        contacts, walls = common.contact_counts(x, scene["radius"], pairs, scene["wall_point"],
                                                scene["wall_normal"])
        out["broken_samples"].append(nbonds - len(pairs))
        out["contact_samples"].append(contacts)
        out["wall_contact_samples"].append(walls)

    sizes = common.chunks(steps, samples)
    walls, cpus = common.timed(lambda n: lmp.command(f"run {n} pre no post no"), sizes, sample)
    v, w = _gather(lmp, "v"), _gather(lmp, "omega")
    m = np.asarray(scene["mass"])
    if rank == 0:
        try:
            from importlib.metadata import version as package_version
            wheel = package_version("lammps")
        except Exception:
            wheel = "unknown"
        wall_s = float(sum(walls))
        result = dict(peer="lammps", version=f"LAMMPS {lmp.version()} (PyPI lammps {wheel})",
                      particles=int(lmp.get_natoms()), bonds=nbonds, steps=steps, ranks=size,
                      wall_s=wall_s, step_s=wall_s / steps if steps else float("nan"),
                      chunk_steps=sizes, chunk_wall_s=walls, chunk_cpu_s=cpus, setup_s=setup,
                      broken=out["broken_samples"][-1],
                      kinetic_energy=common.kinetic_energy(m, scene["inertia"], v, w), **out)
        with open(out_path, "w") as f:
            json.dump(result, f, indent=1)
    lmp.finalize()


if __name__ == "__main__":
    main(sys.argv[1:])
