"""Peer codes for the bonded-block benchmark (issue 7): the scene, and drivers
that run it in YADE and LAMMPS.

The benchmark scene is a simple-cubic block of n x n x n touching spheres
(R = 1e-3 m, spacing 2e-3 m, rho = 2500 kg/m^3), bonded to their nearest
neighbours only (3 n^2 (n - 1) bonds; 78,300 for n = 30) by elastic beams of
radius R_b = 0.5 R (E = 1e8 Pa, nu = 0.3, G = E / (2 (1 + nu))) whose
stiffnesses are those of a beam of the centre distance l = 2e-3 m::

    kn = E A / l,  ks = G A / l,  kr (bending) = E I / l,  ktw (twist) = G J / l
    A = pi R_b^2,  I = pi R_b^4 / 4,  J = 2 I

The spheres start with random velocities of magnitude 0.01 m/s in random
directions and no angular velocity; there is no gravity, no damping, no
contact and no breakage, and dt = 1e-7 s. The kinetic energy after a number
of steps (translational plus rotational, sum 1/2 m v^2 + 1/2 I w^2 with
I = 2/5 m R^2) is the quantity the codes are compared on.

Each peer runs in a subprocess on the scene written to a temporary ``.npz``
file (``yade_block.py`` under ``yade -jN -n -x``; ``lammps_block.py`` under
the PyPI ``lammps`` module, through ``mpiexec -np N`` of the PyPI ``mpich``
wheel for N > 1 ranks), which writes a JSON file of results. Neither peer is
a dependency of viscobond: :func:`available` says which are installed.

Velocities are compared at the half step. viscobond and YADE integrate with
the kick-drift leapfrog, so their velocities after N steps are v(N - 1/2);
LAMMPS's velocity Verlet ends a run with full-step v(N), and its driver also
reports ``kinetic_energy_half``, the energy of v(N) - F(N) dt / (2 m) (and
likewise for w), which is leapfrog's v(N - 1/2) exactly. Because the bonds
start unstressed (F(0) = 0) the three integrators follow the same positions.

Timing: a driver first builds the scene (not timed), then runs the steps in
``repeats`` chunks, each timed separately; ``wall_s`` is the median chunk's
time scaled to ``steps`` steps, ``bond_updates_per_s`` = bonds * steps /
wall_s, and ``chunk_wall_s`` lists the chunks' times.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

#: The scene's scalars (SI units).
RADIUS = 1e-3
SPACING = 2e-3
BOND_RATIO = 0.5
YOUNG = 1e8
POISSON = 0.3
DENSITY = 2500.0
DT = 1e-7
SPEED = 0.01


def block(n, seed=0):
    """The benchmark scene: an n x n x n simple-cubic block of bonded spheres.

    Parameters
    ----------
    n : int
        Spheres along each edge (n >= 1).
    seed : int
        Seed of ``np.random.default_rng`` for the velocity directions.

    Returns
    -------
    dict
        ``positions`` (N, 3) [m], sphere ``index = (i n + j) n + k`` of grid
        point (i, j, k) at ``spacing * (i, j, k)``; ``velocities`` (N, 3)
        [m/s], normalised standard normals times 0.01; ``pairs`` (nb, 2)
        int64 nearest-neighbour pairs, i < j, sorted lexicographically; the
        scalars ``n``, ``radius``, ``spacing``, ``bond_radius``, ``young``,
        ``poisson``, ``shear`` (G), ``density``, ``dt``, ``length`` (l), the
        particle ``mass`` and ``inertia``, and the bond stiffnesses ``kn``,
        ``ks`` [N/m], ``kr`` (bending), ``ktw`` (twist) [N m/rad].

    Examples
    --------
    >>> b = block(3)
    >>> b["positions"].shape, b["pairs"].shape
    ((27, 3), (54, 2))
    >>> bool(np.allclose(np.linalg.norm(b["velocities"], axis=1), 0.01))
    True
    """
    n = int(n)
    if n < 1:
        raise ValueError(f"block: n must be >= 1, got {n}")
    grid = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), -1).reshape(-1, 3)
    positions = SPACING * grid.astype(np.float64)
    index = np.arange(n**3).reshape(n, n, n)
    pairs = []
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, n - 1), slice(1, n)
        pairs.append(np.stack([index[tuple(lo)].ravel(), index[tuple(hi)].ravel()], 1))
    pairs = np.concatenate(pairs).astype(np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    rng = np.random.default_rng(seed)
    directions = rng.standard_normal((n**3, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    rb = BOND_RATIO * RADIUS
    area = np.pi * rb**2
    bend = np.pi * rb**4 / 4
    twist = 2 * bend
    shear = YOUNG / (2 * (1 + POISSON))
    length = SPACING
    mass = DENSITY * 4.0 / 3.0 * np.pi * RADIUS**3
    return dict(positions=positions, velocities=SPEED * directions, pairs=pairs, n=n,
                radius=RADIUS, spacing=SPACING, bond_radius=rb, young=YOUNG, poisson=POISSON,
                shear=shear, density=DENSITY, dt=DT, length=length, mass=mass,
                inertia=0.4 * mass * RADIUS**2, kn=YOUNG * area / length,
                ks=shear * area / length, kr=YOUNG * bend / length, ktw=shear * twist / length)


def kinetic_energy(velocities, angular_velocities, mass, inertia):
    """sum 1/2 m v^2 + 1/2 I w^2 [J] of equal spheres."""
    return float(0.5 * mass * np.sum(np.asarray(velocities) ** 2)
                 + 0.5 * inertia * np.sum(np.asarray(angular_velocities) ** 2))


# -- what is installed ---------------------------------------------------------

def _yade():
    return shutil.which("yade")


def _mpiexec():
    """mpiexec of the PyPI mpich wheel (next to the Python running this), or on PATH."""
    local = Path(sys.executable).parent / "mpiexec"
    return str(local) if local.exists() else shutil.which("mpiexec")


_LAMMPS_PROBE = """
import sys
sys.path.insert(0, {here!r})
from lammps_block import open_lammps
lmp = open_lammps()
print(lmp.version())
lmp.finalize()
"""


def _lammps_version():
    try:
        out = subprocess.run([sys.executable, "-c", _LAMMPS_PROBE.format(here=str(HERE))],
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip().splitlines()[-1] if out.returncode == 0 and out.stdout else None


def available():
    """Which peers can run here: ``{"yade": bool, "lammps": bool}``.

    ``yade`` is True when a ``yade`` executable is on PATH; ``lammps`` when
    ``import lammps`` works in this Python and creates an instance (checked
    in a subprocess, which also loads the mpich wheel's libmpi).
    """
    return {"yade": _yade() is not None, "lammps": _lammps_version() is not None}


# -- drivers -------------------------------------------------------------------

def _run(command, scene, steps, repeats, env=None, timeout=None, extra=()):
    with tempfile.TemporaryDirectory(prefix="viscobond-peer-") as tmp:
        scene_path, out_path = Path(tmp) / "block.npz", Path(tmp) / "out.json"
        np.savez(scene_path, **scene)
        args = [*command, str(scene_path), str(out_path), str(int(steps)), str(int(repeats)),
                *extra]
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout,
                              cwd=tmp)
        if proc.returncode != 0 or not out_path.exists():
            raise RuntimeError(f"{' '.join(args)} failed with exit status {proc.returncode}:\n"
                               f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
        result = json.loads(out_path.read_text())
    result["log"] = proc.stdout[-2000:]
    return result


def _repeats(steps, repeats):
    """Chunks to time: 1 to ``steps`` of them."""
    return max(1, min(int(repeats), int(steps)))


def run_yade(n, steps, seed=0, threads=1, repeats=3, start="rest", timeout=None):
    """Run the block in YADE: ``yade -jTHREADS -n -x yade_block.py IN OUT steps repeats
    start``.

    Parameters
    ----------
    n, seed : as for :func:`block`
    steps : int
        Steps to run (in ``repeats`` timed chunks, see the module docstring).
    threads : int
        OpenMP threads of YADE (``-j``).
    start : {"rest", "native"}
        "rest" (default) starts YADE as viscobond and LAMMPS start: bonds
        unstressed at the initial positions. "native" sets the velocities
        at once: YADE then takes them for v(-1/2), and its velocity-based
        shear increment of the first step, (v2 - v1)_t dt, stresses every
        bond before anything moved (0.5 % in the kinetic energy of a 5^3
        block after 50 steps). See yade_block.py.

    Returns
    -------
    dict
        ``peer``, ``version``, ``particles``, ``bonds``, ``steps``, ``threads``,
        ``wall_s``, ``chunk_wall_s``, ``chunk_cpu_s``, ``bond_updates_per_s``,
        ``kinetic_energy``
        (of YADE's half-step velocities), ``interactions`` (all interactions
        YADE holds: equal to ``bonds``), ``setup_s`` and ``log``.

    Raises
    ------
    RuntimeError
        If ``yade`` is not on PATH, or the run fails.
    """
    yade = _yade()
    if yade is None:
        raise RuntimeError("YADE is not installed (no 'yade' on PATH); on Debian or Ubuntu: "
                           "apt-get install yade")
    command = [yade, f"-j{int(threads)}", "-n", "-x", str(HERE / "yade_block.py")]
    env = dict(os.environ, OMP_NUM_THREADS=str(int(threads)))
    if start not in ("rest", "native"):
        raise ValueError(f"run_yade: start must be 'rest' or 'native', got {start!r}")
    result = _run(command, block(n, seed), steps, _repeats(steps, repeats), env=env,
                  timeout=timeout, extra=(start,))
    result["threads"] = int(threads)
    return result


def run_lammps(n, steps, seed=0, ranks=1, repeats=3, timeout=None):
    """Run the block in LAMMPS (PyPI ``lammps`` module): ``python lammps_block.py IN OUT
    steps repeats``, under ``mpiexec -np RANKS`` (the mpich wheel's) when ranks > 1.

    Parameters
    ----------
    n, seed : as for :func:`block`
    steps : int
        Steps to run (in ``repeats`` timed chunks, see the module docstring).
    ranks : int
        MPI ranks (one OpenMP thread each).

    Returns
    -------
    dict
        As :func:`run_yade` (``ranks`` for ``threads``), with
        ``kinetic_energy`` of LAMMPS's full-step velocities and
        ``kinetic_energy_half`` of the half-step ones (compare those with
        viscobond and YADE).

    Raises
    ------
    RuntimeError
        If the ``lammps`` module cannot be imported and started, or the run fails.
    """
    if _lammps_version() is None:
        raise RuntimeError("LAMMPS is not installed for this Python: pip install lammps mpich "
                           "(the PyPI wheels)")
    command = [sys.executable, str(HERE / "lammps_block.py")]
    if int(ranks) > 1:
        mpiexec = _mpiexec()
        if mpiexec is None:
            raise RuntimeError("no mpiexec found for a multi-rank LAMMPS run: pip install mpich")
        command = [mpiexec, "-np", str(int(ranks)), *command]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    result = _run(command, block(n, seed), steps, _repeats(steps, repeats), env=env,
                  timeout=timeout)
    result["ranks"] = int(ranks)
    return result


def viscobond_scene(n, seed=0, law=None, shuffle=None):
    """The block as a viscobond Scene (bonds with ``length="centre"``, the
    ``Elastic`` law unless ``law`` is given, no breakage, no damping).
    ``shuffle`` (a seed): the same block with its particles and its bonds
    each in a random order (the physics unchanged, memory order lost)."""
    from viscobond.components import Bonds, Particles
    from viscobond.engine import Scene, default_pipeline
    from viscobond.systems.bond_laws import Elastic

    b = block(n, seed)
    positions, velocities, pairs = b["positions"], b["velocities"], b["pairs"]
    if shuffle is not None:
        rng = np.random.default_rng(shuffle)
        order = rng.permutation(len(positions))  # new particle k is old order[k]
        positions, velocities = positions[order], velocities[order]
        pairs = np.argsort(order)[pairs][rng.permutation(len(pairs))]
    particles = Particles()
    particles.add(position=positions, radius=b["radius"], density=b["density"],
                  velocity=velocities)
    bonds = Bonds.from_pairs(particles, pairs, radius_ratio=BOND_RATIO, young=b["young"],
                             poisson=b["poisson"], length="centre")
    scene = Scene(particles, bonds, seed=seed)
    scene.pipeline = default_pipeline(scene, law=Elastic() if law is None else law,
                                      breakage=False)
    return scene


def run_viscobond(n, steps, seed=0, law=None, repeats=3):
    """Run the block in viscobond in this process, timed as the peers are.

    A ``run(steps=0)`` first does the setup untimed: the pipeline check and
    the check that dt is not certainly unstable (about 1 CPU-second at 30^3,
    which ``insist=True`` then spares each timed chunk). The first chunk
    also compiles or loads the numba kernels; the median leaves that out
    when repeats >= 3.

    Returns
    -------
    dict
        ``peer``, ``version``, ``particles``, ``bonds``, ``steps``, ``wall_s``,
        ``chunk_wall_s``, ``chunk_cpu_s``, ``bond_updates_per_s``, ``kinetic_energy``.
    """
    import time

    scene = viscobond_scene(n, seed, law)
    p = scene.particles
    scene.run(steps=0, dt=DT, progress=False)  # setup: the pipeline and dt checks
    repeats = _repeats(steps, repeats)
    chunks = [steps // repeats + (k < steps % repeats) for k in range(repeats)]
    walls, cpus = [], []
    for chunk in chunks:
        start, cpu = time.perf_counter(), time.process_time()
        scene.run(steps=chunk, dt=DT, progress=False, insist=True)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    wall = _median_wall(walls, chunks, steps)
    return dict(peer="viscobond", version=_viscobond_version(), particles=len(p),
                bonds=len(scene.bonds), steps=int(steps), wall_s=wall, chunk_wall_s=walls,
                chunk_cpu_s=cpus,
                bond_updates_per_s=len(scene.bonds) * steps / wall if wall > 0 else float("nan"),
                kinetic_energy=kinetic_energy(p.velocity, p.angular_velocity, p.mass[0],
                                              p.inertia[0]))


def _median_wall(walls, chunks, steps):
    """The median chunk's time per step, times ``steps``."""
    per_step = [w / c for w, c in zip(walls, chunks) if c]
    return float(np.median(per_step) * steps) if per_step else 0.0


def _viscobond_version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("viscobond")
    except PackageNotFoundError:
        return "unknown"
