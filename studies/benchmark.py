"""Benchmark study: the bonded block of studies.peers, stepped by the full
bond pipeline, timed against size, against plain numpy and against YADE and
LAMMPS on the identical scene (issue 7); and beside it the scenes of other
shapes, each against YADE and LAMMPS on the identical scene: the cantilever
chain, the impact, and the almost empty two-sphere pipeline, with where each
scene's step goes.

The scene
---------
``studies.peers.block(n)``: n^3 spheres on a simple-cubic lattice (R = 1e-3
m, spacing 2e-3 m, rho = 2500 kg/m^3), bonded to their nearest neighbours
(3 n^2 (n - 1) bonds of radius 0.5 R, E = 1e8 Pa, nu = 0.3, length="centre"
so the stiffnesses are the peers' E A / l, ...), random velocities of 0.01
m/s, dt = 1e-7 s, no gravity, damping or contacts. The pipeline is the
default one with ``Maxwell(relaxation="exponential")`` at infinite viscosity
(the elastic limit, where the peers' elastic beams are the same law) and
breakage on with finite but unreachable strengths (sigma_max = tau_max =
1e30 Pa), so the strength check stays in the plan: kinematics, Maxwell,
breakage, leapfrog; the plan fuses the first three into one parallel pass
(systems.bond_step.BondStep) and has no neighbour search.

What is measured
----------------
Per size (10^3, 16^3, 30^3, 50^3, 70^3 = 1,014,300 bonds; smoke: 4^3, 6^3,
8^3): the build time; the first ``run(steps=0)`` (pipeline check and the
dt refusal check, untimed in the rates); a warm-up that loads the kernels;
then ``REPEATS`` chunks of steps (each ~1 s and at least ``MIN_CHUNK`` steps;
``run(..., insist=True)``) whose
median time per step gives ``step_s`` and ``bond_updates_per_s`` = bonds /
step_s; one more chunk with ``profile=True`` gives each running system's
share of the step (scene.timings; what the run spends outside the
systems, its loop and the systems' start and stop, is the :data:`LOOP`
share; ``run_overhead_s`` is that start and stop alone, a ``run(steps=0)``);
the tables' bytes per bond and
per particle (every column, plus the fused pass's scratch per bond; its
fixed per-thread chunk scratch apart).

Once per run: the scaling exponent, the least-squares slope of
log(step_s) against log(bonds) over the sizes with 1e4 <= bonds <= 1.1e6
(smoke: all sizes); the numpy step (studies.numpy_reference.NumpyStep)
at 30^3 (smoke: the largest size), its median time per step and its
state after ``NUMPY_STEPS`` steps against viscobond's after the same
steps (relative difference, max |a - b| / max |b| per quantity,
positions as displacements); the cost of memory order: the compare size
built as is and with its particles and bonds shuffled
(``shuffle=SHUFFLE``), timed in alternating chunks, with their kinetic
energies after the same steps (the physics is the same: they agree to
round-off); the JIT compile time (a subprocess with NUMBA_CACHE_DIR a
fresh empty folder steps a 16^3 block, which reaches the parallel
kernels: the first ``run`` less the same run on a second scene; not in
smoke) and the cached load time (the same with the normal cache); the
resident memory of a subprocess that builds and steps the largest size
(at least 16^3, below which the interpreter's own allocations show): the
growth of VmRSS over the RSS after imports and warm-up, and the peak
growth (VmHWM, reset after the warm-up, with and without the one-off
refusal check); in the same subprocess, on the same block (70^3, 1.01e6
bonds in full mode; smoke: 16^3), the time-step estimate's cost (issue
18): the wall time of ``critical_timestep`` and of the refusal check
(``engine.timestep.unstable_step``) and their peak RSS growth per bond
(VmHWM reset before them), against :data:`TIMESTEP_LIMITS`; in full mode
30^3 at 1 thread (numba.set_num_threads, restored after) for the parallel
speed-up, run for ``PEER_STEPS`` steps
to give the kinetic energy the peers are compared with; and, last (so
nothing overlaps), the peers when installed (studies.peers.available()):
YADE with 1 and 2 threads and LAMMPS with 1 and 2 ranks, each in its own
subprocess on the same 30^3 block for ``PEER_STEPS`` steps, their bond
updates per second and kinetic energy after those steps against
viscobond's. The study installs nothing: YADE is ``apt-get install
yade``, LAMMPS ``pip install lammps mpich``.

The block runs at numba's current thread count (``viscobond study
benchmark --threads N`` sets it), recorded in the attrs.

The other scenes
----------------
Run after the block, in ``ROUNDS`` interleaved rounds (each round runs every
code once, so a change of the machine's load falls on all of them; times
are medians over the rounds). See studies.peers for the scenes and
``studies/peers/*_chain.py``, ``*_impact.py`` for the peers' versions and what
differs (:data:`CHAIN_MODELS`, :data:`IMPACT_MODELS`, in the attrs).

* The cantilever chain of README.md's "A first script" (``peers.chain``:
  5 spheres, 4 bonds, sphere 0 clamped, PointLoad 1e-3 N on sphere 4,
  LocalDamping 0.3, dt 1e-7 s, ``CHAIN_STEPS`` steps, 1 thread or rank):
  viscobond with its Maxwell bonds (eta 1e3 Pa s) and in the elastic
  limit, YADE and LAMMPS elastic (neither has a Maxwell bond) with
  viscobond's bond stiffnesses and a Cundall damping of the same
  coefficient; time per step (the median of ``CHAIN_CHUNKS`` chunks) and
  the tip deflection after the run against viscobond elastic's, damped
  and, once, undamped (the state check of the bond models alone).
* The impact (``peers.impact``: 876 spheres, 2529 Maxwell bonds that break,
  Hertz-Mindlin contacts, at 5 m/s onto the wall z = 0, ``IMPACT_STEPS``
  steps): viscobond at 1 and 2 threads and, at 1, in the elastic limit (the
  peers' bonds are elastic), YADE at 1, LAMMPS at 1 and 2 ranks, each in
  ``IMPACT_SAMPLES`` timed chunks (the time is their sum: the cost changes
  as the fracture goes on) with, after each chunk
  (untimed), the broken bonds and the contacts (by geometry, the same
  measure for every code: overlapping unbonded pairs, particles on the
  wall). viscobond's bonds broken at 1 and 2 threads must be the same.
* The two-sphere scene (``peers.viscobond_pair``: one bond, the fused bond
  pass and the leapfrog): the per-step cost of an almost empty pipeline,
  and of a ``run(steps=0)``.
* Where the time goes: one profiled run (``profile=True``) of the block at
  the compare size, the chain, the impact at 1 and 2 threads and the two
  spheres: seconds per step in each system and outside them
  (:data:`LOOP`).
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter

import numba
import numpy as np
import xarray as xr

from viscobond.engine import default_pipeline
from viscobond.studies import peers
from viscobond.studies.numpy_reference import STATE, NumpyStep
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems.bond_laws import Maxwell

SIZES = (10, 16, 30, 50, 70)
SMOKE_SIZES = (4, 6, 8)
#: the size of the numpy, one-thread and peer comparisons (full mode)
COMPARE = 30
#: the block the JIT probe steps: large enough for the parallel kernels
JIT_SIZE = 16
RELAXATION = "exponential"
#: finite strengths no bond reaches [Pa]: the breakage check runs, nothing breaks
STRENGTH = 1e30
#: steps of the peers' runs and of the kinetic energies compared with them
PEER_STEPS = 300
#: steps of the numpy twin (each timed) and of the state compared with it
NUMPY_STEPS = 20
#: steps of the warm-up chunks (the first loads the kernels)
WARM = 3
#: (full, smoke): timed chunks per size, seconds per chunk
REPEATS = (5, 3)
CHUNK_S = (1.0, 0.02)
#: fewest steps per chunk: each run() also pays the systems' start and stop
MIN_CHUNK = 20
#: bonds range of the scaling fit (full mode)
FIT_BONDS = (1e4, 1.1e6)
#: the memory targets [bytes per bond, bytes per particle] the tables are compared with
MEMORY_LIMITS = (500, 300)
#: issue 18's targets for critical_timestep + the refusal check on the memory
#: probe's block (70^3 in full mode): seconds together, peak bytes per bond
TIMESTEP_LIMITS = (2.0, 100)
#: seed of the shuffled particle and bond order of the locality check
SHUFFLE = 1
#: (label, peer, threads or ranks)
PEERS = (("YADE -j1", "yade", 1), ("YADE -j2", "yade", 2), ("LAMMPS 1 rank", "lammps", 1),
         ("LAMMPS 2 ranks", "lammps", 2))
#: the share of the run outside the systems: the loop, and the systems' start and stop
LOOP = "engine (loop, start, stop)"
#: quantities compared with the numpy step
QUANTITIES = ("displacement", "velocity", "angular_velocity", "normal", *STATE)


def law():
    """The benchmark's bond law: Maxwell, exponential relaxation (at the scene's
    infinite viscosity: elastic)."""
    return Maxwell(relaxation=RELAXATION)


def scene(n, seed=0, shuffle=None):
    """The block of :func:`studies.peers.block` as a viscobond Scene with the
    full pipeline: kinematics, Maxwell (exponential relaxation, infinite
    viscosity), breakage with strengths :data:`STRENGTH`, leapfrog;
    ``shuffle``: see :func:`studies.peers.viscobond_scene`."""
    s = peers.viscobond_scene(n, seed, law=law(), shuffle=shuffle)
    s.bonds.sigma_max = STRENGTH
    s.bonds.tau_max = STRENGTH
    s.pipeline = default_pipeline(s, law=law())
    return s


def steps_timed(s, steps, repeats, profile=False):
    """Wall seconds per step of ``repeats`` chunks of ``steps`` steps."""
    out = []
    for _ in range(repeats):
        start = perf_counter()
        s.run(steps=steps, dt=peers.DT, progress=False, insist=True, profile=profile)
        out.append((perf_counter() - start) / steps)
    return out


def table_bytes(table):
    """Bytes of every column of a table."""
    return table.nbytes


def fused_pass(s):
    """(the plan's fused system or None, the bytes of its scratch arrays that
    grow with the bonds, the bytes of its fixed per-thread scratch)."""
    plan = s.plan(show=False)
    fused = [a for a in plan.active if getattr(a, "members", None)]
    if not fused:
        return None, 0, 0
    f = fused[0]
    f.start(s, plan)
    scratch, fixed = f.nbytes, f.fixed_nbytes
    f.stop(s)
    return f, scratch, fixed


def measure(n, chunk_s, repeats):
    """Build, warm and time the n^3 block; returns a dict of the per-size results."""
    start = perf_counter()
    s = scene(n)
    build = perf_counter() - start
    start = perf_counter()
    s.run(steps=0, dt=peers.DT, progress=False)  # pipeline and dt refusal checks
    setup = perf_counter() - start
    first = steps_timed(s, WARM, 1)[0] * WARM
    warm = steps_timed(s, WARM, 1)[0]
    chunk = max(MIN_CHUNK, int(round(chunk_s / warm)))
    start = perf_counter()
    s.run(steps=0, dt=peers.DT, progress=False, insist=True)
    per_run = perf_counter() - start
    per_step = steps_timed(s, chunk, repeats)
    wall = steps_timed(s, chunk, 1, profile=True)[0] * chunk
    timings = dict(s.timings)
    timings[LOOP] = max(wall - sum(timings.values()), 0.0)
    fused, scratch, fixed = fused_pass(s)
    nb, npart = len(s.bonds), len(s.particles)
    plan = s.plan(show=False)
    return dict(n=n, bonds=nb, particles=npart, build_s=build, setup_s=setup, first_s=first,
                chunk=chunk, per_run=per_run, per_step=per_step, step_s=float(np.median(per_step)),
                shares={k: v / wall for k, v in timings.items()}, profiled_s=wall / chunk,
                bond_bytes=(table_bytes(s.bonds) + scratch) / nb, scratch_bytes=scratch / nb,
                fixed_bytes=fixed,
                particle_bytes=table_bytes(s.particles) / npart,
                fused=repr(fused) if fused is not None else "", plan=str(plan),
                active=[repr(a) for a in plan.active],
                searches=[repr(r.system) for r in plan.rows
                          if type(r.system).__name__ in ("NeighbourSearch", "ContactForce")])


def shuffled(n, chunk_s, repeats):
    """The n^3 block as built and with its particles and bonds shuffled
    (:data:`SHUFFLE`), stepped in alternating timed chunks: (median seconds
    per step ordered, shuffled, the relative difference of their kinetic
    energies after the same steps)."""
    ordered, mixed = scene(n), scene(n, shuffle=SHUFFLE)
    for s in (ordered, mixed):
        s.run(steps=0, dt=peers.DT, progress=False)
        warm = steps_timed(s, WARM, 2)[1]  # the first chunk loads the kernels
    chunk = max(MIN_CHUNK, int(round(chunk_s / warm)))  # the shuffled block's
    times = ([], [])
    for _ in range(repeats):
        for s, t in zip((ordered, mixed), times):
            t.extend(steps_timed(s, chunk, 1))
    e = kinetic_energy(ordered)
    return (float(np.median(times[0])), float(np.median(times[1])),
            abs(kinetic_energy(mixed) - e) / e)


def relative(a, b):
    """max |a - b| / max |b| (0 when both vanish)."""
    scale = np.max(np.abs(b))
    diff = np.max(np.abs(a - b))
    return float(diff / scale) if scale > 0 else float(diff)


def numpy_compare(n, steps=NUMPY_STEPS):
    """(median seconds per numpy step, relative difference per QUANTITY of the
    numpy twin's state against viscobond's after ``steps`` steps)."""
    s = scene(n)
    x0 = s.particles.position.copy()
    twin = NumpyStep(s.particles, s.bonds, relaxation=RELAXATION, breakage=True)
    times = []
    for _ in range(steps):
        start = perf_counter()
        twin.step(peers.DT)
        times.append(perf_counter() - start)
    s.run(steps=steps, dt=peers.DT, progress=False)
    p, b = s.particles, s.bonds
    diffs = {"displacement": relative(p.position - x0, twin.position - x0)}
    for name in ("velocity", "angular_velocity"):
        diffs[name] = relative(getattr(p, name), getattr(twin, name))
    for name in ("normal", *STATE):
        diffs[name] = relative(getattr(b, name), getattr(twin, name))
    if not np.array_equal(b.intact, twin.intact):
        raise RuntimeError("benchmark: the numpy step broke other bonds than viscobond")
    return float(np.median(times)), diffs


def kinetic_energy(s):
    p = s.particles
    return peers.kinetic_energy(p.velocity, p.angular_velocity, p.mass[0], p.inertia[0])


def one_thread(n, steps, repeats=3):
    """(median seconds per step at 1 thread, kinetic energy after ``steps``
    steps) of the n^3 block; numba's thread count is restored after."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        s = scene(n)
        s.run(steps=0, dt=peers.DT, progress=False)
        per_step = steps_timed(s, steps // repeats, repeats)
        s.run(steps=steps - repeats * (steps // repeats), dt=peers.DT, progress=False,
              insist=True)
    finally:
        numba.set_num_threads(threads)
    return float(np.median(per_step)), kinetic_energy(s)


# -- subprocess probes: JIT compile / load and resident memory ----------------------

def _status():
    """(VmRSS, VmHWM) of this process [bytes] (nan where /proc is missing)."""
    values = {}
    try:
        with open("/proc/self/status") as f:
            for line in f:
                key, _, rest = line.partition(":")
                if key in ("VmRSS", "VmHWM"):
                    values[key] = 1024.0 * float(rest.split()[0])
    except OSError:
        pass
    return values.get("VmRSS", math.nan), values.get("VmHWM", math.nan)


def _release():
    """Hand freed heap memory back to the system (glibc malloc_trim), so that
    the RSS after the warm-up is the baseline the scene's memory grows from."""
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _reset_peak():
    """Reset VmHWM to the current RSS (Linux clear_refs 5); False if not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def probe(n=None):
    """Run in the probe subprocess: time the first and a second ``run`` of
    WARM steps on two fresh JIT_SIZE blocks; with ``n``, then build and step
    the n^3 block and measure its memory. Prints one JSON line."""
    out = {}
    for key in ("first_s", "second_s"):
        s = scene(JIT_SIZE)
        start = perf_counter()
        s.run(steps=WARM, dt=peers.DT, progress=False)
        out[key] = perf_counter() - start
    del s
    if n is not None:
        gc.collect()
        _release()
        out["peak_reset"] = _reset_peak()
        base = _status()[0]
        s = scene(n)
        s.run(steps=WARM, dt=peers.DT, progress=False, insist=True)
        peak = _status()[1]
        gc.collect()
        _release()  # what the build left freed on the heap is not the scene's
        rss = _status()[0]
        s.run(steps=0, dt=peers.DT, progress=False)  # now the one-off refusal check
        out.update(bonds=len(s.bonds), particles=len(s.particles), rss_growth=rss - base,
                   peak_growth=peak - base, peak_growth_check=_status()[1] - base)
        out.update(timestep_cost(s))
    print(json.dumps(out))


def timestep_cost(s):
    """In the probe subprocess, on its built block ``s`` (the estimate's
    kernels loaded on a 4^3 block first): the wall time of critical_timestep and of the refusal
    check (engine.timestep.unstable_step, what Scene.run checks) and the
    growth of VmHWM over the RSS before them (reset first), per the issue
    18 targets :data:`TIMESTEP_LIMITS`."""
    from viscobond.engine.timestep import critical_timestep, unstable_step

    critical_timestep(scene(4))  # loads its kernels (the target is after the compile)
    gc.collect()
    _release()
    reset = _reset_peak()
    base = _status()[0]
    start = perf_counter()
    estimate = critical_timestep(s)
    middle = perf_counter()
    unstable_step(s)
    end = perf_counter()
    return dict(timestep_critical_s=middle - start, timestep_refusal_s=end - middle,
                timestep_peak_growth=_status()[1] - base, timestep_peak_reset=reset,
                timestep_estimate_s=float(estimate), timestep_branch=estimate.branch)


def run_probe(n=None, fresh_cache=False, timeout=1800):
    """:func:`probe` in a subprocess at this process's numba thread count,
    with an empty numba cache when ``fresh_cache``; returns its dict."""
    env = dict(os.environ, NUMBA_NUM_THREADS=str(numba.get_num_threads()))
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    with tempfile.TemporaryDirectory(prefix="viscobond-jit-") as cache:
        if fresh_cache:
            env["NUMBA_CACHE_DIR"] = cache
        proc = subprocess.run([sys.executable, "-c",
                               f"from studies.benchmark import probe; probe({n!r})"],
                              capture_output=True, text=True, env=env, cwd=root,
                              timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark probe failed:\n{proc.stdout[-2000:]}\n"
                           f"{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# -- peers ---------------------------------------------------------------------------

def run_peers(n, steps, energy, skip=None):
    """Each of PEERS on the n^3 block for ``steps`` steps: a dict of lists
    (status, version, rate, wall, threads, kinetic energy and its relative
    difference to ``energy``); none is run when ``skip`` (the status given)."""
    found = peers.available() if skip is None else {}
    rows = {k: [] for k in ("status", "version", "rate", "wall", "threads", "energy", "diff")}
    for name, peer, threads in PEERS:
        result, status = None, "ok"
        if skip is not None:
            status = skip
        elif not found[peer]:
            status = "not installed"
        else:
            print(f"benchmark: {name} at {n}^3, {steps} steps", file=sys.stderr)
            try:
                result = (peers.run_yade(n, steps, threads=threads) if peer == "yade"
                          else peers.run_lammps(n, steps, ranks=threads))
            except (RuntimeError, subprocess.TimeoutExpired) as err:
                status = f"failed: {str(err).strip().splitlines()[0][:200]}"
        e = math.nan
        if result is not None:
            e = result.get("kinetic_energy_half", result["kinetic_energy"])
        rows["status"].append(status)
        rows["version"].append(str(result["version"]) if result else "")
        rows["rate"].append(result["bond_updates_per_s"] if result else math.nan)
        rows["wall"].append(result["wall_s"] if result else math.nan)
        rows["threads"].append(threads)
        rows["energy"].append(e)
        rows["diff"].append(abs(e - energy) / energy if result else math.nan)
    return rows


# -- the other scenes: the cantilever chain, the impact, the almost empty pair ------

#: (full, smoke) interleaved rounds of the chain and impact runs (each round
#: runs every code once; the times are medians over the rounds)
ROUNDS = (3, 1)
#: (full, smoke) steps of the chain and of the impact
CHAIN_STEPS = (peers.CHAIN_STEPS, 1_000)
IMPACT_STEPS = (peers.IMPACT["steps"], 400)
#: timed chunks of a chain run (the median chunk gives its time per step)
CHAIN_CHUNKS = 5
#: chunks of an impact run, each timed (their sum is its time), the state
#: sampled after each
IMPACT_SAMPLES = 6
#: (full, smoke) steps of the two-sphere scene, in CHAIN_CHUNKS timed chunks
PAIR_STEPS = (20_000, 1_000)
#: (label, code, viscosity [Pa s], damping, timed): the chain's runs, all at 1
#: thread or rank; the peers' bonds are elastic (viscobond's elastic limit),
#: so each is compared with the viscobond elastic run of the same damping.
#: Untimed runs (the undamped state check) run in the first round only.
CHAIN_RUNS = (
    ("viscobond Maxwell", "viscobond", peers.CHAIN_VISCOSITY, peers.CHAIN_DAMPING, True),
    ("viscobond elastic", "viscobond", math.inf, peers.CHAIN_DAMPING, True),
    ("YADE -j1", "yade", math.inf, peers.CHAIN_DAMPING, True),
    ("LAMMPS 1 rank", "lammps", math.inf, peers.CHAIN_DAMPING, True),
    ("viscobond elastic, c = 0", "viscobond", math.inf, 0.0, False),
    ("YADE -j1, c = 0", "yade", math.inf, 0.0, False),
    ("LAMMPS 1 rank, c = 0", "lammps", math.inf, 0.0, False),
)
#: (label, code, threads or ranks, bond viscosity [Pa s]): the impact's runs;
#: the peers' bonds are elastic, so viscobond also runs its elastic limit
IMPACT_RUNS = (
    ("viscobond 1 thread", "viscobond", 1, peers.IMPACT["viscosity"]),
    ("viscobond 2 threads", "viscobond", 2, peers.IMPACT["viscosity"]),
    ("viscobond elastic", "viscobond", 1, math.inf),
    ("YADE -j1", "yade", 1, math.inf),
    ("LAMMPS 1 rank", "lammps", 1, math.inf),
    ("LAMMPS 2 ranks", "lammps", 2, math.inf))


@contextlib.contextmanager
def _threads(n):
    """numba at ``n`` threads inside the block, its thread count restored after."""
    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(old)


def _attempt(status, call):
    """(result or None, status): ``call()`` unless ``status`` says why not;
    a failing peer gives its first error line as the status."""
    if status != "ok":
        return None, status
    try:
        return call(), "ok"
    except (RuntimeError, subprocess.TimeoutExpired) as err:
        return None, f"failed: {str(err).strip().splitlines()[0][:200]}"


def _can_run(code, smoke, found, threads=1):
    """Why a run cannot go ("ok" if it can)."""
    if code == "viscobond":
        return "ok" if threads <= numba.config.NUMBA_NUM_THREADS else \
            f"not run (numba has {numba.config.NUMBA_NUM_THREADS} threads)"
    if smoke:
        return "not run (smoke)"
    return "ok" if found[code] else "not installed"


def chain_runs(steps, rounds, smoke, found, timeout=1800):
    """Every CHAIN_RUNS run, interleaved over ``rounds`` rounds: a dict of
    lists (label, status, version, step_s per round, tip deflection [m])."""
    out = {k: [] for k in ("status", "version", "rounds", "tip", "run_counts")}
    results = [[] for _ in CHAIN_RUNS]
    statuses = [_can_run(code, smoke, found) for _, code, *_ in CHAIN_RUNS]
    for k in range(rounds):
        for row, (name, code, viscosity, damping, timed) in enumerate(CHAIN_RUNS):
            if k and not timed:
                continue
            print(f"benchmark: chain, {name}, round {k + 1}", file=sys.stderr)

            def call():
                if code == "viscobond":
                    with _threads(1):
                        return peers.run_viscobond_chain(steps, viscosity, damping, CHAIN_CHUNKS)
                run = peers.run_yade_chain if code == "yade" else peers.run_lammps_chain
                return run(steps, damping, CHAIN_CHUNKS, timeout=timeout)

            result, statuses[row] = _attempt(statuses[row], call)
            if result is not None:
                results[row].append(result)
    for row, status in enumerate(statuses):
        got = results[row]
        out["status"].append(status if got or status != "ok" else "not run")
        out["version"].append(str(got[0]["version"]) if got else "")
        out["rounds"].append([r["step_s"] for r in got] + [math.nan] * (rounds - len(got)))
        out["tip"].append(got[0]["tip_deflection"] if got else math.nan)
        out["run_counts"].append(str(got[0].get("run_counts", "")) if got else "")
    return out


def impact_runs(steps, rounds, smoke, found, timeout=1800):
    """Every IMPACT_RUNS run, interleaved over ``rounds`` rounds: a dict of
    lists (status, version, step_s per round, the first round's samples,
    broken count and kinetic energy, and viscobond's intact flags)."""
    keys = ("status", "version", "rounds", "broken", "broken_samples", "contact_samples",
            "wall_contact_samples", "energy", "intact", "threads", "run_counts")
    out = {k: [] for k in keys}
    results = [[] for _ in IMPACT_RUNS]
    statuses = [_can_run(code, smoke, found, n) for _, code, n, _ in IMPACT_RUNS]
    for k in range(rounds):
        for row, (name, code, n, viscosity) in enumerate(IMPACT_RUNS):
            print(f"benchmark: impact, {name}, round {k + 1}", file=sys.stderr)

            def call():
                if code == "viscobond":
                    with _threads(n):
                        return peers.run_viscobond_impact(steps, IMPACT_SAMPLES,
                                                          viscosity=viscosity)
                if code == "yade":
                    return peers.run_yade_impact(steps, IMPACT_SAMPLES, threads=n,
                                                 timeout=timeout)
                return peers.run_lammps_impact(steps, IMPACT_SAMPLES, ranks=n, timeout=timeout)

            result, statuses[row] = _attempt(statuses[row], call)
            if result is not None:
                results[row].append(result)
    samples = len(peers.common.chunks(steps, IMPACT_SAMPLES))
    for row, status in enumerate(statuses):
        got = results[row]
        first = got[0] if got else {}
        out["status"].append(status if got or status != "ok" else "not run")
        out["version"].append(str(first.get("version", "")))
        out["threads"].append(IMPACT_RUNS[row][2])
        out["rounds"].append([r["step_s"] for r in got] + [math.nan] * (rounds - len(got)))
        out["broken"].append(first.get("broken", -1))
        for key in ("broken_samples", "contact_samples", "wall_contact_samples"):
            out[key].append(first.get(key, [-1] * samples))
        out["energy"].append(first.get("kinetic_energy", math.nan))
        out["intact"].append(first.get("intact"))
        out["run_counts"].append(str(first.get("run_counts", "")))
        if IMPACT_RUNS[row][1] == "viscobond" and len(got) > 1:  # every round: the same fracture
            if any(r["intact"] != first["intact"] for r in got):
                raise RuntimeError(f"benchmark: the impact's {IMPACT_RUNS[row][0]} broke other "
                                   f"bonds in another round")
    return out


def _per_step(timings, steps):
    """Seconds per step of each system of a profiled run, and of :data:`LOOP`
    (the run's wall time less the systems'); the run's total per step."""
    run = timings.pop("run")
    systems = {k: v / steps for k, v in timings.items()}
    systems[LOOP] = max(run - sum(timings.values()), 0.0) / steps
    return systems, run / steps


def profiles(block_row, steps, smoke, timed):
    """Where each scene's step goes: (case label, seconds per step of the
    profiled run, of the timed runs, {system: seconds per step of the
    profiled run}) of one profiled viscobond run of the block (the
    ``measure`` row given), the chain (1 thread), the impact (1 and 2
    threads) and the two-sphere scene (1 thread); ``timed`` maps "chain",
    "impact 1", "impact 2" to their timed runs' seconds per step. Also the
    two-sphere scene's (median step_s, run(steps=0) seconds). A profiled run
    times each system from Python; the timed runs take the engine's fastest
    path, so the two totals may differ."""
    mode = 1 if smoke else 0
    n = block_row["n"]
    profiled = block_row["profiled_s"]
    cases = [(f"block {n}^3 ({numba.get_num_threads()} threads)", profiled, block_row["step_s"],
              {k: v * profiled for k, v in block_row["shares"].items()})]
    with _threads(1):
        print("benchmark: profiles: chain", file=sys.stderr)
        timings = peers.profiled(peers.viscobond_chain(), steps["chain"], peers.DT)
        systems, step = _per_step(timings, steps["chain"])
        cases.append(("chain (1 thread)", step, timed["chain"], systems))
    for threads in (1, 2):
        if threads > numba.config.NUMBA_NUM_THREADS:
            continue
        with _threads(threads):
            print(f"benchmark: profiles: impact, {threads} threads", file=sys.stderr)
            warm = peers.viscobond_impact()
            warm.run(steps=20, dt=peers.IMPACT["dt"], progress=False)
            timings = peers.profiled(peers.viscobond_impact(), steps["impact"],
                                     peers.IMPACT["dt"])
        systems, step = _per_step(timings, steps["impact"])
        cases.append((f"impact ({threads} thread{'s' if threads > 1 else ''})", step,
                      timed[f"impact {threads}"], systems))
    with _threads(1):
        print("benchmark: the two-sphere scene", file=sys.stderr)
        pair = peers.run_viscobond_pair(PAIR_STEPS[mode], CHAIN_CHUNKS, profile=True)
    systems, step = _per_step(pair["timings"], PAIR_STEPS[mode])
    cases.append(("two spheres, one bond (1 thread)", step, pair["step_s"], systems))
    return cases, (pair["step_s"], pair["run_s"])


#: the laws' comparison: block size, steps per round, rounds (full, smoke); the
#: material's relaxation times in steps: Maxwell's eta / E, Burgers' Kelvin
#: arm eta_K / E_K (E_K = E): every law's update does its viscous work
LAW_RUN = ((30, 100, 5), (8, 20, 2))
LAW_TAU_STEPS, KELVIN_TAU_STEPS = 1e3, 3e3
#: the guide's law written in a user's script (docs/examples, in a checkout)
ZENER = Path(__file__).resolve().parents[1] / "docs" / "examples" / "zener.py"


def _laws():
    """(name, law) of every built-in law at finite viscosity, and the guide's
    Zener (a law defined outside the package) where the checkout has it."""
    from viscobond.systems.bond_laws import Burgers, Elastic, KelvinVoigt

    laws = [("Maxwell", Maxwell(relaxation="exponential")), ("Elastic", Elastic()),
            ("KelvinVoigt", KelvinVoigt()), ("Burgers", Burgers(relaxation="exponential")),
            ("Burgers relax_moments", Burgers(relaxation="exponential", relax_moments=True))]
    from viscobond.studies.dma import zener

    if zener() is not None:
        laws.append(("Zener (user script)", zener()))
    return laws


def law_rates(n, steps, rounds):
    """Bond updates per second of the n^3 block (the benchmark's scene,
    finite viscosity, breakage on) for every law of :func:`_laws`, timed in
    interleaved rounds; returns (names, median rates, the plans' fused systems)."""
    laws = _laws()
    scenes = []
    for name, law in laws:
        s = peers.viscobond_scene(n, 0, law=law)
        E = s.bonds.young
        s.bonds.viscosity = E * LAW_TAU_STEPS * peers.DT
        s.bonds.kelvin_young = E
        s.bonds.kelvin_viscosity = E * KELVIN_TAU_STEPS * peers.DT
        s.bonds.sigma_max = STRENGTH
        s.bonds.tau_max = STRENGTH
        s.pipeline = default_pipeline(s, law=law)
        s.run(steps=2, dt=peers.DT, progress=False)  # compile or load the pass, checks
        scenes.append(s)
    rates = [[] for _ in laws]
    for _ in range(rounds):
        for k, s in enumerate(scenes):
            start = perf_counter()
            s.run(steps=steps, dt=peers.DT, progress=False, insist=True)
            rates[k].append(len(s.bonds) * steps / (perf_counter() - start))
    fused = [", ".join(a.name for a in s.plan(show=False).active) for s in scenes]
    return [name for name, _ in laws], [float(np.median(r)) for r in rates], fused


def _load():
    """The 1-minute load average (others' work shares the CPUs), nan where unknown."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan


# -- the study -----------------------------------------------------------------------

def run(out=".", smoke=False):
    """The benchmark; writes benchmark.nc and benchmark.png into ``out``,
    prints a summary table, returns the Dataset.

    Variables: (size,) ``build_s``, ``setup_s`` (first run(steps=0): the
    checks), ``first_steps_s`` (the first WARM steps: kernel load), ``chunk_steps``,
    ``run_overhead_s``,
    ``step_s`` (median wall time per step), ``bond_updates_per_s``,
    ``bytes_per_bond`` (every Bonds column plus the fused pass's scratch
    arrays that grow with the bonds), ``scratch_bytes_per_bond``,
    ``fixed_scratch_bytes`` (its per-thread chunk scratch, the same at every
    size), ``bytes_per_particle``; (size, repeat)
    ``step_s_repeats``; (size, system) ``share`` (of the profiled step's wall
    time, summing to 1 with :data:`LOOP`); (quantity,)
    ``numpy_relative_difference``; (peer,) ``peer_status``, ``peer_version``,
    ``peer_bond_updates_per_s``, ``peer_wall_s``, ``peer_threads``,
    ``peer_kinetic_energy``, ``peer_kinetic_energy_relative_difference``,
    ``viscobond_over_peer``. Coordinates ``bonds``, ``particles`` along size.
    The other scenes: (chain_run,) ``chain_status``, ``chain_version``,
    ``chain_code``, ``chain_viscosity``, ``chain_damping``, ``chain_step_s``,
    ``chain_time_over_viscobond``, ``chain_tip_deflection``,
    ``chain_tip_relative_difference``; (chain_run, round)
    ``chain_step_s_rounds``; (impact_run,) ``impact_status``,
    ``impact_version``, ``impact_threads``, ``impact_step_s``,
    ``impact_time_over_viscobond``, ``impact_broken``,
    ``impact_kinetic_energy``; (impact_run, sample) ``impact_broken_samples``,
    ``impact_contact_samples``, ``impact_wall_contact_samples`` (coordinate
    ``sample_step``); (impact_run, round) ``impact_step_s_rounds``; (case,)
    ``case_step_s`` (the profiled run's), ``case_timed_step_s``; (case,
    case_system) ``case_system_s``, ``case_share``.
    attrs: threads, machine, scene and law, plan and fused system, scaling
    exponent, numpy, shuffled-order, one-thread, JIT, memory and time-step
    estimate results, ratios; the chain's, the impact's and the two spheres'
    results and ratios.
    """
    os.makedirs(out, exist_ok=True)
    clock = perf_counter()
    load = _load()
    mode = 1 if smoke else 0
    sizes = SMOKE_SIZES if smoke else SIZES
    compare = max(sizes) if smoke else COMPARE
    threads = numba.get_num_threads()
    rows = []
    for n in sizes:
        print(f"benchmark: {n}^3", file=sys.stderr)
        rows.append(measure(n, CHUNK_S[mode], REPEATS[mode]))
        gc.collect()
    numpy_step, numpy_diffs = numpy_compare(compare)
    in_order, out_of_order, shuffle_diff = shuffled(compare, CHUNK_S[mode], REPEATS[mode])
    serial, energy = one_thread(COMPARE, PEER_STEPS) if not smoke else (math.nan, math.nan)
    jit = run_probe(None, fresh_cache=True) if not smoke else {}
    memory_size = max(*sizes, JIT_SIZE)  # in smaller ones the interpreter's own memory shows
    memory = run_probe(memory_size)
    table = run_peers(COMPARE, PEER_STEPS, energy, skip="not run (smoke)" if smoke else None)
    found = peers.available() if not smoke else {}
    steps = {"chain": CHAIN_STEPS[mode], "impact": IMPACT_STEPS[mode]}
    chain = chain_runs(steps["chain"], ROUNDS[mode], smoke, found)
    impact = impact_runs(steps["impact"], ROUNDS[mode], smoke, found)
    at = {r["n"]: r for r in rows}[compare]
    row = lambda runs, label: [r[0] for r in runs].index(label)
    timed = {"chain": _median(chain["rounds"][row(CHAIN_RUNS, "viscobond Maxwell")]),
             "impact 1": _median(impact["rounds"][row(IMPACT_RUNS, "viscobond 1 thread")]),
             "impact 2": _median(impact["rounds"][row(IMPACT_RUNS, "viscobond 2 threads")])}
    cases, (pair_step, pair_run) = profiles(at, steps, smoke, timed)
    law_n, law_steps, law_rounds = LAW_RUN[mode]
    print(f"benchmark: laws, {law_n}^3", file=sys.stderr)
    law_names, law_rate, law_plans = law_rates(law_n, law_steps, law_rounds)
    elapsed = perf_counter() - clock

    ds = _dataset(rows, numpy_diffs, table)
    ds = ds.merge(_scenes_dataset(chain, impact, cases, steps))
    bonds = ds.bonds.values
    fit = (np.ones(len(bonds), bool) if smoke
           else (bonds >= FIT_BONDS[0]) & (bonds <= FIT_BONDS[1]))
    slope, offset = np.polyfit(np.log(bonds[fit]), np.log(ds.step_s.values[fit]), 1)
    rate = at["bonds"] / at["step_s"]
    numpy_rate = at["bonds"] / numpy_step
    peer_rate = dict(zip([p[0] for p in PEERS], table["rate"]))
    yade = [peer_rate[p[0]] for p in PEERS if p[1] == "yade"]
    yade_best = np.nanmax(yade) if not np.isnan(yade).all() else math.nan
    nb_max, np_max = memory.get("bonds", math.nan), memory.get("particles", math.nan)
    ds.attrs.update(
        threads=threads, machine_cpus=os.cpu_count(),
        machine_processor=platform.processor() or platform.machine(),
        machine_platform=platform.platform(),
        machine_load_average=load, machine_load_average_end=_load(),
        python=platform.python_version(),
        numba=numba.__version__, numpy=np.__version__, smoke=int(smoke),
        scene="studies.peers.block: n^3 simple cubic, R 1e-3 m, spacing 2e-3 m, bond radius "
              "0.5 R, E 1e8 Pa, nu 0.3, rho 2500, random velocities 0.01 m/s, length='centre'",
        law=repr(law()), relaxation=RELAXATION, viscosity="inf (elastic limit)",
        strength_pa=STRENGTH, dt_s=peers.DT, plan=rows[-1]["plan"],
        active_systems="; ".join(rows[-1]["active"]), fused_system=rows[-1]["fused"],
        neighbour_search_systems=len(rows[-1]["searches"]),
        scaling_exponent=float(slope), scaling_offset=float(offset),
        scaling_fit_bonds_min=float(bonds[fit].min()),
        scaling_fit_bonds_max=float(bonds[fit].max()),
        compare_size=compare, numpy_steps=NUMPY_STEPS, numpy_step_s=numpy_step,
        numpy_bond_updates_per_s=numpy_rate,
        numpy_max_relative_difference=max(numpy_diffs.values()),
        viscobond_over_numpy=rate / numpy_rate,
        one_thread_step_s=serial, parallel_speedup=serial / at["step_s"],
        shuffle_seed=SHUFFLE, ordered_step_s=in_order, shuffled_step_s=out_of_order,
        shuffled_over_ordered=out_of_order / in_order,
        shuffled_kinetic_energy_relative_difference=shuffle_diff,
        peer_steps=PEER_STEPS, viscobond_kinetic_energy=energy,
        viscobond_over_lammps_2_ranks=rate / peer_rate["LAMMPS 2 ranks"],
        viscobond_over_yade_best=rate / yade_best,
        jit_size=JIT_SIZE, jit_steps=WARM,
        jit_compile_s=jit["first_s"] - jit["second_s"] if jit else math.nan,
        jit_cached_load_s=memory["first_s"] - memory["second_s"],
        memory_size=memory_size, rss_growth_per_bond=memory["rss_growth"] / nb_max,
        peak_rss_growth_per_bond=memory["peak_growth"] / nb_max,
        peak_rss_growth_per_bond_with_check=memory["peak_growth_check"] / nb_max,
        peak_rss_reset=int(memory["peak_reset"]),
        timestep_critical_s=memory["timestep_critical_s"],
        timestep_refusal_s=memory["timestep_refusal_s"],
        timestep_total_s=memory["timestep_critical_s"] + memory["timestep_refusal_s"],
        timestep_peak_rss_growth_per_bond=memory["timestep_peak_growth"] / nb_max,
        timestep_peak_rss_reset=int(memory["timestep_peak_reset"]),
        timestep_estimate_s=memory["timestep_estimate_s"],
        timestep_branch=memory["timestep_branch"],
        timestep_limit_s=TIMESTEP_LIMITS[0], timestep_limit_bytes_per_bond=TIMESTEP_LIMITS[1],
        rss_over_limits=memory["rss_growth"] / (MEMORY_LIMITS[0] * nb_max
                                                + MEMORY_LIMITS[1] * np_max),
        memory_limit_bytes_per_bond=MEMORY_LIMITS[0],
        memory_limit_bytes_per_particle=MEMORY_LIMITS[1],
        **_scenes_attrs(ds, impact, steps, ROUNDS[mode], pair_step, pair_run),
        wall_time_s=elapsed)
    ds = ds.assign_coords(law=law_names)
    ds["law_bond_updates_per_s"] = ("law", np.array(law_rate), {
        "long_name": f"the {law_n}^3 block with each law (finite viscosity), {threads} threads"})
    ds["law_over_maxwell"] = ("law", np.array(law_rate) / law_rate[0],
                              {"long_name": "the law's rate / Maxwell's"})
    ds["law_plan"] = ("law", law_plans)
    ds.attrs.update(law_size=law_n, law_steps=law_steps, law_rounds=law_rounds,
                    law_tau_steps=LAW_TAU_STEPS, law_kelvin_tau_steps=KELVIN_TAU_STEPS)
    ds["viscobond_over_peer"] = ("peer", rate / ds.peer_bond_updates_per_s.values,
                                 {"long_name": f"viscobond's rate at {compare}^3 "
                                               f"({threads} threads) / the peer's"})
    ds.to_netcdf(os.path.join(out, "benchmark.nc"))
    _plot(out, ds)
    _summary(ds)
    return ds


def _dataset(rows, numpy_diffs, table):
    systems = list(dict.fromkeys(k for r in rows for k in r["shares"]))
    share = np.array([[r["shares"].get(k, 0.0) for k in systems] for r in rows])
    size = ("size",)
    var = lambda key, long_name, unit=None: (size, np.array([r[key] for r in rows]),
                                             {"long_name": long_name,
                                              **({"units": unit} if unit else {})})
    ds = xr.Dataset(
        {"build_s": var("build_s", "scene build time", "s"),
         "setup_s": var("setup_s", "first run(steps=0): pipeline and dt refusal checks", "s"),
         "first_steps_s": var("first_s", f"first {WARM} steps (kernel load)", "s"),
         "chunk_steps": var("chunk", "steps per timed chunk"),
         "run_overhead_s": var("per_run", "run(steps=0) again: plan, start and stop of the "
                                          "systems, paid once per run() call", "s"),
         "step_s": var("step_s", "wall time per step, median of the chunks", "s"),
         "step_s_repeats": (("size", "repeat"), np.array([r["per_step"] for r in rows]),
                            {"long_name": "wall time per step of each chunk", "units": "s"}),
         "bond_updates_per_s": (size, np.array([r["bonds"] / r["step_s"] for r in rows]),
                                {"long_name": "bonds x steps / wall time", "units": "1/s"}),
         "bytes_per_bond": var("bond_bytes", "every Bonds column + fused scratch, per bond",
                               "B"),
         "scratch_bytes_per_bond": var("scratch_bytes", "fused pass scratch per bond", "B"),
         "fixed_scratch_bytes": var("fixed_bytes", "fused pass per-thread chunk scratch", "B"),
         "bytes_per_particle": var("particle_bytes", "every Particles column, per particle",
                                   "B"),
         "share": (("size", "system"), share,
                   {"long_name": "share of the profiled step's wall time"}),
         "numpy_relative_difference": (("quantity",), [numpy_diffs[q] for q in QUANTITIES],
                                       {"long_name": f"max |viscobond - numpy| / max |numpy| "
                                                     f"after {NUMPY_STEPS} steps"}),
         "peer_status": (("peer",), np.array(table["status"], dtype=object)),
         "peer_version": (("peer",), np.array(table["version"], dtype=object)),
         "peer_bond_updates_per_s": (("peer",), np.array(table["rate"], float),
                                     {"units": "1/s"}),
         "peer_wall_s": (("peer",), np.array(table["wall"], float),
                         {"long_name": f"median chunk time scaled to {PEER_STEPS} steps",
                          "units": "s"}),
         "peer_threads": (("peer",), np.array(table["threads"], np.int64),
                          {"long_name": "threads (YADE) or MPI ranks (LAMMPS)"}),
         "peer_kinetic_energy": (("peer",), np.array(table["energy"], float),
                                 {"long_name": f"kinetic energy after {PEER_STEPS} steps "
                                               "(half-step velocities)", "units": "J"}),
         "peer_kinetic_energy_relative_difference": (
             ("peer",), np.array(table["diff"], float),
             {"long_name": "|peer - viscobond| / viscobond"})},
        coords={"size": ("size", [r["n"] for r in rows], {"long_name": "spheres per edge"}),
                "bonds": ("size", [r["bonds"] for r in rows]),
                "particles": ("size", [r["particles"] for r in rows]),
                "repeat": np.arange(len(rows[0]["per_step"])),
                "system": systems, "quantity": list(QUANTITIES),
                "peer": np.array([p[0] for p in PEERS], dtype=object)})
    return ds


def _median(values):
    """Median of the finite values, nan if none (no warning)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def _ratio(a, b):
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


#: what differs between the codes' models (written into the attrs, printed)
CHAIN_MODELS = (
    "viscobond Maxwell: the README scene (eta 1e3 Pa s, exponential relaxation, c 0.3); the "
    "peers have no Maxwell bond, so they run the elastic limit (eta = inf) with the bond "
    "stiffnesses E A / L_init, G A / L_init, E I / L_init, G J / L_init of viscobond's bond "
    "(surface length L_init) and are compared with viscobond elastic at the same damping. "
    "YADE: CohFrictPhys beams (total-form moments), NewtonIntegrator damping = viscobond's "
    "LocalDamping definition, the tip pre-kicked so that its first step is leapfrog's half "
    "kick. LAMMPS: bpm/rotational (Wang's total-form beam), velocity Verlet, "
    "fix damping/cundall (sign of F v at the half-step velocity, sign(0) = +1; YADE and "
    "viscobond: sign of F (v + F dt / 2m)).")
IMPACT_MODELS = (
    "viscobond: Maxwell bonds (eta 5e5 Pa s: tau_n = 1 ms, tau_t = 2.5 ms, of the order of "
    "the 0.6 ms run), breakage when sigma = F_n/A + |M_t| R_b/I >= sigma_max or "
    "tau = |F_t|/A + |M_n| R_b/J >= tau_max; broken pairs become Hertz-Mindlin contacts. "
    "The peers' bonds are elastic (no relaxation), with viscobond's stiffnesses: compare "
    "them with viscobond elastic (the same run at eta = inf). "
    "YADE: breaks in tension (F_n > sigma_max A, the interaction erased) or shear "
    "(|F_t| > tau_max A, then a frictional contact with the bond's normal stiffness until the "
    "pair separates); moments are not in its criterion; contacts Law2_ScGeom_MindlinPhys_"
    "Mindlin with viscobond's normal dashpot, tangential dashpot = the normal one (viscobond: "
    "sqrt(S_t/S_n) = 0.93 of it), wall material chosen so YADE's wall (a sphere of R* = r/2) "
    "has viscobond's stiffnesses. LAMMPS: bpm/rotational breaks when Fr/Fcr + |Fs|/Fcs + "
    "|Tt|/Tct + |Tb|/Tcb >= 1 (all four loads summed; viscobond's is the max of the tensile "
    "and shear stress sums), broken pairs join pair granular (hertz/material, mindlin/force, "
    "Tsuji damping matched to viscobond's dashpots, limit_damping) and fix wall/gran with the "
    "same model; its fracture also changes with the MPI decomposition.")


def _scenes_dataset(chain, impact, cases, steps):
    """The chain, impact and where-the-time-goes tables as a Dataset."""
    obj = lambda v: np.array(v, dtype=object)
    labels = [r[0] for r in CHAIN_RUNS]
    step = [_median(r) for r in chain["rounds"]]
    ref = {d: labels.index(f"viscobond elastic{'' if d else ', c = 0'}") for d in (True, False)}
    tip = np.array(chain["tip"], float)
    tip_diff = [abs(tip[k] - tip[ref[bool(r[3])]]) / abs(tip[ref[bool(r[3])]])
                if math.isinf(r[2]) and math.isfinite(tip[k]) else math.nan
                for k, r in enumerate(CHAIN_RUNS)]
    base = step[ref[True]]
    i_labels = [r[0] for r in IMPACT_RUNS]
    i_step = [_median(r) for r in impact["rounds"]]
    samples = len(impact["broken_samples"][0])
    systems = list(dict.fromkeys(k for *_, c in cases for k in c))
    per_system = np.array([[c.get(k, 0.0) for k in systems] for *_, c in cases])
    case_step = np.array([t for _, t, _, _ in cases])
    sample_steps = np.cumsum(peers.common.chunks(steps["impact"], IMPACT_SAMPLES))
    return xr.Dataset(
        {"chain_status": (("chain_run",), obj(chain["status"])),
         "chain_version": (("chain_run",), obj(chain["version"])),
         "chain_code": (("chain_run",), obj([r[1] for r in CHAIN_RUNS])),
         "chain_viscosity": (("chain_run",), np.array([r[2] for r in CHAIN_RUNS]),
                             {"long_name": "bond viscosity (inf: elastic)", "units": "Pa s"}),
         "chain_run_counts": (("chain_run",), obj(chain["run_counts"]),
                              {"long_name": "viscobond: scene.run_counts of the last timed "
                                            "chunk (how the engine ran it)"}),
         "chain_damping": (("chain_run",), np.array([r[3] for r in CHAIN_RUNS]),
                           {"long_name": "Cundall local damping coefficient"}),
         "chain_step_s": (("chain_run",), np.array(step),
                          {"long_name": "wall time per step (median chunk; median over "
                                        "rounds), 1 thread or rank", "units": "s"}),
         "chain_step_s_rounds": (("chain_run", "round"), np.array(chain["rounds"], float),
                                 {"long_name": "wall time per step of each round",
                                  "units": "s"}),
         "chain_time_over_viscobond": (("chain_run",), np.array([_ratio(t, base) for t in step]),
                                       {"long_name": "time per step / viscobond elastic's"}),
         "chain_tip_deflection": (("chain_run",), tip,
                                  {"long_name": "tip displacement along the load after the "
                                                "run", "units": "m"}),
         "chain_tip_relative_difference": (("chain_run",), np.array(tip_diff),
                                           {"long_name": "|tip - viscobond elastic's (same "
                                                         "damping)| / viscobond elastic's"}),
         "impact_status": (("impact_run",), obj(impact["status"])),
         "impact_version": (("impact_run",), obj(impact["version"])),
         "impact_threads": (("impact_run",), np.array(impact["threads"], np.int64),
                            {"long_name": "threads (viscobond, YADE) or MPI ranks (LAMMPS)"}),
         "impact_viscosity": (("impact_run",), np.array([r[3] for r in IMPACT_RUNS]),
                              {"long_name": "bond viscosity (inf: elastic)", "units": "Pa s"}),
         "impact_step_s": (("impact_run",), np.array(i_step),
                           {"long_name": "wall time per step (the run's chunks summed; "
                                         "median over rounds)", "units": "s"}),
         "impact_step_s_rounds": (("impact_run", "round"), np.array(impact["rounds"], float),
                                  {"long_name": "wall time per step of each round",
                                   "units": "s"}),
         "impact_time_over_viscobond": (("impact_run",),
                                        np.array([_ratio(t, i_step[0]) for t in i_step]),
                                        {"long_name": "time per step / viscobond 1 thread's"}),
         "impact_broken": (("impact_run",), np.array(impact["broken"], np.int64),
                           {"long_name": "bonds broken at the end (-1: not run)"}),
         "impact_broken_samples": (("impact_run", "sample"),
                                   np.array(impact["broken_samples"], np.int64),
                                   {"long_name": "bonds broken by the sample's step"}),
         "impact_contact_samples": (("impact_run", "sample"),
                                    np.array(impact["contact_samples"], np.int64),
                                    {"long_name": "overlapping pairs not bonded (geometry)"}),
         "impact_wall_contact_samples": (("impact_run", "sample"),
                                         np.array(impact["wall_contact_samples"], np.int64),
                                         {"long_name": "particles overlapping the wall"}),
         "impact_run_counts": (("impact_run",), obj(impact["run_counts"]),
                               {"long_name": "viscobond: scene.run_counts of the last "
                                             "timed chunk (how the engine ran it)"}),
         "impact_kinetic_energy": (("impact_run",), np.array(impact["energy"], float),
                                   {"long_name": "kinetic energy at the end (LAMMPS: "
                                                 "full-step velocities)", "units": "J"}),
         "case_step_s": (("case",), case_step,
                         {"long_name": "wall time per step of the profiled run (every "
                                       "system timed, stepped from Python)", "units": "s"}),
         "case_timed_step_s": (("case",), np.array([t for _, _, t, _ in cases]),
                               {"long_name": "wall time per step of the timed runs",
                                "units": "s"}),
         "case_system_s": (("case", "case_system"), per_system,
                           {"long_name": "seconds per step in each system", "units": "s"}),
         "case_share": (("case", "case_system"), per_system / case_step[:, None],
                        {"long_name": "share of the profiled step's wall time"})},
        coords={"chain_run": obj(labels), "impact_run": obj(i_labels),
                "round": np.arange(len(chain["rounds"][0])),
                "sample": np.arange(samples),
                "sample_step": ("sample", sample_steps, {"long_name": "steps done"}),
                "case": obj([c for c, *_ in cases]), "case_system": obj(systems)})


def _scenes_attrs(ds, impact, steps, rounds, pair_step, pair_run):
    """The attrs of the chain, impact and two-sphere results; ``impact`` the
    dict of :func:`impact_runs` (its viscobond runs' intact flags)."""
    from viscobond.studies.cantilever import creep_rate

    chain_t = dict(zip(ds.chain_run.values, ds.chain_step_s.values))
    impact_t = dict(zip(ds.impact_run.values, ds.impact_step_s.values))
    broken = dict(zip(ds.impact_run.values, ds.impact_broken.values))
    one, two = int(broken["viscobond 1 thread"]), int(broken["viscobond 2 threads"])
    flags = [impact["intact"][k] for k, r in enumerate(IMPACT_RUNS)
             if r[1] == "viscobond" and r[3] == peers.IMPACT["viscosity"]]
    same = all(f == flags[0] for f in flags if f is not None)
    static = peers.chain_static_deflection()
    rate = creep_rate(peers.CHAIN_SPHERES - 1, float(np.linalg.norm(peers.CHAIN_LOAD)),
                      peers.CHAIN_VISCOSITY, radius=peers.RADIUS,
                      radius_ratio=peers.BOND_RATIO, young=peers.YOUNG, poisson=peers.POISSON,
                      density=peers.DENSITY)
    with np.load(peers.IMPACT_SCENE) as g:
        particles, bonds = len(g["radius"]), len(g["bond_i"])
    return dict(
        rounds=rounds, chain_steps=steps["chain"], chain_dt_s=peers.DT,
        chain_load_n=float(np.linalg.norm(peers.CHAIN_LOAD)),
        chain_static_deflection_m=static,
        chain_creep_estimate_m=static + rate * steps["chain"] * peers.DT,
        chain_models=CHAIN_MODELS,
        chain_yade_over_viscobond=_ratio(chain_t["YADE -j1"], chain_t["viscobond elastic"]),
        chain_lammps_over_viscobond=_ratio(chain_t["LAMMPS 1 rank"],
                                           chain_t["viscobond elastic"]),
        impact_steps=steps["impact"], impact_dt_s=peers.IMPACT["dt"],
        impact_particles=particles, impact_bonds=bonds, impact_models=IMPACT_MODELS,
        impact_broken_viscobond_1_thread=one, impact_broken_viscobond_2_threads=two,
        impact_same_bonds_broken_at_1_and_2_threads=int(same),
        impact_yade_over_viscobond=_ratio(impact_t["YADE -j1"], impact_t["viscobond 1 thread"]),
        impact_lammps_over_viscobond=_ratio(impact_t["LAMMPS 1 rank"],
                                            impact_t["viscobond 1 thread"]),
        impact_broken_viscobond_elastic=int(broken["viscobond elastic"]),
        impact_viscobond_2_threads_speedup=_ratio(impact_t["viscobond 1 thread"],
                                                  impact_t["viscobond 2 threads"]),
        pair_step_s=pair_step, pair_run_overhead_s=pair_run)


def _short(system):
    """'BondKinematics() + BondForce(...)' -> 'BondKinematics + BondForce'."""
    return " + ".join(part.split("(")[0] for part in system.split(" + "))


def _summary(ds):
    a = ds.attrs
    print(f"benchmark: {a['law']} at eta = inf, breakage on (strengths {a['strength_pa']:g} "
          f"Pa), dt {a['dt_s']:g} s, {a['threads']} threads, {a['machine_cpus']} CPUs; "
          f"{a['wall_time_s']:.0f} s; load average {a['machine_load_average']:.1f} at the start, "
          f"{a['machine_load_average_end']:.1f} at the end")
    systems = list(ds.system.values)
    heads = [_short(s).replace("BondKinematics + BondForce + BondBreakage", "bond pass")
             .strip()
             for s in systems]
    print(f"  {'n^3':>4}{'bonds':>10}{'particles':>10}{'build s':>9}{'setup s':>9}"
          f"{'run(0) s':>9}{'step ms':>10}{'bond upd/s':>12}{'B/bond':>8}{'B/part':>8}  "
          + "".join(f"{h[:12]:>13}" for h in heads))
    for k in range(ds.sizes["size"]):
        d = ds.isel(size=k)
        print(f"  {int(d['size']):>4}{int(d.bonds):>10}{int(d.particles):>10}"
              f"{float(d.build_s):9.2f}{float(d.setup_s):9.2f}{float(d.run_overhead_s):9.3f}"
              f"{1e3 * float(d.step_s):10.3f}"
              f"{float(d.bond_updates_per_s):12.3g}{float(d.bytes_per_bond):8.1f}"
              f"{float(d.bytes_per_particle):8.1f}  "
              + "".join(f"{float(v):13.1%}" for v in d.share.values))
    print(f"  plan: {a['active_systems']}; neighbour search / contact systems: "
          f"{a['neighbour_search_systems']}")
    print(f"  scaling exponent (time per step ~ bonds^p, {a['scaling_fit_bonds_min']:.3g} to "
          f"{a['scaling_fit_bonds_max']:.3g} bonds): p = {a['scaling_exponent']:.3f}")
    n = a["compare_size"]
    print(f"  numpy step at {n}^3: {1e3 * a['numpy_step_s']:.2f} ms "
          f"({a['numpy_bond_updates_per_s']:.3g} bond upd/s); viscobond / numpy = "
          f"{a['viscobond_over_numpy']:.1f}; states after {a['numpy_steps']} steps agree to "
          f"{a['numpy_max_relative_difference']:.2g} (relative)")
    print(f"  JIT: compile {a['jit_compile_s']:.1f} s (fresh cache), cached load "
          f"{a['jit_cached_load_s']:.2f} s ({a['jit_size']}^3, first {a['jit_steps']} steps)")
    print(f"  memory at {a['memory_size']}^3 (subprocess): RSS growth "
          f"{a['rss_growth_per_bond']:.0f} B/bond (all state; "
          f"{a['rss_over_limits']:.0%} of {a['memory_limit_bytes_per_bond']} B/bond + "
          f"{a['memory_limit_bytes_per_particle']} B/particle), peak "
          f"{a['peak_rss_growth_per_bond']:.0f} B/bond, with the refusal check "
          f"{a['peak_rss_growth_per_bond_with_check']:.0f} B/bond")
    print(f"  time-step estimate at {a['memory_size']}^3 (the memory subprocess): "
          f"critical_timestep {a['timestep_critical_s']:.2f} s + refusal check "
          f"{a['timestep_refusal_s']:.2f} s = {a['timestep_total_s']:.2f} s (target < "
          f"{a['timestep_limit_s']:g} s), peak RSS growth "
          f"{a['timestep_peak_rss_growth_per_bond']:.0f} B/bond (target < "
          f"{a['timestep_limit_bytes_per_bond']} B/bond); dt {a['timestep_estimate_s']:.6g} s "
          f"({a['timestep_branch']})")
    print(f"  bond laws at {a['law_size']}^3, finite viscosity (eta / E = "
          f"{a['law_tau_steps']:g} dt), {a['threads']} threads, median of {a['law_rounds']} "
          f"interleaved rounds of {a['law_steps']} steps:")
    for k in range(ds.sizes["law"]):
        d = ds.isel(law=k)
        print(f"    {str(d.law.values):<24}{float(d.law_bond_updates_per_s):12.3g} bond upd/s"
              f"{float(d.law_over_maxwell):8.2f} x Maxwell   plan: {d.law_plan.values}")
    print(f"  particles and bonds shuffled at {n}^3: {1e3 * a['shuffled_step_s']:.2f} ms/step "
          f"against {1e3 * a['ordered_step_s']:.2f} in order (x{a['shuffled_over_ordered']:.2f}, "
          f"alternating chunks); kinetic energies agree to "
          f"{a['shuffled_kinetic_energy_relative_difference']:.2g}")
    if not a["smoke"]:
        print(f"  1 thread at {n}^3: {1e3 * a['one_thread_step_s']:.2f} ms/step; parallel "
              f"speed-up x{a['parallel_speedup']:.2f} at {a['threads']} threads")
        print(f"  peers at {n}^3, {a['peer_steps']} steps (viscobond kinetic energy "
              f"{a['viscobond_kinetic_energy']:.6g} J):")
        print(f"    {'peer':<16}{'bond upd/s':>12}{'viscobond / peer':>18}{'KE rel diff':>13}"
              f"  status")
        for k in range(ds.sizes["peer"]):
            d = ds.isel(peer=k)
            print(f"    {str(d.peer.values):<16}{float(d.peer_bond_updates_per_s):12.3g}"
                  f"{float(d.viscobond_over_peer):18.2f}"
                  f"{float(d.peer_kinetic_energy_relative_difference):13.2g}  "
                  f"{d.peer_status.values} {d.peer_version.values}")
    print(f"  ratios at {n}^3 ({a['threads']} threads): viscobond / LAMMPS 2 ranks = "
          f"{a['viscobond_over_lammps_2_ranks']:.2f}, / YADE best = "
          f"{a['viscobond_over_yade_best']:.2f}, / numpy = {a['viscobond_over_numpy']:.1f}")
    _summary_scenes(ds)


def _summary_scenes(ds):
    """Print the chain, impact and where-the-time-goes tables."""
    a = ds.attrs
    print(f"  cantilever chain (5 spheres, 4 bonds, end load {a['chain_load_n']:g} N, "
          f"{a['chain_steps']} steps of {a['chain_dt_s']:g} s, 1 thread / rank, medians of "
          f"{a['rounds']} interleaved rounds); tip deflection after the run (closed-form "
          f"static {a['chain_static_deflection_m']:.4g} m, Maxwell creep estimate "
          f"{a['chain_creep_estimate_m']:.4g} m):")
    print(f"    {'run':<26}{'us/step':>9}{'x viscobond':>13}{'tip [m]':>13}{'rel. diff':>11}"
          f"  status")
    for k in range(ds.sizes["chain_run"]):
        d = ds.isel(chain_run=k)
        reference = str(d.chain_code.values) == "viscobond" and math.isinf(d.chain_viscosity)
        diff = "ref" if reference else f"{float(d.chain_tip_relative_difference):.2g}"
        print(f"    {str(d.chain_run.values):<26}{1e6 * float(d.chain_step_s):9.2f}"
              f"{float(d.chain_time_over_viscobond):13.2f}{float(d.chain_tip_deflection):13.6g}"
              f"{diff:>11}  {d.chain_status.values} {d.chain_version.values}")
    steps = a["impact_steps"]
    print(f"  impact ({a['impact_particles']} spheres, {a['impact_bonds']} bonds, wall z = 0, "
          f"{steps} steps of {a['impact_dt_s']:g} s, medians of {a['rounds']} interleaved "
          f"rounds); broken bonds and contacts (overlapping unbonded pairs / particles on the "
          f"wall, by geometry) at steps {', '.join(str(int(v)) for v in ds.sample_step.values)}:")
    print(f"    {'run':<22}{'us/step':>9}{'x viscobond':>13}{'broken':>8}  {'broken by step':<32}"
          f"{'contacts':<28}{'wall':<22}{'KE end [J]':>11}  status")
    for k in range(ds.sizes["impact_run"]):
        d = ds.isel(impact_run=k)
        row = lambda v: " ".join(str(int(x)) for x in v.values)
        print(f"    {str(d.impact_run.values):<22}{1e6 * float(d.impact_step_s):9.1f}"
              f"{float(d.impact_time_over_viscobond):13.2f}{int(d.impact_broken):8d}  "
              f"{row(d.impact_broken_samples):<32}{row(d.impact_contact_samples):<28}"
              f"{row(d.impact_wall_contact_samples):<22}{float(d.impact_kinetic_energy):11.4g}  "
              f"{d.impact_status.values} {d.impact_version.values}")
    print(f"    viscobond broke {a['impact_broken_viscobond_1_thread']} bonds at 1 thread, "
          f"{a['impact_broken_viscobond_2_threads']} at 2 (the same bonds: "
          f"{'yes' if a['impact_same_bonds_broken_at_1_and_2_threads'] else 'NO'}); 2-thread "
          f"speed-up x{a['impact_viscobond_2_threads_speedup']:.2f}")
    print(f"  almost empty pipeline (two free spheres, one bond, 1 thread): "
          f"{1e6 * a['pair_step_s']:.2f} us/step; run(steps=0) {1e6 * a['pair_run_overhead_s']:.0f}"
          f" us")
    print("  where the step goes (one profiled viscobond run per scene, which times each "
          "system from Python; us per step and share; 'timed': the unprofiled runs above):")
    for k in range(ds.sizes["case"]):
        d = ds.isel(case=k)
        parts = [(_short(str(sy)).replace("BondKinematics + BondForce + BondBreakage",
                                           "bond pass")
                  .replace("BondKinematics + BondForce", "bond pass").strip(), float(t), float(f))
                 for sy, t, f in zip(ds.case_system.values, d.case_system_s.values,
                                     d.case_share.values) if t > 0]
        print(f"    {str(d.case.values):<34}timed {1e6 * float(d.case_timed_step_s):9.2f}, "
              f"profiled {1e6 * float(d.case_step_s):9.2f} us = "
              + ", ".join(f"{n} {1e6 * t:.2f} ({f:.0%})" for n, t, f in parts))
    print(f"  models: chain: {a['chain_models']}")
    print(f"  models: impact: {a['impact_models']}")


@style()
def _plot(out, ds):
    fig, axes = figure(nrows=1, ncols=3, figsize=(16, 4.8))
    a = ds.attrs
    bonds = ds.bonds.values
    n = a["compare_size"]
    at = int(ds.bonds.sel(size=n))
    ax = axes[0]
    ax.loglog(bonds, ds.bond_updates_per_s, "o-", color="tab:blue",
              label=f"viscobond, {a['threads']} threads")
    ax.loglog([at], [a["numpy_bond_updates_per_s"]], "s", color="tab:gray",
              label="numpy (vectorised)")
    if math.isfinite(a["one_thread_step_s"]):
        ax.loglog([at], [at / a["one_thread_step_s"]], "o", mfc="none", color="tab:blue",
                  label="viscobond, 1 thread")
    for k, marker in zip(range(ds.sizes["peer"]), ("v", "^", "<", ">")):
        rate = float(ds.peer_bond_updates_per_s[k])
        if math.isfinite(rate):
            ax.loglog([at], [rate], marker, label=str(ds.peer.values[k]))
    ax.set(xlabel=label("bonds", "1"), ylabel=label("bond updates per second", "1/s"),
           title=f"Rate (peers and numpy at {n}$^3$)")
    ax.legend()
    ax = axes[1]
    ax.loglog(bonds, ds.step_s, "o", color="tab:blue", label="viscobond (median)")
    lo, hi = a["scaling_fit_bonds_min"], a["scaling_fit_bonds_max"]
    x = np.geomspace(lo, hi, 20)
    ax.loglog(x, np.exp(a["scaling_offset"]) * x ** a["scaling_exponent"], "k--",
              label=f"fit: slope {a['scaling_exponent']:.3f}")
    ax.set(xlabel=label("bonds", "1"), ylabel=label("wall time per step", "s"),
           title="Time per step")
    ax.legend()
    ax = axes[2]
    bottom = np.zeros(ds.sizes["size"])
    labels = [f"{int(s)}$^3$" for s in ds["size"].values]
    for system in ds.system.values:
        v = ds.share.sel(system=system).values
        ax.bar(labels, v, bottom=bottom, label=_short(str(system)))
        bottom += v
    ax.set(xlabel=label("block size", "spheres"), ylabel=label("share of the step", "1"),
           ylim=(0, 1.05),
           title=f"Where the step goes (neighbour search systems: "
                 f"{a['neighbour_search_systems']})")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
    fig.suptitle(f"Bonded block: {a['law']}, eta = inf, breakage on; dt {a['dt_s']:g} s; "
                 f"{a['machine_cpus']} CPUs")
    save(fig, out, "benchmark.png")
