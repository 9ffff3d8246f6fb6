"""Peer codes for the benchmark: its scenes, and drivers that run them in YADE
and LAMMPS: the bonded block (issue 7; below), the cantilever chain
(:func:`chain`, yade_chain.py, lammps_chain.py) and the impact
(:func:`impact`, yade_impact.py, lammps_impact.py), with their viscobond
scenes and runners (:func:`viscobond_chain`, :func:`viscobond_impact`,
:func:`viscobond_pair`, ``run_viscobond_*``) that time them as the drivers
do; common.py holds what the drivers share (numpy only).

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
import time
from pathlib import Path

import numpy as np

from viscobond.studies.peers import common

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


# -- the cantilever chain -------------------------------------------------------

#: The chain of README.md's "A first script" (SI units): CHAIN_SPHERES
#: touching spheres of the block's radius, spacing and material along x,
#: sphere 0 clamped, a PointLoad CHAIN_LOAD on the last one, Cundall damping
#: CHAIN_DAMPING, Maxwell bonds of viscosity CHAIN_VISCOSITY, dt = DT.
CHAIN_SPHERES = 5
CHAIN_LOAD = (0.0, 1e-3, 0.0)
CHAIN_DAMPING = 0.3
CHAIN_VISCOSITY = 1e3
CHAIN_STEPS = 100_000


def _beam(young, poisson, rb, length):
    """Beam stiffnesses of bonds of radius ``rb`` and length ``length``:
    (kn, ks, kr, ktw) = (E A, G A, E I, G J) / length, arrays or floats."""
    area = np.pi * rb**2
    bend = 0.25 * np.pi * rb**4
    shear = young / (2 * (1 + poisson))
    return young * area / length, shear * area / length, young * bend / length, \
        shear * 2 * bend / length


def chain(damping=CHAIN_DAMPING):
    """The cantilever chain, as the peers get it (elastic bonds).

    Spheres k = 0..4 at (2e-3 k, 0, 0) [m], R = 1e-3 m, rho = 2500 kg/m^3;
    bonds (k, k + 1) of radius R_b = 0.5 R with the stiffnesses of
    viscobond's bond of surface length (``Bonds`` default, SPEC.md)
    L_init = 2e-3 - 2 sqrt(R^2 - R_b^2) = 2.68e-4 m: kn = E A / L_init,
    ks = G A / L_init, kr = E I / L_init, ktw = G J / L_init (E = 1e8 Pa,
    nu = 0.3). Sphere ``clamped`` (0) has its translation and rotation
    fixed, sphere ``tip`` (4) carries ``load`` [N]; Cundall's local
    ``damping``; dt = 1e-7 s; no gravity, contact or breakage.

    >>> c = chain()
    >>> c["positions"].shape, c["pairs"].tolist()
    ((5, 3), [[0, 1], [1, 2], [2, 3], [3, 4]])
    >>> round(float(c["length"]) * 1e6, 3)  # L_init [um]
    267.949
    """
    n = CHAIN_SPHERES
    positions = np.zeros((n, 3))
    positions[:, 0] = SPACING * np.arange(n)
    rb = BOND_RATIO * RADIUS
    length = SPACING - 2 * np.sqrt(RADIUS**2 - rb**2)
    kn, ks, kr, ktw = _beam(YOUNG, POISSON, rb, length)
    mass = DENSITY * 4.0 / 3.0 * np.pi * RADIUS**3
    return dict(positions=positions, pairs=np.c_[np.arange(n - 1), np.arange(1, n)],
                radius=RADIUS, bond_radius=rb, length=length, distance=SPACING, young=YOUNG,
                poisson=POISSON, shear=YOUNG / (2 * (1 + POISSON)), density=DENSITY, mass=mass,
                inertia=0.4 * mass * RADIUS**2, kn=kn, ks=ks, kr=kr, ktw=ktw,
                load=np.array(CHAIN_LOAD), tip=n - 1, clamped=0, damping=float(damping), dt=DT)


def chain_static_deflection():
    """The closed-form elastic tip deflection of the chain along the load [m]
    (:func:`viscobond.studies.cantilever.static_deflection`)."""
    from viscobond.studies.cantilever import static_deflection

    return static_deflection(CHAIN_SPHERES - 1, float(np.linalg.norm(CHAIN_LOAD)),
                             radius=RADIUS, radius_ratio=BOND_RATIO, young=YOUNG,
                             poisson=POISSON, density=DENSITY)


# -- the impact ---------------------------------------------------------------------

#: The impact's geometry (a copy of the benchmark's shared/bench/impact_scene.npz):
#: ``position`` (n, 3), ``radius`` (n,), ``bond_i``, ``bond_j``, ``bond_radius``,
#: ``length_init`` (nb,) (the bonds' surface lengths), SI units.
IMPACT_SCENE = HERE / "impact_scene.npz"
#: The impact's material and loading (SI units).
IMPACT = dict(density=2600.0, young=5e8, poisson=0.25, viscosity=5e5, strength=3e6,
              velocity=(0.0, 0.0, -5.0), restitution=0.5, friction=0.5, dt=3.32e-7,
              steps=1806, wall_point=(0.0, 0.0, 0.0), wall_normal=(0.0, 0.0, 1.0))


def _tsuji_restitution(alpha):
    """The restitution e whose Tsuji damping factor in LAMMPS (the sixth-order
    polynomial alpha(e) of src/GRANULAR, decreasing from 1.2728 at e = 0 to 0
    at e = 1) is ``alpha``: bisection."""
    poly = np.polynomial.Polynomial([1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022, 4.8218])
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if poly(mid) > alpha else (lo, mid)
    return 0.5 * (lo + hi)


def _closed_form_restitution(damping):
    """The restitution e of YADE's (Tsuji's) closed form
    c = 2 sqrt(5/6) (-ln e) / sqrt(ln^2 e + pi^2) for the factor ``damping``."""
    y = damping / (2 * np.sqrt(5 / 6))
    return float(np.exp(-np.pi * y / np.sqrt(1 - y * y)))


def _yade_wall(young, poisson):
    """(E_w, nu_w) of a wall material that makes YADE's Hertz-Mindlin wall
    contact viscobond's. YADE takes the wall for a sphere of the particle's
    radius (R* = r / 2) and mixes E* = E E_w / ((1 - nu_w^2) E + (1 - nu^2) E_w),
    G = (G + G_w) / 2, nu = (nu + nu_w) / 2; viscobond's wall is rigid and of
    the particles' material (R* = r, E* = E / (2 (1 - nu^2)), G* = G / (2 (2 - nu))).
    Equal normal and shear stiffness need E*_YADE = sqrt 2 E* and
    G_YADE / (2 - nu_YADE) = sqrt 2 G / (2 - nu) (solved for nu_w < 0.5;
    where there is no root, only the normal stiffness is matched, nu_w = nu)."""
    from scipy.optimize import brentq

    s = np.sqrt(2.0)
    ratio = lambda w: s * (1 - w * w) / ((2 - s) * (1 - poisson**2))  # E_w / E, normal matched
    shear = lambda w: ((1 + ratio(w) * (1 + poisson) / (1 + w)) / 2
                       - s * (2 - (poisson + w) / 2) / (2 - poisson))
    hi = 0.5 - 1e-9
    if shear(-0.99) * shear(hi) < 0:
        w = brentq(shear, -0.99, hi, xtol=1e-14)
    else:
        w = poisson
    return float(ratio(w) * young), float(w)


def impact(path=IMPACT_SCENE):
    """The impact, as the peers get it.

    The geometry of ``path`` (876 spheres of radius 0.4-0.6 mm, 2529 bonds
    of radius 0.6 min(r_i, r_j)), every sphere at ``velocity`` (0, 0, -5)
    m/s above the wall z = 0 (normal +z), rho = 2600 kg/m^3. Bonds: E = 5e8
    Pa, nu = 0.25, sigma_max = tau_max = 3e6 Pa (viscobond's Maxwell
    viscosity 5e5 Pa s is in ``viscosity``; the peers' bonds are elastic),
    with the beam stiffnesses of their surface length L_init (kn = E A /
    L_init, ...) and the strengths as forces and moments: ``fcr`` = sigma_max
    A, ``fcs`` = tau_max A, ``tcb`` = sigma_max I / R_b (bending),
    ``tct`` = tau_max J / R_b (twist). Contacts: Hertz-Mindlin, E = 5e8 Pa,
    nu = 0.25, restitution 0.5, friction 0.5; ``damping`` is viscobond's
    factor c (dashpots c sqrt(m* S)), and ``yade_restitution``,
    ``lammps_restitution`` the inputs that give the same normal dashpot in
    YADE (its closed form) and LAMMPS (Tsuji damping, whose factor is
    c sqrt(3/2) for the same dashpot), ``lammps_tangential_damping`` the
    ratio sqrt(S_t / S_n) of viscobond's tangential to normal dashpot,
    ``yade_wall_young``, ``yade_wall_poisson`` the wall material of
    :func:`_yade_wall`. dt = 3.32e-7 s, 1806 steps, no gravity or damping.

    >>> s = impact()
    >>> s["positions"].shape, s["pairs"].shape
    ((876, 3), (2529, 2))
    """
    from viscobond.systems.contact_laws import HertzMindlin

    m = IMPACT
    with np.load(path) as g:
        geometry = {k: g[k] for k in g.files}
    x, r = geometry["position"].astype(np.float64), geometry["radius"].astype(np.float64)
    pairs = np.c_[geometry["bond_i"], geometry["bond_j"]].astype(np.int64)
    rb, length = geometry["bond_radius"], geometry["length_init"]
    kn, ks, kr, ktw = _beam(m["young"], m["poisson"], rb, length)
    area, bend = np.pi * rb**2, 0.25 * np.pi * rb**4
    mass = m["density"] * 4.0 / 3.0 * np.pi * r**3
    law = HertzMindlin(young=m["young"], poisson=m["poisson"], restitution=m["restitution"],
                       friction=m["friction"])
    wall_young, wall_poisson = _yade_wall(m["young"], m["poisson"])
    strength = m["strength"]
    return dict(positions=x, radius=r, pairs=pairs, bond_radius=rb, length_init=length,
                distance_init=np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1),
                velocity=np.array(m["velocity"]), density=m["density"], mass=mass,
                inertia=0.4 * mass * r**2, young=m["young"], poisson=m["poisson"],
                shear=m["young"] / (2 * (1 + m["poisson"])), viscosity=m["viscosity"],
                sigma_max=strength, tau_max=strength, kn=kn, ks=ks, kr=kr, ktw=ktw,
                fcr=strength * area, fcs=strength * area, tcb=strength * bend / rb,
                tct=strength * 2 * bend / rb, restitution=m["restitution"],
                friction=m["friction"], damping=law.damping,
                yade_restitution=_closed_form_restitution(law.damping),
                lammps_restitution=_tsuji_restitution(law.damping * np.sqrt(1.5)),
                lammps_tangential_damping=float(np.sqrt(law.k_t * 8 / (2 * law.k_n))),
                yade_wall_young=wall_young, yade_wall_poisson=wall_poisson,
                wall_point=np.array(m["wall_point"]), wall_normal=np.array(m["wall_normal"]),
                dt=m["dt"], steps=m["steps"])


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

def _yade_command(script, threads):
    """(command line, environment) running the driver ``script`` in YADE with
    ``threads`` OpenMP threads; RuntimeError if YADE is not installed."""
    yade = _yade()
    if yade is None:
        raise RuntimeError("YADE is not installed (no 'yade' on PATH); on Debian or Ubuntu: "
                           "apt-get install yade")
    return ([yade, f"-j{int(threads)}", "-n", "-x", str(HERE / script)],
            dict(os.environ, OMP_NUM_THREADS=str(int(threads))))


def _lammps_command(script, ranks):
    """(command line, environment) running the driver ``script`` with this
    Python's ``lammps`` module on ``ranks`` MPI ranks (under the mpich
    wheel's mpiexec when ranks > 1), one OpenMP thread each; RuntimeError if
    LAMMPS or, for several ranks, mpiexec is missing."""
    if _lammps_version() is None:
        raise RuntimeError("LAMMPS is not installed for this Python: pip install lammps mpich "
                           "(the PyPI wheels)")
    command = [sys.executable, str(HERE / script)]
    if int(ranks) > 1:
        mpiexec = _mpiexec()
        if mpiexec is None:
            raise RuntimeError("no mpiexec found for a multi-rank LAMMPS run: pip install mpich")
        command = [mpiexec, "-np", str(int(ranks)), *command]
    return command, dict(os.environ, OMP_NUM_THREADS="1")


def _run(command, scene, steps, repeats, env=None, timeout=None, extra=()):
    with tempfile.TemporaryDirectory(prefix="viscobond-peer-") as tmp:
        scene_path, out_path = Path(tmp) / "scene.npz", Path(tmp) / "out.json"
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
    return len(common.chunks(steps, repeats))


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
    command, env = _yade_command("yade_block.py", threads)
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
    command, env = _lammps_command("lammps_block.py", ranks)
    result = _run(command, block(n, seed), steps, _repeats(steps, repeats), env=env,
                  timeout=timeout)
    result["ranks"] = int(ranks)
    return result


def run_yade_chain(steps=CHAIN_STEPS, damping=CHAIN_DAMPING, repeats=5, timeout=None):
    """Run the chain (elastic bonds) in YADE, 1 thread: ``yade -j1 -n -x
    yade_chain.py IN OUT steps repeats`` (see yade_chain.py).

    Returns
    -------
    dict
        ``peer``, ``version``, ``particles``, ``bonds``, ``steps``, ``threads``,
        ``damping``, ``wall_s`` (the median of ``repeats`` timed chunks scaled
        to ``steps``), ``step_s``, ``chunk_wall_s``, ``chunk_cpu_s``,
        ``setup_s``, ``tip_position`` (3,) [m] and ``tip_deflection`` (its
        displacement along the load [m]) after the steps, ``log``.
    """
    command, env = _yade_command("yade_chain.py", 1)
    result = _run(command, chain(damping), steps, _repeats(steps, repeats), env=env,
                  timeout=timeout)
    result["threads"] = 1
    return result


def run_lammps_chain(steps=CHAIN_STEPS, damping=CHAIN_DAMPING, repeats=5, timeout=None):
    """Run the chain (elastic bonds) in LAMMPS, 1 rank: ``python
    lammps_chain.py IN OUT steps repeats`` (see lammps_chain.py). Returns
    the dict of :func:`run_yade_chain` (``ranks`` for ``threads``)."""
    command, env = _lammps_command("lammps_chain.py", 1)
    result = _run(command, chain(damping), steps, _repeats(steps, repeats), env=env,
                  timeout=timeout)
    result["ranks"] = 1
    return result


def run_yade_impact(steps=IMPACT["steps"], samples=6, threads=1, timeout=None, path=IMPACT_SCENE):
    """Run the impact in YADE: ``yade -jTHREADS -n -x yade_impact.py IN OUT
    steps samples`` (see yade_impact.py).

    Returns
    -------
    dict
        ``peer``, ``version``, ``particles``, ``bonds``, ``steps``, ``threads``,
        ``wall_s`` (the sum of the ``samples`` chunks' times: the impact is a
        transient, no two chunks cost the same), ``step_s``, ``chunk_steps``,
        ``chunk_wall_s``, ``chunk_cpu_s``, ``setup_s``; after each chunk
        (untimed) ``broken_samples`` (bonds broken so far) and, by
        :func:`common.contact_counts`, ``contact_samples`` (overlapping
        unbonded pairs) and ``wall_contact_samples``; ``broken``,
        ``kinetic_energy`` [J] at the end; ``log``.
    """
    command, env = _yade_command("yade_impact.py", threads)
    result = _run(command, impact(path), steps, _repeats(steps, samples), env=env,
                  timeout=timeout)
    result["threads"] = int(threads)
    return result


def run_lammps_impact(steps=IMPACT["steps"], samples=6, ranks=1, timeout=None,
                      path=IMPACT_SCENE):
    """Run the impact in LAMMPS on ``ranks`` MPI ranks: ``python
    lammps_impact.py IN OUT steps samples`` (see lammps_impact.py). Returns
    the dict of :func:`run_yade_impact` (``ranks`` for ``threads``)."""
    command, env = _lammps_command("lammps_impact.py", ranks)
    result = _run(command, impact(path), steps, _repeats(steps, samples), env=env,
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
    scene = viscobond_scene(n, seed, law)
    p = scene.particles
    scene.run(steps=0, dt=DT, progress=False)  # setup: the pipeline and dt checks
    sizes = common.chunks(steps, repeats)
    walls, cpus = common.timed(
        lambda k: scene.run(steps=k, dt=DT, progress=False, insist=True), sizes)
    wall = common.median_wall(walls, sizes, steps)
    return dict(peer="viscobond", version=_viscobond_version(), particles=len(p),
                bonds=len(scene.bonds), steps=int(steps), wall_s=wall, chunk_wall_s=walls,
                chunk_cpu_s=cpus,
                bond_updates_per_s=len(scene.bonds) * steps / wall if wall > 0 else float("nan"),
                kinetic_energy=kinetic_energy(p.velocity, p.angular_velocity, p.mass[0],
                                              p.inertia[0]))


def viscobond_chain(viscosity=CHAIN_VISCOSITY, damping=CHAIN_DAMPING):
    """The chain of README.md's "A first script" as a viscobond Scene: the
    spheres of :func:`chain`, ``Bonds.from_gap`` (tolerance 1e-6 m, surface
    length) with ``viscosity`` [Pa s] (inf: elastic), ``Maxwell(relaxation=
    "exponential")``, ``LocalDamping(damping)``, the PointLoad; no Recorder."""
    from viscobond.components import Bonds, Particles
    from viscobond.engine import Scene, default_pipeline
    from viscobond.systems import PointLoad
    from viscobond.systems.bond_laws import Maxwell

    c = chain(damping)
    particles = Particles()
    particles.add(position=c["positions"], radius=c["radius"], density=c["density"])
    particles.fixed_translation[c["clamped"]] = particles.fixed_rotation[c["clamped"]] = True
    bonds = Bonds.from_gap(particles, tolerance=1e-6, radius_ratio=BOND_RATIO, young=c["young"],
                           poisson=c["poisson"], viscosity=viscosity)
    scene = Scene(particles, bonds, seed=0)
    scene.pipeline = default_pipeline(scene, law=Maxwell(relaxation="exponential"),
                                      damping=damping,
                                      loads=[PointLoad([c["tip"]], force=c["load"])])
    return scene


def viscobond_impact(path=IMPACT_SCENE, viscosity=IMPACT["viscosity"]):
    """The impact as a viscobond Scene: the geometry of ``path``, bonds of
    its radii (their surface lengths are the file's ``length_init``) with
    Maxwell ``viscosity`` (exponential relaxation) and strengths, every
    particle at (0, 0, -5) m/s, the wall z = 0, ``vb.HertzMindlin`` contacts,
    ``default_pipeline(scene, law=..., contact=..., breakage=True)``."""
    from viscobond.components import Bonds, Particles, Walls
    from viscobond.engine import Scene, default_pipeline
    from viscobond.systems.bond_laws import Maxwell
    from viscobond.systems.contact_laws import HertzMindlin

    m = IMPACT
    with np.load(path) as g:
        x, r = g["position"], g["radius"]
        pairs, rb, length = np.c_[g["bond_i"], g["bond_j"]], g["bond_radius"], g["length_init"]
    particles = Particles()
    particles.add(position=x, radius=r, density=m["density"],
                  velocity=np.tile(m["velocity"], (len(x), 1)))
    bonds = Bonds.from_pairs(particles, pairs, radius=rb, young=m["young"], poisson=m["poisson"],
                             viscosity=viscosity, sigma_max=m["strength"], tau_max=m["strength"])
    if not np.allclose(bonds.length_init, length, rtol=1e-12, atol=0):
        raise ValueError(f"{path}: length_init is not the bonds' surface length")
    walls = Walls()
    walls.add(point=[m["wall_point"]], normal=[m["wall_normal"]])
    scene = Scene(particles, bonds, walls=walls, seed=0)
    contact = HertzMindlin(young=m["young"], poisson=m["poisson"], restitution=m["restitution"],
                           friction=m["friction"])
    scene.pipeline = default_pipeline(scene, law=Maxwell(relaxation="exponential"),
                                      contact=contact, breakage=True)
    return scene


def viscobond_pair():
    """The almost empty scene: two free touching spheres of the block's
    radius and material, one bond (surface length), moving apart at 0.01
    m/s, ``Maxwell(relaxation="exponential")`` elastic, no breakage, load
    or damping: the plan is the fused bond pass and the leapfrog."""
    from viscobond.components import Bonds, Particles
    from viscobond.engine import Scene, default_pipeline
    from viscobond.systems.bond_laws import Maxwell

    particles = Particles()
    particles.add(position=[[0, 0, 0], [SPACING, 0, 0]], radius=RADIUS, density=DENSITY,
                  velocity=[[-0.5 * SPEED, 0, 0], [0.5 * SPEED, 0, 0]])
    bonds = Bonds.from_pairs(particles, [(0, 1)], radius_ratio=BOND_RATIO, young=YOUNG,
                             poisson=POISSON)
    scene = Scene(particles, bonds, seed=0)
    scene.pipeline = default_pipeline(scene, law=Maxwell(relaxation="exponential"))
    return scene


def run_viscobond_chain(steps=CHAIN_STEPS, viscosity=CHAIN_VISCOSITY, damping=CHAIN_DAMPING,
                        repeats=5, profile=False):
    """Run :func:`viscobond_chain` for ``steps`` steps in ``repeats`` timed
    chunks, as the peers' chain drivers do (a ``run(steps=0)`` first, untimed:
    the checks; the first chunk loads the kernels, the median leaves it out
    for repeats >= 3). ``profile``: one more run of the same steps on a new
    scene with ``profile=True``, whose ``timings`` (seconds per system, and
    the run's wall time as ``"run"``) come back. Returns the dict of
    :func:`run_yade_chain` (``threads`` numba's thread count) plus
    ``viscosity``, the scene's ``plan`` and ``timings``."""
    scene = viscobond_chain(viscosity, damping)
    result = _viscobond_chunks(scene, steps, repeats, DT)
    c = chain(damping)
    load = c["load"] / np.linalg.norm(c["load"])
    tip = scene.particles.position[c["tip"]]
    result.update(tip_position=tip.tolist(),
                  tip_deflection=float((tip - c["positions"][c["tip"]]) @ load),
                  viscosity=float(viscosity), damping=float(damping))
    if profile:
        result["timings"] = profiled(viscobond_chain(viscosity, damping), steps, DT)
    return result


def run_viscobond_impact(steps=IMPACT["steps"], samples=6, profile=False, path=IMPACT_SCENE,
                         viscosity=IMPACT["viscosity"]):
    """Run :func:`viscobond_impact` (bond ``viscosity`` [Pa s], inf: elastic)
    for ``steps`` steps in ``samples`` timed
    chunks after an untimed warm-up on another scene (kernel load), sampled
    after each chunk as the peers' impact drivers do. Returns the dict of
    :func:`run_yade_impact` (``threads`` numba's thread count) plus the
    ``intact`` flags at the end, the plan and, with ``profile``, the
    ``timings`` of one more profiled run on a new scene."""
    warm = viscobond_impact(path, viscosity)
    warm.run(steps=min(steps, 20), dt=IMPACT["dt"], progress=False)
    scene = viscobond_impact(path, viscosity)
    b, p = scene.bonds, scene.particles
    samples_ = {"broken_samples": [], "contact_samples": [], "wall_contact_samples": [],
                "table_contact_samples": [], "table_wall_contact_samples": []}

    def sample(_):
        pairs, wall = common.contact_counts(p.position, p.radius,
                                            np.c_[b.i, b.j][b.intact])
        samples_["broken_samples"].append(int(np.count_nonzero(~b.intact)))
        samples_["contact_samples"].append(pairs)
        samples_["wall_contact_samples"].append(wall)
        for name, key in (("contacts", "table_contact_samples"),
                          ("wall_contacts", "table_wall_contact_samples")):
            table = scene.tables.get(name)
            samples_[key].append(0 if table is None else int(np.count_nonzero(table.overlap > 0)))

    result = _viscobond_chunks(scene, steps, samples, IMPACT["dt"], sample=sample, total=True)
    result.update(samples_, broken=samples_["broken_samples"][-1], intact=b.intact.tolist(),
                  kinetic_energy=common.kinetic_energy(p.mass, p.inertia, p.velocity,
                                                       p.angular_velocity))
    result["viscosity"] = float(viscosity)
    if profile:
        result["timings"] = profiled(viscobond_impact(path, viscosity), steps, IMPACT["dt"])
    return result


def run_viscobond_pair(steps=20_000, repeats=5, profile=False):
    """Time :func:`viscobond_pair` as :func:`run_viscobond_chain` times the
    chain; also ``run_s``, the cost of a ``run(steps=0)`` after the first
    (the plan, the systems' start and stop: paid once per run() call)."""
    scene = viscobond_pair()
    result = _viscobond_chunks(scene, steps, repeats, DT)
    start = time.perf_counter()
    scene.run(steps=0, dt=DT, progress=False, insist=True)
    result["run_s"] = time.perf_counter() - start
    if profile:
        result["timings"] = profiled(viscobond_pair(), steps, DT)
    return result


def profiled(scene, steps, dt):
    """``scene.timings`` of one ``run(steps, dt, profile=True)`` (after an
    untimed ``run(steps=0)``), with the run's wall time as ``"run"`` [s]."""
    scene.run(steps=0, dt=dt, progress=False)
    start = time.perf_counter()
    scene.run(steps=steps, dt=dt, progress=False, insist=True, profile=True)
    wall = time.perf_counter() - start
    return {**scene.timings, "run": wall}


def _viscobond_chunks(scene, steps, repeats, dt, sample=None, total=False):
    """Time ``steps`` steps of ``scene`` in chunks (after an untimed
    ``run(steps=0)``): the result dict the drivers write. ``total``: wall_s
    is the chunks' sum (a transient), else the median chunk's time scaled
    to ``steps``; ``sample(k)`` runs untimed after chunk k."""
    import numba

    start = time.perf_counter()
    scene.run(steps=0, dt=dt, progress=False)  # setup: the pipeline and dt checks
    setup = time.perf_counter() - start
    sizes = common.chunks(steps, repeats)
    walls, cpus = common.timed(
        lambda k: scene.run(steps=k, dt=dt, progress=False, insist=True), sizes, sample)
    wall = float(sum(walls)) if total else common.median_wall(walls, sizes, steps)
    counts = getattr(scene, "run_counts", None)  # how the engine ran the last chunk, if it says
    plan = scene.plan(show=False)
    return dict(peer="viscobond", version=_viscobond_version(), particles=len(scene.particles),
                bonds=len(scene.bonds), steps=int(steps), threads=numba.get_num_threads(),
                wall_s=wall, step_s=wall / steps if steps else float("nan"), chunk_steps=sizes,
                chunk_wall_s=walls, chunk_cpu_s=cpus, setup_s=setup,
                plan="; ".join(repr(a) for a in plan.active),
                run_counts="" if counts is None else str(counts))


def _viscobond_version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("viscobond")
    except PackageNotFoundError:
        return "unknown"
