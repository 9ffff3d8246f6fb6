"""Work-precision study: error against run time of the Maxwell bond's
relaxation updates on reference problems with exact answers (REFERENCE.md
"Work-precision").

Variants
--------
The Maxwell law's ``relaxation`` option, F <- a T F + g k A / L_init dd per
step, z = dt / tau (SPEC.md; systems/bond_laws/maxwell.py), all with the same
leapfrog integration and half-step increments:

- ``explicit`` (the sheet's): a = 1 - z, g = 1; first order, and with
  leapfrog stable only while (dt w0)^2 + 2 z < 4;
- ``exponential``: a = e^-z, g = (1 - e^-z) / z, exact for a constant rate
  over the step; second order, no viscous limit;
- ``trapezoidal`` (Crank-Nicolson): a = (1 - z / 2) / (1 + z / 2),
  g = 1 / (1 + z / 2); second order, with leapfrog stable while dt w0 < 2
  for every tau (trace 1 + a - g W, det a of the (dt v, dt^2 F / m) map,
  W = (dt w0)^2: stable iff W < 2 (1 + a) / g = 4).

Problems and their exact answers
--------------------------------
Material of studies/cantilever.py (1 mm spheres of 2500 kg/m^3, bonds of half
the radius, E = 1e8 Pa, nu = 0.3); tau_n = eta / E, tau_t = eta / G.

*axial_ramp*: one bond, sphere 0 clamped, sphere 1 prescribed to move away
along the axis at a constant v, no inertia. Continuous Maxwell:
F(t) = k_a v tau_n (1 - e^(-t / tau_n)); the exponential update is exact
(round-off), the explicit one gives k_a v tau [1 - (1 - z)^k], the
trapezoidal one k_a v tau [1 - a^k] (tests/systems/test_maxwell_analytic.py).
There is no critical step without inertia: dt is given over 2 / w0 of the
same bond with sphere 1 free (w0 = sqrt(k_a / m)), and w0 tau_n = 2 as for
*creep_pair*, so z = dt / tau_n runs over 0.8 ... 0.01. Error: F_n over
k_a v tau_n.

*creep_pair*: the same bond with sphere 1 free (rotations held, axial by
symmetry) under a constant pull P from rest: m x'' = P - F,
F' = k_a x' - F / tau_n, exact by the matrix exponential of the linear
system below (REFERENCE.md "Two particles with inertia"). w0 tau_n = 2: the
explicit update's limit (dt w0)^2 + 2 dt / tau_n < 4 is dt = 0.78 (2 / w0),
so the coarsest point, 0.8, is beyond it. Error: the elongation over the
elastic one, P / k_a (the creep makes x grow without bound; the errors
settle once the transient has died: steady creep F = P, x' = P / (k_a tau)
is a fixed point of every variant).

*cantilever*: 6 spheres (5 bonds) along x, sphere 0 clamped, a transverse
load P along y on the last centre from rest, Maxwell bonds with
w1 tau_t = 2 (w1 the first bending mode), run for one first period. The
deflection is dominated by bending (203 times the shear part, statically),
and the bending moments do not relax (``relax_moments=False``, SPEC's
default): only the shear springs and the axial force, which is of second
order, are viscoelastic. Error: the y displacements of the free spheres over
their largest reference value. So the explicit update's O(z) error acts on
~1/200 of the answer (its excess over the exponential error is ~5e-3 z) and
leapfrog's O(dt^2) error, the same for every variant, dominates down to
dt ~ 0.1 dt_crit: the explicit curve is close to the others at coarse dt
and the gain of the second-order updates only grows as dt falls. The study
shows that this is the cause, not the problem: it reruns the cantilever
(untimed, at the coarsest dt and at ~0.1) with ``relax_moments=True`` and
its own answer, where the whole deflection relaxes
(``cantilever_relax_moments_*`` attrs).

*axial_chain*: 40 spheres along x, sphere 39 clamped, rotations held, a
smooth velocity pulse v_k = V exp(-k^2 / (2 sigma^2)) (sigma = 3 spheres)
on the free end, from rest otherwise: the pulse runs to the clamp and back
(80 / w0), w0 tau_n = 20 (a pulse frequency of ~0.3 w0 relaxes by about a
factor e^-2 over the run). Error: the x displacements over their largest
reference value.

*The linearised system* (exact for the axial problems, whose bonds stay
along x: T is the identity and the increments are exactly v_n dt; for the
cantilever up to the geometric non-linearity, checked below). Coordinates
q = (x_k, theta_k) of the free degrees of freedom, per bond (i, j, r_c) the
midpoint slip u = B_u q = x_j - x_i + r_c x (theta_i + theta_j) / 2 and the
relative rotation phi = B_phi q = theta_i - theta_j (tests/linearised.py's
matrices). The bond state is S_u = F_n + F_t (the force on particle i) and
S_phi = -(M_n + M_t); with C_u = k_a n n^T + k_s (1 - n n^T),
C_phi = k_tor n n^T + k_b (1 - n n^T) and R = n n^T / tau_n +
(1 - n n^T) / tau_t::

    q' = v,   M v' = -B_u^T S_u - B_phi^T S_phi + P,
    S_u' = C_u B_u v - R S_u,   S_phi' = C_phi B_phi v

(SPEC's loads: the shear lever (r_c / 2) x F_t on both spheres is
-(dB_u / dtheta)^T S_u, the restoring moments -B_phi^T S_phi). With
y = (q, v, S_u, S_phi, 1) this is y' = A y, so y(t_s) = expm(A Delta)^s y(0)
at the sample times t_s = s Delta (scipy's expm after a diagonal balancing
of A Delta: the state mixes metres, radians, newtons and N m). The
geometric non-linearity of the cantilever (the bonds and their stored
states turning with the deflection) is symmetric under P -> -P, y -> -y, so
the transverse deflection is odd in P and its relative error O((u / L)^2); the
study checks it: the largest difference between the run at P and twice the
run at P / 2 (the same dt, exponential) over the largest deflection,
``cantilever_nonlinearity`` in the attrs.

The sweep
---------
Samples every Delta = m0 0.8 dt_crit (m0 = 1; 4 for the cantilever, whose
period is ~400 critical steps); each dt = 0.8 dt_crit / m, m from 1 to 80
log-spaced integers (dt / dt_crit = 0.8 ... 0.01, 11 points; 4 points down to
0.025 with ``smoke``), so the Recorder with the trigger every(m m0) samples
every run at the same times t_s. dt_crit is the exact leapfrog limit
2 / w_max of the linearised elastic problem (:func:`engine.critical_timestep`,
a bound never above it, is stored too). Error: the largest deviation from
the reference over all samples and components, over the problem's scale
(above).

Unstable points are kept and marked: a run that goes non-finite
(NonFiniteError) or ends with an error of 1 or more (the error is relative
to the size of the answer: such a run is not an approximation of it) is
unstable. Every run uses ``insist=True`` (the engine refuses explicit steps
it knows to be unstable). Here only the explicit point beyond its limit is,
and it is far beyond the threshold (the step map's spectral radius is 1.19
there: 1.19^100 ~ 4e7).

Timing
------
Only the stepping is timed: runs without the Recorder, from the initial
state, JIT warmed (a short run of each variant first), the garbage
collector off. The variants take turns at each dt, so a change of load on
the (shared) machine hits all of them alike; each gets at least 3 runs (1
with ``smoke``) and more, up to 15, while its total is under 0.5 s
(0.05 s); the median is kept, less the fixed cost of a ``Scene.run`` call
(pipeline check, start and stop of the systems: the median of runs of 0
steps, ~1 ms). The error comes from one more, untimed, run with the
Recorder: the runs are deterministic, so it is the same trajectory.
Measured on this machine (30-sphere chain, ~33 us a step): a Recorder on
every(100) / every(10) / every(1) adds about 2 / 4 / 12 % to the stepping,
and sampling by separate ``Scene.run`` calls costs ~1.2 ms a call, +75 % at
100 steps a chunk; either would be timed with the stepping, so neither is
in the timed runs. All variants cost the same per step (the relaxation
factors are a few flops against a Python-level loop over the systems), so
at equal dt the times differ only by noise, and the speed-up at equal
error is the ratio of the steps each variant needs.

At equal error, the time each variant needs is read off its curve by
log-log interpolation between the stable points (coarse to fine, the first
crossing), at the half decades 10^-0.5 ... 10^-8; where a curve's coarsest
stable point is already below the level, its time there is an upper bound
on the time needed (the speed-up printed with ">" or "<"). The same is
done with the steps in place of the time (``speedup_steps``): the
noise-free form, since a step costs the same in every variant. Observed
orders: the slope of a least-squares
line of log error against log dt over the stable points with
dt / dt_crit <= 0.3 (the asymptotic range) and error above 1e-11 (the
round-off level of these answers).

Results (full size; this machine, 2 cores shared with other jobs, load
1.5-5 during the run, so the times scatter by tens of per cent; the steps
ratios are exact)
-----------------------------------------------------------------------
Observed orders: explicit 1.04 / 1.01 / 1.17 / 1.02 (ramp, creep pair,
cantilever, chain), exponential exact / 2.00 / 1.97 / 2.00, trapezoidal
2.00 / 2.01 / 1.97 / 2.00. Explicit relaxation at dt = 0.8 dt_crit on the
creep pair is unstable (error 1.8e15), as predicted (limit 0.78). Speed-up
of exponential over explicit relaxation at equal error, time (steps):

- ramp: > 1.8 (1.8) at 1e-1, > 22 (4.9) at 3e-2, > 100 (15) at 1e-2
  (exponential is exact: its cheapest run reaches every level);
- creep pair: > 2.8 (2.5) at 3e-1, 6.8 (5.3) at 1e-1, 11 (9.5) at 3e-2,
  14 (17) at 1e-2;
- axial chain: > 1.6 (1.6) at 1e-2, > 4.4 (4.5) at 3e-3, 10 (8) at 1e-3,
  35 (14) at 3e-4;
- cantilever: 1.3 (1.1) at 1e-4, 1.5 (1.2) at 3e-5, 1.7 (1.4) at 1e-5,
  1.9 (1.9) at 3e-6, 3.0 (3.2) at 1e-6.

So exponential relaxation reaches a given error faster wherever the
explicit update's first-order relaxation error dominates, which on the
ramp, the creep pair and the chain is the whole sweep from 0.8 dt_crit
down, and the gain grows as the error falls (the orders differ by one).
The cantilever is the exception at coarse dt, for the reason given above:
its explicit error exceeds the exponential one by only ~5e-3 z (z =
dt / tau_t; 1.28e-4 against 1.12e-4 at 0.8 dt_crit, both mostly leapfrog's
error), so the gain is 1.1-1.3 there and
reaches 3 only at errors of 1e-6 (dt ~ 0.02 dt_crit). With
``relax_moments=True`` the explicit error is 189 times the exponential
one at 0.8 dt_crit (1.2e-3 against 6.2e-6) and 238 times at 0.11. The
trapezoidal update performs like the exponential one everywhere except on
the ramp, where the exponential update is exact and the trapezoidal one
is second order.
"""

from __future__ import annotations

import gc
import math
import os
import time as _time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import xarray as xr
from matplotlib.ticker import NullFormatter
from scipy.linalg import expm, matrix_balance

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, critical_timestep, default_pipeline, every
from viscobond.studies.analysis import bond_stiffness
from viscobond.studies.plotting import figure, label_axes, save, style
from viscobond.systems import PointLoad, Recorder
from viscobond.systems.bond_laws import Maxwell

MATERIAL = {"radius": 1e-3, "density": 2500.0, "radius_ratio": 0.5, "young": 1e8,
            "poisson": 0.3}
VARIANTS = ("explicit", "exponential", "trapezoidal")
PROBLEMS = ("axial_ramp", "creep_pair", "cantilever", "axial_chain")
#: A run whose error reaches this (relative to the answer's size) is unstable.
UNSTABLE_ERROR = 1.0
#: Orders are fitted over dt / dt_crit up to this, errors above ROUNDOFF.
ASYMPTOTIC = 0.3
ROUNDOFF = 1e-11
#: Error levels at which the speed-up at equal error is reported.
LEVELS = 10.0 ** -np.arange(0.5, 8.01, 0.5)
#: dt / dt_crit of the coarsest point, and the coarsest over the finest dt
#: (full size and smoke).
COARSEST, SPAN, SMOKE_SPAN = 0.8, 80.0, 32.0
#: Timed runs per point: at least (full, smoke) ones, more while their total
#: is below TIMING_BUDGET [s], at most MAX_REPEATS.
REPEATS, TIMING_BUDGET, MAX_REPEATS = (3, 1), (0.5, 0.05), 15


# -- the exact answers -------------------------------------------------------------------
def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def dofs(particles):
    """Mask of the free degrees of freedom (x_k, theta_k) of every particle, (6 n,)."""
    return ~np.repeat(np.stack([particles.fixed_translation, particles.fixed_rotation], 1),
                      3, axis=1).ravel()


def linear_system(particles, bonds, loads=(), relax_moments=False):
    """The linearised bonded scene with its bond states (module docstring).

    Parameters
    ----------
    particles : Particles
        Positions [m], masses [kg], inertias [kg m2], velocities [m s-1,
        rad s-1] (the initial state) and fixed flags (fixed degrees of
        freedom are left out: they must be at rest).
    bonds : Bonds
        Material columns and ``viscosity`` [Pa s] (inf: elastic); the state
        starts at zero.
    loads : sequence of PointLoad
        Constant forces [N] (torques [N m]) on the listed particles.
    relax_moments : bool
        The Maxwell law's option: S_phi relaxes too, M_n with tau_t and M_t
        with tau_n (R_phi = n n^T / tau_t + (1 - n n^T) / tau_n).

    Returns
    -------
    A : ndarray (2 f + 6 nb + 1, 2 f + 6 nb + 1)
        y' = A y for y = (q, v, S_u, S_phi, 1), f free degrees of freedom [SI].
    y0 : ndarray
        The initial state.
    K, M : ndarray (f, f), (f,)
        The elastic stiffness B_u^T C_u B_u + B_phi^T C_phi B_phi and the
        masses and inertias.
    """
    k = bond_stiffness(bonds)
    n, nb = len(particles), len(bonds)
    free = dofs(particles)
    Bu, Bp = np.zeros((3 * nb, 6 * n)), np.zeros((3 * nb, 6 * n))
    Cu, Cp, R, Rp = (np.zeros((3 * nb, 3 * nb)) for _ in range(4))
    shear = bonds.young / (2.0 * (1.0 + bonds.poisson))
    with np.errstate(divide="ignore"):
        rate_n, rate_t = bonds.young / bonds.viscosity, shear / bonds.viscosity
    for e, (i, j) in enumerate(zip(bonds.i, bonds.j)):
        rc = particles.position[j] - particles.position[i]
        along = np.outer(rc, rc) / (rc @ rc)
        across = np.eye(3) - along
        rows = slice(3 * e, 3 * e + 3)
        Bu[rows, 6 * j:6 * j + 3] += np.eye(3)
        Bu[rows, 6 * i:6 * i + 3] -= np.eye(3)
        Bu[rows, 6 * i + 3:6 * i + 6] += _skew(rc) / 2
        Bu[rows, 6 * j + 3:6 * j + 6] += _skew(rc) / 2
        Bp[rows, 6 * i + 3:6 * i + 6] += np.eye(3)
        Bp[rows, 6 * j + 3:6 * j + 6] -= np.eye(3)
        Cu[rows, rows] = k["k_a"][e] * along + k["k_s"][e] * across
        Cp[rows, rows] = k["k_tor"][e] * along + k["k_b"][e] * across
        R[rows, rows] = rate_n[e] * along + rate_t[e] * across
        Rp[rows, rows] = rate_t[e] * along + rate_n[e] * across
    Bu, Bp = Bu[:, free], Bp[:, free]
    mass = np.repeat(np.stack([particles.mass, particles.inertia], 1), 3, axis=1).ravel()[free]
    force = np.zeros((n, 6))
    for load in loads:
        force[load.particles, :3] += load.force
        force[load.particles, 3:] += load.torque
    f, s = int(free.sum()), 3 * nb
    q, v, su, sp = (slice(a, a + w) for a, w in ((0, f), (f, f), (2 * f, s), (2 * f + s, s)))
    A = np.zeros((2 * f + 2 * s + 1,) * 2)
    A[q, v] = np.eye(f)
    A[v, su] = -Bu.T / mass[:, None]
    A[v, sp] = -Bp.T / mass[:, None]
    A[v, -1] = force.ravel()[free] / mass
    A[su, v] = Cu @ Bu
    A[su, su] = -R
    A[sp, v] = Cp @ Bp
    if relax_moments:
        A[sp, sp] = -Rp
    velocity = np.concatenate([particles.velocity, particles.angular_velocity], 1).ravel()
    y0 = np.zeros(len(A))
    y0[v], y0[-1] = velocity[free], 1.0
    return A, y0, Bu.T @ Cu @ Bu + Bp.T @ Cp @ Bp, mass


def propagate(A, y0, interval, count):
    """y(s interval) = expm(A interval)^s y0 for s = 0 .. count - 1, (count, len(y0)).

    A interval is balanced first (D^-1 A D with a diagonal D of powers of 2,
    scipy.linalg.matrix_balance), so that expm sees entries of comparable
    size, and the powers are taken in the balanced coordinates."""
    balanced, (scale, _) = matrix_balance(A * interval, permute=False, separate=True)
    step = expm(balanced)
    y = np.empty((count, len(y0)))
    y[0] = y0 / scale
    for s in range(1, count):
        y[s] = step @ y[s - 1]
    return y * scale


def highest_frequency(K, M):
    """w_max [rad/s] of the elastic linearised problem."""
    s = 1.0 / np.sqrt(M)
    return math.sqrt(np.linalg.eigvalsh(K * np.outer(s, s))[-1])


def lowest_frequency(K, M):
    """w_1 [rad/s], the lowest non-zero angular frequency (clamped problems)."""
    s = 1.0 / np.sqrt(M)
    return math.sqrt(np.linalg.eigvalsh(K * np.outer(s, s))[0])


# -- the problems ----------------------------------------------------------------------------
@dataclass
class Problem:
    """A reference problem: how to build its scene, what to compare, the answer.

    ``make()`` returns fresh (particles, bonds, loads); ``observe(ds)`` the
    compared quantity (samples, components) from a Dataset recording
    ``column``; ``reference`` the exact values at t_s = s ``interval``,
    s = 0 .. ``samples``; ``scale`` what the error is relative to;
    ``dt_crit`` [s] the step the sweep is given over; ``m`` the steps per
    sample interval of the sweep (dt = interval / m); ``relax_moments`` the
    Maxwell law's option."""

    name: str
    title: str
    make: Callable
    column: str
    observe: Callable
    reference: np.ndarray
    scale: float
    dt_crit: float
    interval: float
    samples: int
    m: np.ndarray
    attrs: dict = field(default_factory=dict)
    relax_moments: bool = False

    @property
    def dt_ratio(self):
        return self.interval / self.m / self.dt_crit


def sweep(points, span):
    """Steps per coarsest step: ``points`` integers log-spaced from 1 to
    ``span`` (fewer where two round to the same)."""
    return np.unique(np.rint(np.geomspace(1.0, span, points)).astype(np.int64))


def line(n, clamped=(), hold_rotation=False, viscosity=np.inf):
    """n touching spheres of :data:`MATERIAL` along x from the origin, bonded
    neighbour to neighbour, ``clamped`` ones fixed in translation and
    rotation (all rotations with ``hold_rotation``)."""
    r = MATERIAL["radius"]
    p = Particles()
    p.add(position=2 * r * np.arange(n)[:, None] * np.array([1.0, 0.0, 0.0]), radius=r,
          density=MATERIAL["density"])
    clamped = list(clamped)
    p.fixed_translation[clamped] = True
    p.fixed_rotation[clamped] = True
    if hold_rotation:
        p.fixed_rotation[:] = True
    b = Bonds.from_pairs(p, np.c_[np.arange(n - 1), np.arange(1, n)],
                         radius_ratio=MATERIAL["radius_ratio"], young=MATERIAL["young"],
                         poisson=MATERIAL["poisson"], viscosity=viscosity)
    return p, b


def _displacement(ds, particles, component, start):
    return ds.position.values[:, particles, component] - start


def _columns_of(free, particles, component):
    """Positions in the free-dof vector of (particle, component) translations."""
    return np.searchsorted(np.flatnonzero(free), 6 * np.asarray(particles) + component)


def axial_ramp(samples, base):
    """One bond, sphere 1 pulled at a constant velocity, no inertia (module docstring)."""
    p, b = line(2, clamped=[0], hold_rotation=True)
    k_a, m = float(bond_stiffness(b)["k_a"][0]), float(p.mass[1])
    w0 = math.sqrt(k_a / m)
    tau = 2.0 / w0
    viscosity = MATERIAL["young"] * tau
    v = 1e-3 * float(b.length_init[0]) / (samples * COARSEST * 2.0 / w0)  # 1e-3 strain in all

    def make():
        p, b = line(2, clamped=[0], hold_rotation=True, viscosity=viscosity)
        p.fixed_translation[1] = True
        p.velocity[1] = (v, 0.0, 0.0)
        return p, b, []

    dt_crit = 2.0 / w0
    interval = COARSEST * dt_crit
    t = interval * np.arange(samples + 1)
    return Problem("axial_ramp", "axial ramp, no inertia (1 bond)", make, "force_normal",
                   lambda ds: ds.force_normal.values[:, :, 0],
                   (k_a * v * tau * -np.expm1(-t / tau))[:, None], k_a * v * tau, dt_crit,
                   interval, samples, base,
                   {"w0_tau": w0 * tau, "tau_s": tau, "velocity_m_s": v})


def creep_pair(samples, base):
    """Sphere 1 on a bond to the clamped sphere 0, constant pull from rest."""
    p, b = line(2, clamped=[0], hold_rotation=True)
    k_a, m = float(bond_stiffness(b)["k_a"][0]), float(p.mass[1])
    w0 = math.sqrt(k_a / m)
    tau = 2.0 / w0
    viscosity = MATERIAL["young"] * tau
    load = 1e-3 * k_a * float(b.length_init[0])

    def make():
        p, b = line(2, clamped=[0], hold_rotation=True, viscosity=viscosity)
        return p, b, [PointLoad([1], force=(load, 0.0, 0.0))]

    return _linear_problem("creep_pair", "two particles with inertia, creep (1 bond)", make,
                           [1], 0, 1, samples, base, load / k_a,
                           {"w0_tau": w0 * tau, "tau_s": tau, "load_N": load})


def cantilever(base, n_bonds=5, load=5e-6, periods=1.0, relax_moments=False):
    """Clamped chain of n_bonds + 1 spheres, transverse tip load from rest,
    w1 tau_t = 2, run for ``periods`` first bending periods (module
    docstring); ``relax_moments`` (the diagnosis only) relaxes the moments
    too, the answer as well."""
    p, b = line(n_bonds + 1, clamped=[0])
    _, _, K, M = linear_system(p, b)
    w1 = lowest_frequency(K, M)
    tau_t = 2.0 / w1
    viscosity = MATERIAL["young"] / (2 * (1 + MATERIAL["poisson"])) * tau_t

    def make(load=load):
        p, b = line(n_bonds + 1, clamped=[0], viscosity=viscosity)
        return p, b, [PointLoad([n_bonds], force=(0.0, load, 0.0))]

    m0 = 4
    period = 2 * np.pi / w1
    samples = int(round(periods * period / (m0 * COARSEST * 2.0 / highest_frequency(K, M))))
    return _linear_problem("cantilever", f"cantilever chain ({n_bonds} bonds), tip load", make,
                           np.arange(1, n_bonds + 1), 1, m0, samples, base, None,
                           {"w1_tau_t": w1 * tau_t, "tau_t_s": tau_t, "load_N": load,
                            "first_period_s": period, "n_bonds": n_bonds, "periods": periods},
                           relax_moments)


def axial_chain(n, base, sigma=3.0):
    """n spheres along x, the last clamped, a smooth velocity pulse on the
    free end; w0 tau_n = 20; run to the clamp and back (module docstring)."""
    p, b = line(n, clamped=[n - 1], hold_rotation=True)
    k_a, m = float(bond_stiffness(b)["k_a"][0]), float(p.mass[0])
    w0 = math.sqrt(k_a / m)
    tau = 20.0 / w0
    viscosity = MATERIAL["young"] * tau
    amplitude = 1e-4 * 2 * MATERIAL["radius"] * w0  # strain ~1e-4
    pulse = amplitude * np.exp(-0.5 * (np.arange(n) / sigma) ** 2)
    pulse[n - 1] = 0.0

    def make():
        p, b = line(n, clamped=[n - 1], hold_rotation=True, viscosity=viscosity)
        p.velocity[:, 0] = pulse
        return p, b, []

    _, _, K, M = linear_system(*make())
    samples = int(round(2.0 * n / w0 / (COARSEST * 2.0 / highest_frequency(K, M))))
    return _linear_problem("axial_chain", f"axial chain waves ({n} spheres)", make,
                           np.arange(n - 1), 0, 1, samples, base, None,
                           {"w0_tau": w0 * tau, "tau_s": tau, "pulse_width_spheres": sigma,
                            "pulse_velocity_m_s": amplitude})


def _linear_problem(name, title, make, particles, component, m0, samples, base, scale,
                    attrs, relax_moments=False):
    """A problem whose answer is the linearised system's: the ``component``
    displacements of ``particles``, sampled every m0 0.8 dt_crit,
    dt_crit = 2 / w_max, ``samples`` intervals, dt = 0.8 dt_crit / ``base``;
    ``scale`` None: the largest reference value."""
    p, b, loads = make()
    A, y0, K, M = linear_system(p, b, loads, relax_moments)
    dt_crit = 2.0 / highest_frequency(K, M)
    interval = m0 * COARSEST * dt_crit
    reference = propagate(A, y0, interval, samples + 1)[:, _columns_of(dofs(p), particles,
                                                                        component)]
    start = p.position[particles, component].copy()
    return Problem(name, title, make, "position",
                   lambda ds: _displacement(ds, particles, component, start), reference,
                   float(np.abs(reference).max()) if scale is None else float(scale), dt_crit,
                   interval, samples, m0 * base, attrs, relax_moments)


def problems(smoke=False):
    """The four problems at the study's size (smaller with ``smoke``)."""
    if smoke:
        base = sweep(4, SMOKE_SPAN)
        return [axial_ramp(25, base), creep_pair(40, base),
                cantilever(base, n_bonds=4, periods=0.5), axial_chain(20, base)]
    base = sweep(12, SPAN)
    return [axial_ramp(50, base), creep_pair(100, base), cantilever(base),
            axial_chain(40, base)]


# -- runs -------------------------------------------------------------------------------------
def scene_of(problem, variant, m=None, **make):
    """A fresh scene of ``problem`` with Maxwell(``variant``) bonds, breakage
    off, and a Recorder of the compared column every ``m`` steps (none if
    ``m`` is None)."""
    p, b, loads = problem.make(**make)
    scene = Scene(p, b)
    recorders = [] if m is None else [Recorder(every(int(m)), problem.column)]
    law = Maxwell(relaxation=variant, relax_moments=problem.relax_moments)
    scene.pipeline = default_pipeline(scene, law=law, breakage=False, loads=loads,
                                      recorders=recorders)
    return scene


def error_of(problem, variant, m, **make):
    """(error, observed samples): the largest deviation from the reference over
    all samples and components over ``problem.scale``; inf if the run went
    non-finite."""
    scene = scene_of(problem, variant, m, **make)
    dt = problem.interval / m
    try:
        ds = scene.run(steps=problem.samples * int(m) + 1, dt=dt, insist=True, progress=False)
    except NonFiniteError:
        return math.inf, None
    if not np.allclose(ds.time.values, problem.interval * np.arange(problem.samples + 1),
                       rtol=1e-12, atol=1e-12 * problem.interval):
        raise RuntimeError(f"work_precision: {problem.name} sampled off the common times")
    got = problem.observe(ds)
    error = float(np.max(np.abs(got - problem.reference))) / problem.scale
    return (error if math.isfinite(error) else math.inf), got


def stepping_times(problem, variants, m, repeats, budget):
    """Median stepping time [s] of each of ``variants`` at dt = interval / m,
    from runs without a Recorder from the initial state, taken in turn
    (explicit, exponential, ..., explicit, ...) so that a change of the
    machine's load hits every variant alike: at least ``repeats`` runs each,
    more (up to MAX_REPEATS) while a variant's total is below ``budget`` [s].
    The garbage collector is off while a run is timed (a full collection of
    the study's objects takes ~0.3 s). Returns {variant: (median, runs)},
    (nan, 0) for a variant whose run went non-finite."""
    steps = problem.samples * int(m) + 1
    times = {v: [] for v in variants}
    active = list(variants)
    while active:
        for v in list(active):
            scene = scene_of(problem, v)
            gc.disable()
            try:
                clock = _time.perf_counter()
                scene.run(steps=steps, dt=problem.interval / m, insist=True, progress=False)
                times[v].append(_time.perf_counter() - clock)
            except NonFiniteError:
                times[v] = [math.nan]
                active.remove(v)
                continue
            finally:
                gc.enable()
            n = len(times[v])
            if n >= MAX_REPEATS or (n >= repeats and sum(times[v]) >= budget):
                active.remove(v)
    return {v: (float(np.median(t)), 0 if math.isnan(t[0]) else len(t))
            for v, t in times.items()}


def call_overhead(problem, variant, repeats=7):
    """Median time of a Scene.run of 0 steps [s] (pipeline check, start, stop);
    also warms the JIT (a short run with the Recorder first)."""
    scene_of(problem, variant, 1).run(steps=3, dt=problem.interval, insist=True,
                                      progress=False)
    times = []
    for _ in range(repeats):
        scene = scene_of(problem, variant)
        clock = _time.perf_counter()
        scene.run(steps=0, dt=problem.interval, insist=True, progress=False)
        times.append(_time.perf_counter() - clock)
    return float(np.median(times))


# -- analysis ---------------------------------------------------------------------------------
def observed_order(dt_ratio, error, stable):
    """Slope of log error against log dt over the stable points with
    dt_ratio <= ASYMPTOTIC and error > ROUNDOFF (nan with fewer than 2)."""
    use = stable & (dt_ratio <= ASYMPTOTIC * (1 + 1e-9)) & (error > ROUNDOFF) & np.isfinite(error)
    if use.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(dt_ratio[use]), np.log(error[use]), 1)[0])


def time_to_reach(level, error, run_time, stable):
    """(time [s], bound) a curve needs for an error <= ``level``.

    Along the stable points from coarse to fine, the first crossing of
    ``level``, log time interpolated linearly in log error; ``bound`` True
    where the coarsest stable point already reaches it (its time is then an
    upper bound), (nan, False) where no point does. Points whose time is not
    positive (stepping below the resolution of the call-overhead subtraction)
    are left out: their log is not defined."""
    ok = stable & np.isfinite(error) & np.isfinite(run_time) & (run_time > 0)
    e, t = error[ok], run_time[ok]
    if e.size == 0:
        return math.nan, False
    if e[0] <= level:
        return float(t[0]), True
    for k in range(1, e.size):
        if e[k] <= level:
            f = (math.log(level) - math.log(e[k - 1])) / (math.log(e[k]) - math.log(e[k - 1]))
            return float(math.exp(math.log(t[k - 1]) + f * (math.log(t[k]) - math.log(t[k - 1])))
                         ), False
    return math.nan, False


def speedups(ds, cost="run_time_s"):
    """cost_explicit / cost_variant at equal error per (problem, variant,
    error_level), ``cost`` the run time or the steps, and its kind: 0
    interpolated on both curves, 1 a lower bound (the variant reaches the
    level at its coarsest point), -1 an upper bound (explicit does), nan
    where a curve does not reach the level or both are bounds."""
    shape = (ds.sizes["problem"], ds.sizes["variant"], len(LEVELS))
    value, kind = np.full(shape, np.nan), np.full(shape, np.nan)
    for a, problem in enumerate(ds.problem.values):
        curves = {}
        for v in ds.variant.values:
            d = ds.sel(problem=problem, variant=v)
            spent = np.broadcast_to(d[cost].values, d.error.shape).astype(np.float64)
            curves[v] = (d.error.values, spent, d.stable.values.astype(bool))
        for c, level in enumerate(LEVELS):
            t_ref, b_ref = time_to_reach(level, *curves["explicit"])
            for k, v in enumerate(ds.variant.values):
                t, b = time_to_reach(level, *curves[v])
                if math.isnan(t) or math.isnan(t_ref) or (b and b_ref):
                    continue
                value[a, k, c] = t_ref / t
                kind[a, k, c] = 1 if b else (-1 if b_ref else 0)
    return value, kind


def diagnose_cantilever(problem):
    """The cantilever ``problem`` with ``relax_moments=True`` (the moments
    relax like the forces; its own answer): the errors of explicit and
    exponential relaxation at the coarsest dt and at dt / dt_crit ~0.1
    (untimed), as attrs to set against the default's (module docstring)."""
    base = problem.m // problem.m[0]
    pr = cantilever(base[[0, int(np.argmin(np.abs(COARSEST / base - 0.1)))]],
                    n_bonds=problem.attrs["n_bonds"], periods=problem.attrs["periods"],
                    relax_moments=True)
    name = "cantilever_relax_moments"
    out = {f"{name}_dt_ratio": pr.dt_ratio}
    for v in ("explicit", "exponential"):
        out[f"{name}_{v}_error"] = np.array([error_of(pr, v, m)[0] for m in pr.m])
    return out


# -- the study ---------------------------------------------------------------------------------
def run(out=".", smoke=False):
    """The work-precision study; writes work_precision.nc and
    work_precision.png into ``out``, prints a summary table, returns the Dataset.

    Variables: (problem, variant, dt_ratio) ``error`` (relative max-norm,
    inf: non-finite), ``run_time_s`` (stepping only, median), ``repeats``
    (timed runs), ``stable`` (int 0/1); (problem, dt_ratio) ``steps`` and
    ``dt_s``; (problem, variant) ``order`` (observed); (problem, variant,
    error_level) ``speedup`` (t_explicit / t_variant at equal error) and
    ``speedup_kind`` (0: both interpolated, 1: lower bound, -1: upper bound).
    dt_ratio is dt / dt_crit, the same sweep for every problem. attrs: per
    problem its dt_crit, the engine's estimate and explicit relaxation's
    known-unstable step over dt_crit, the sample interval and count, the
    relaxation time, the error's scale; the orders; the cantilever's
    non-linearity check; the wall time.
    """
    os.makedirs(out, exist_ok=True)
    clock = _time.perf_counter()
    repeats, budget = REPEATS[smoke], TIMING_BUDGET[smoke]
    cases = problems(smoke)
    ratio = cases[0].dt_ratio
    shape = (len(cases), len(VARIANTS), len(ratio))
    error, run_time = np.full(shape, np.nan), np.full(shape, np.nan)
    stable, timed = np.zeros(shape, dtype=np.int8), np.zeros(shape, dtype=np.int64)
    steps, dt = np.zeros(shape[::2], dtype=np.int64), np.zeros(shape[::2])
    attrs = {}
    for a, pr in enumerate(cases):
        if not np.allclose(pr.dt_ratio, ratio, rtol=1e-12):
            raise RuntimeError(f"work_precision: {pr.name} has another dt sweep")
        steps[a], dt[a] = pr.samples * pr.m + 1, pr.interval / pr.m
        attrs.update({f"{pr.name}_{k}": v for k, v in pr.attrs.items()})
        attrs.update({f"{pr.name}_title": pr.title, f"{pr.name}_dt_crit_s": pr.dt_crit,
                      f"{pr.name}_sample_interval_s": pr.interval,
                      f"{pr.name}_samples": pr.samples + 1, f"{pr.name}_scale": pr.scale})
        if pr.name != "axial_ramp":  # prescribed motion: the engine has no estimate
            attrs[f"{pr.name}_critical_timestep_s"] = float(
                critical_timestep(scene_of(pr, "exponential")))
            attrs[f"{pr.name}_explicit_unstable_above_ratio"] = critical_timestep(
                scene_of(pr, "explicit")).unstable_above / pr.dt_crit
        overhead = {v: call_overhead(pr, v) for v in VARIANTS}
        attrs.update({f"{pr.name}_{v}_call_overhead_s": t for v, t in overhead.items()})
        for i, m in enumerate(pr.m):
            for k, variant in enumerate(VARIANTS):
                error[a, k, i] = error_of(pr, variant, m)[0]
                stable[a, k, i] = error[a, k, i] < UNSTABLE_ERROR
            finished = [v for k, v in enumerate(VARIANTS) if math.isfinite(error[a, k, i])]
            for v, (t, count) in stepping_times(pr, finished, m, repeats, budget).items():
                k = VARIANTS.index(v)
                # a run no longer than a 0-step run's overhead: below resolution, nan
                run_time[a, k, i] = t - overhead[v] if t > overhead[v] else math.nan
                timed[a, k, i] = count
        if pr.name == "cantilever":
            # geometric non-linearity: P against twice P / 2, at the coarsest dt
            full = error_of(pr, "exponential", pr.m[0])[1]
            half = error_of(pr, "exponential", pr.m[0], load=0.5 * pr.attrs["load_N"])[1]
            attrs["cantilever_nonlinearity"] = float(np.max(np.abs(full - 2 * half))) / pr.scale
            attrs.update(diagnose_cantilever(pr))
    dims = ("problem", "variant", "dt_ratio")
    ds = xr.Dataset(
        {"error": (dims, error, {"long_name": "max-norm error over the common samples / scale "
                                              "(inf: non-finite)"}),
         "run_time_s": (dims, run_time, {"units": "s", "long_name": "stepping time (median; "
                                         "nan: not above the call overhead)"}),
         "repeats": (dims, timed, {"long_name": "timed runs"}),
         "stable": (dims, stable, {"long_name": f"1: finite and error < {UNSTABLE_ERROR:g}, "
                                                "0: unstable"}),
         "steps": (("problem", "dt_ratio"), steps, {"long_name": "steps of the run"}),
         "dt_s": (("problem", "dt_ratio"), dt, {"units": "s", "long_name": "time step"})},
        coords={"problem": [pr.name for pr in cases], "variant": list(VARIANTS),
                "dt_ratio": ("dt_ratio", ratio, {"long_name": "dt / dt_crit, dt_crit = 2 / w_max"}),
                "error_level": ("error_level", LEVELS, {"long_name": "error of the speed-ups"})})
    order = np.array([[observed_order(ratio, error[a, k], stable[a, k].astype(bool))
                       for k in range(len(VARIANTS))] for a in range(len(cases))])
    ds["order"] = (("problem", "variant"), order,
                   {"long_name": f"slope of log error vs log dt, dt / dt_crit <= {ASYMPTOTIC}"})
    value, kind = speedups(ds)
    ds["speedup"] = (("problem", "variant", "error_level"), value,
                     {"long_name": "t_explicit / t_variant at equal error"})
    ds["speedup_kind"] = (("problem", "variant", "error_level"), kind,
                          {"long_name": "0: interpolated, 1: lower bound, -1: upper bound"})
    value, kind = speedups(ds, "steps")
    ds["speedup_steps"] = (("problem", "variant", "error_level"), value,
                           {"long_name": "steps_explicit / steps_variant at equal error"})
    ds["speedup_steps_kind"] = (("problem", "variant", "error_level"), kind,
                                {"long_name": "0: interpolated, 1: lower bound, -1: upper bound"})
    ds.attrs.update(attrs, min_repeats=repeats, timing_budget_s=budget,
                    unstable_error=UNSTABLE_ERROR, asymptotic_dt_ratio=ASYMPTOTIC,
                    roundoff=ROUNDOFF, wall_time_s=_time.perf_counter() - clock)
    ds.to_netcdf(os.path.join(out, "work_precision.nc"))
    _plot(out, ds)
    _summary(ds)
    return ds


def _fmt_speedup(value, kind):
    return (">" if kind == 1 else "<" if kind == -1 else "") + f"{value:.3g}"


def _summary(ds):
    a = ds.attrs
    r = ds.dt_ratio.values
    print(f"work-precision: {ds.sizes['problem']} problems x {ds.sizes['variant']} variants x "
          f"{len(r)} steps, dt / dt_crit {r[0]:g} ... {r[-1]:.3g}; stepping time: median of "
          f">= {a['min_repeats']} runs; {a['wall_time_s']:.1f} s in all")
    for p in ds.problem.values:
        d = ds.sel(problem=p)
        print(f"  {a[p + '_title']}: dt_crit = {a[p + '_dt_crit_s']:.4g} s, "
              f"{a[p + '_samples']} samples, error over {a[p + '_scale']:.3g}")
        print(f"    {'dt/dt_crit':>10}{'steps':>7}" + "".join(
            f"{v[:5] + ' error':>14}{'ms':>8}" for v in ds.variant.values))
        for i, ratio in enumerate(r):
            row = f"    {ratio:10.4f}{int(d.steps[i]):7d}"
            for v in ds.variant.values:
                e = float(d.error.sel(variant=v)[i])
                t = float(d.run_time_s.sel(variant=v)[i]) * 1e3
                flag = "" if d.stable.sel(variant=v)[i] else " U"
                row += f"{e:12.3e}{flag:>2}{t:8.1f}"
            print(row)
        print("    observed order: " + ", ".join(
            f"{v} {float(d.order.sel(variant=v)):.2f}" for v in ds.variant.values))
        for v in ds.variant.values[1:]:
            x = d.sel(variant=v)
            cells = [f"{level:.1e}: {_fmt_speedup(t, kt)} ({_fmt_speedup(n, kn)})"
                     for level, t, kt, n, kn in
                     zip(ds.error_level.values, x.speedup.values, x.speedup_kind.values,
                         x.speedup_steps.values, x.speedup_steps_kind.values)
                     if not (math.isnan(t) and math.isnan(n))]
            print(f"    speed-up of {v} over explicit at equal error, time (steps): "
                  + (", ".join(cells) if cells else "-"))
    if "cantilever_nonlinearity" in a:
        print(f"  cantilever non-linearity |u(P) - 2 u(P/2)| / max u = "
              f"{a['cantilever_nonlinearity']:.2e}")
        name = "cantilever_relax_moments"
        cells = [f"dt/dt_crit {r:.3g}: explicit {ex:.3e}, exponential {ep:.3e} ({ex / ep:.3g}x)"
                 for r, ex, ep in zip(np.atleast_1d(a[f"{name}_dt_ratio"]),
                                      np.atleast_1d(a[f"{name}_explicit_error"]),
                                      np.atleast_1d(a[f"{name}_exponential_error"]))]
        print("  cantilever with relax_moments=True (diagnosis): " + "; ".join(cells))
    print("  U: unstable (non-finite, or error >= 1); >x: at least x (the variant reaches the "
          "error at its coarsest dt), <x: at most x; nan orders: exact to round-off")


@style()
def _plot(out, ds):
    fig, axes = figure(nrows=2, ncols=2, figsize=(12, 9.5))
    colours = {"explicit": "tab:red", "exponential": "tab:blue", "trapezoidal": "tab:green"}
    markers = {"explicit": "o", "exponential": "s", "trapezoidal": "^"}
    for ax, p in zip(axes.ravel(), ds.problem.values):
        d = ds.sel(problem=p)
        good = d.error.values[d.stable.values == 1]
        top, bottom = max(good.max() * 10, 1.0), max(good.min() / 10, 1e-17)
        for v in ds.variant.values:
            e, t = d.error.sel(variant=v).values, d.run_time_s.sel(variant=v).values
            st = d.stable.sel(variant=v).values.astype(bool)
            order = float(d.order.sel(variant=v))
            name = f"{v} (order {order:.2f})" if math.isfinite(order) else f"{v} (exact)"
            ax.loglog(t[st], e[st], marker=markers[v], color=colours[v], label=name)
            if (~st).any():
                # a run that blew up has no time: its steps at the curve's cost per step
                per_step = np.median(t[st] / d.steps.values[st])
                x = np.where(np.isfinite(t), t, d.steps.values * per_step)
                ax.scatter(x[~st], np.full((~st).sum(), top), marker="x", s=70, color="red",
                           zorder=5, label=f"{v}: unstable (drawn at the top)")
                for xi, ri in zip(x[~st], ds.dt_ratio.values[~st]):
                    ax.annotate(f"dt/dt_crit={ri:.2g}", (xi, top), textcoords="offset points",
                                xytext=(6, -4), fontsize=7, color="red")
        label_axes(ax, x=d.run_time_s, y=("max-norm error / scale", "1"))
        ax.set(ylim=(bottom / 3, top * 3), title=ds.attrs[p + "_title"])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(loc="lower left")
    r = ds.dt_ratio.values
    fig.suptitle("Work-precision of the Maxwell bond's relaxation updates with leapfrog: "
                 f"dt / dt_crit = {r[0]:g} ... {r[-1]:.2g}")
    save(fig, out, "work_precision.png")
