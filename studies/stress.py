"""Stress study: extreme but valid parameters, each case a problem whose
exact answer is known, so the only admissible error is round-off; the
observed error is reported against the theoretical bound.

Sweeps (issue 6): Young modulus E = 1e3 ... 1e12 Pa, viscosity from tau / dt
= 1e-300 to inf, bond-to-particle radius ratio 0.01 ... 1, particle radii
1e-6 ... 1 m, and 1e7 steps of an elastic pair.

The pair
--------
Two spheres of radii r and 1.3 r, touching, on an oblique axis
n = (0.3, -0.5, 0.8) / |.| (no coordinate axis), the first centre off the
origin at (0.2, -0.1, 0.3) r; one bond of radius ratio * r, Poisson 0.3,
density 2500 kg m-3. Both spheres free, rotations free. They start at the
rest length with velocities -m2 / M v0 n and m1 / M v0 n (the centre of
mass at rest), v0 = STRAIN L_init w0, w0 = sqrt(k_a (1/m1 + 1/m2)), so the
bond strain swings with amplitude ~ STRAIN = 1e-3. dt = FRACTION = 0.1 of
:func:`engine.critical_timestep` of the elastic pair, so every E and every
radius gives the same dimensionless problem.

Motion along the bond axis is exactly linear: the kinematics (SPEC.md) gives
the increment dd_n = n (n . (v2 - v1)) dt and no tangential increment or
spin, the laws give a force along n only, and leapfrog moves both centres
along n. With u the elongation (|r_c| minus its initial value), w the
relative velocity along n, F the bond's normal force (tension > 0),
1 / mu = 1 / m1 + 1 / m2 and the scaled state U = u, V = w dt,
P = F dt^2 / mu [all m], W = k_a dt^2 / mu, the engine's step bookkeeping
(Scene.run: the state of step k sees the increments of the velocities that
carried the particles to it, the first kick is a half kick, F_0 = 0) is::

    P_k     = a P_{k-1} + g W V_k          (the law; k >= 1)
    V_{k+1} = V_k - P_k                    (leapfrog kick)
    U_{k+1} = U_k + V_{k+1}                (drift)

with U_0 = 0, V_0 = V_1 = v0 dt, U_1 = V_0. Elastic (and Maxwell with
eta = inf): a = g = 1; Maxwell explicit: a = 1 - z, g = 1; exponential:
a = e^-z, g = (1 - e^-z) / z, z = dt / tau_n = dt E / eta. So
(U_{k+1}, V_{k+1}, P_k) = M (U_k, V_k, P_{k-1}) with::

    M = [[1, 1 - g W, -a], [0, 1 - g W, -a], [0, g W, a]]

and the samples are M^(k-1) (V_0, V_0, 0). The reference evaluates these
powers (binary powering, then one multiplication by M^N per sample) in
decimal arithmetic with 40 digits (the ``decimal`` module), from the exact
values of the float64 parameters the engine holds (E, R_b, L_init, the
masses, dt, eta; pi to 40 digits): the reference's own error is below
1e-30, far below anything measured. For a = g = 1 the solution is the
leapfrog's exact discrete one, U_k = V_0 sin(k theta) / sin(theta) with
cos(theta) = 1 - W / 2 (checked by the tests independently).

Rotational cases (radius-ratio sweep): sphere 1 clamped, sphere 2's centre
held, sphere 2 spinning about a fixed axis; elastic bond. *Bending*: about
e, perpendicular to n. The centres do not move, so n and r_c (length d) are
constant, T is the identity, the bending increment is -w2 dt and the lever
increment -(w2 dt / 2) x r_c: M_t = k_b theta e and F_t = -k_s theta
(e x r_c) / 2 with theta = sum w2 dt, and the torque on sphere 2 is
-(M_n + M_t) + (r_c / 2) x F_t = -(k_b + k_s d^2 / 4) theta e: a linear rotor of
stiffness k_b + k_s (d / 2)^2 (the bending and lever terms of the
rotational branch) and inertia I_p = 2/5 m2 r2^2, the same recurrence with
W = (k_b + k_s d^2 / 4) dt^2 / I_p, U = theta (from the torque),
V = w dt. Its critical step is exactly 2 / sqrt((k_b + k_s d^2 / 4) / I_p)
(checked against critical_timestep). The kinematics turns the lever
increment by the Cayley factor 2 tan(b / 2) / b, b = |w2| dt / 2, i.e.
1 + b^2 / 12: with the amplitude ROTATION = 1e-8 rad, b^2 / 12 < 1e-18, far
below round-off. *Torsion*: about n: T turns by w2 dt / 2 about n per step,
M_n = k_tor theta n: W = k_tor dt^2 / I_p.

Bond length (radius-ratio sweep): L_init = d - s_1 - s_2,
s_i = sqrt(r_i^2 - R_b^2), against its 40-digit value from the same float
inputs. At small ratios it is a difference of nearly equal numbers
(ratio 0.01: L_init ~ 9e-5 r against d = 2.3 r). Each operation rounds by
eps relative to its operands, and a square root of a rounded r^2 - R_b^2
magnifies that rounding by r^2 / s, so the relative error is at most about
2 eps (2 d + sum_i (s_i + r_i^2 / s_i)) / L_init (terms with s_i = 0, i.e.
R_b = r_i exactly, are exact), which is what the theory allows; the
stiffness inherits it once, not per step. The dynamic references use the
stored L_init.

Error, bound, estimate
----------------------
The observed error of a case is the largest deviation over the samples of
U, V and P from the reference, each relative to the largest |reference|
of that component (the amplitude a for U). Every step rounds each state
variable a bounded number of times, each by at most eps relative to the
largest number involved: for U that is the position of the centres, |x| <= X
(the strain of a short bond is a small difference of large positions:
X / a ~ 1e4 for the base pair, ~3e7 at ratio 0.01), for V and P their own
scale; the constants (k_a, dt / m, ...) are rounded once, a relative
perturbation of W of a few eps, i.e. a phase drift of k theta eps (theta
~ sqrt(W) per step). The step map has eigenvalues of modulus <= 1 and
bounded powers (undamped: a perturbation of U grows at most by
1 / cos(theta / 2) <= 1.16 for dt <= 0.5 dt_crit); so after K steps, to
first order::

    error <= bound = ROUNDINGS eps (K + 1) (1 + X / a),   ROUNDINGS = 8,

errors adding linearly in the worst case (theta <= 1, so the phase term is
inside it). That is the pass/fail criterion. Independent roundings add like
a random walk, so the typical error is much smaller; the summary shows
``estimate`` = eps (sqrt(K + 1) (1 + X / a) + K theta) (a rounding model,
order of magnitude, not a pass/fail test: observed / estimate ~ 0.1-1).
Where the particles drift freely (tau / dt -> 0) every step adds the same
increment v dt, which rounds the same way each time: those errors add
linearly, and observed / estimate reaches ~10 there, still far inside the
bound.

The transverse error must be round-off too: for the rotors the spin and
torque across the rotation axis (relative to their amplitudes; no large
positions, X = 0), within the same bound. For the free pair it is the
relative displacement across the initial axis n, relative to a, and it
holds a second, slower mechanism: the pair's angular momentum is conserved
only up to round-off (the positions' rounding, ~eps X per step, crossed
with the momenta, and the bond's torque imbalance r_c x F_n), and the
angular momentum L_K so gathered turns the pair rigidly (no deformation,
no effect on U) at L_K / (mu d^2). With a per-step change of at most about
eps X mu |w| (|w| <= a theta / dt), the worst case adds linearly,
L_K <= K eps X mu a theta / dt, and the turned displacement is at most
eps (K^2 / 2) (X / d) theta a; a random walk gives ~ eps K^(3/2) (X / d)
theta a instead. So ``transverse_bound`` = bound + ROUNDINGS eps (K^2 / 2)
(X / d) theta and ``transverse_estimate`` = estimate + eps K^(3/2) (X / d)
theta (the rigid rotation dominates beyond ~1e5 steps; after 1e7 steps it
is ~5e-8 of the amplitude).

Viscosity (eta sweep, the base pair, Maxwell): exponential relaxation over
tau / dt = 1e-300 ... 1e12 and inf, explicit over 0.6 (a = 1 - z < 0: a
force that flips sign every step, yet stable) ... inf, each against its own
recurrence. As tau -> 0 at fixed E the bond becomes a dashpot,
F = g k_a dd -> eta A / L_init w (e^-z = 0, g = 1 / z), whose rate per step,
g W = W tau / dt, vanishes: the bond disappears and the pair drifts freely,
which the engine reproduces (tau / dt = 1e-300: z = 1e300). Explicit
relaxation at tau / dt = 0.1 is certainly unstable ((dt w0)^2 + 2 z < 4
fails): Scene.run refuses it (ValueError naming the viscous branch), and
with insist=True it goes non-finite. eta = inf: Maxwell against Elastic
(the same recurrence, computed differently: the normal force from summed
increments against one from the current distance; equal up to round-off),
its two updates bit-for-bit equal (a = g = 1 exactly), and eta = 1e300
bit-for-bit equal to eta = inf (z = 1e-300 rounds a and g to 1). A probe
runs eta = 5e-324 Pa s, whose tau = eta / E underflows to 0 (reported, not
a case: see the attrs).

Scale invariance (E and radius sweeps): the dimensionless trajectories
U_k / L_init of every case must agree with those of the base case
(E = 1e8 Pa, r = 1 mm) within the sum of the two bounds, and dt_crit
sqrt(E) / r and W must be constant to round-off.

The long run
------------
The base elastic pair over 1e7 steps in the full study (one Scene.run
call, 1000 samples); on this project's machine that took 234 s (23 us per
step, one numba thread), and 430-1000 s while other work shared its two
cores.
Reported: the error against the exact discrete solution over time
(and its growth exponent over the last two decades: 1/2 for a random walk,
1 for a phase drift), the wall time, and the energy. Leapfrog on the
linear oscillator conserves the modified energy
H = (mu / 2) w_{k-1/2}^2 + (k_a / 2) u_k u_{k-1} exactly (u_{k-1} = u_k -
w_{k-1/2} dt; from the recurrence, u_{k+1} + u_{k-1} = (2 - W) u_k), here
H = (mu / 2) v0^2, the initial kinetic energy. Written in U, V it is
proportional to V_k^2 + W U_k (U_k - V_k); relative state errors e change it
by at most 4 e / (1 - s) relative (s = sin(theta / 2) = dt w0 / 2, with
|U| <= a, |V| <= a sin(theta) / cos(theta / 2), H ~ V_0^2), which with
e = bound is its drift bound. The energy of the half-step velocities,
E_k = (1/2) sum m |v_{k-1/2}|^2 + |F_k|^2 / (2 k_a) (studies.analysis's
kinetic energy at the half step plus the stored energy, whose rotational
and other spring parts vanish here), differs from H by
(k_a / 2) u_k (u_k - u_{k-1}); with u_k = A cos(psi_k), H = (k_a / 2) A^2
cos^2(theta / 2), so it stays in the band::

    1 / (1 + s) <= E_k / H <= 1 / (1 - s)

forever, without drift, and the samples fill it.
"""

from __future__ import annotations

import math
import os
import time as _time
from decimal import Decimal, localcontext

import numba
import numpy as np
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, critical_timestep, default_pipeline, every
from viscobond.studies.analysis import bond_stiffness, kinetic_energy, stored_energy
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems import Recorder
from viscobond.systems.bond_laws import Elastic, Maxwell

EPS = float(np.finfo(np.float64).eps)
#: dt / critical_timestep of the elastic pair
FRACTION = 0.1
#: bond strain amplitude of the axial cases
STRAIN = 1e-3
#: rotation amplitude of the rotors [rad] (keeps the Cayley factor at 1 to 1e-18)
ROTATION = 1e-8
#: roundings per step in the worst-case bound
ROUNDINGS = 8
#: digits of the decimal reference
DIGITS = 40
BASE = dict(young=1e8, radius=1e-3, ratio=0.5)
POISSON, DENSITY, SECOND = 0.3, 2500.0, 1.3
AXIS, OFFSET, TANGENT = (0.3, -0.5, 0.8), (0.2, -0.1, 0.3), (0.6, 0.2, 0.77)
YOUNG = tuple(10.0 ** np.arange(3, 13))
RADIUS = tuple(10.0 ** np.arange(-6, 1))
RATIO = (0.01, 0.03, 0.1, 0.3, 0.5, 0.8, 1.0)
TAU_EXPONENTIAL = (1e-300, 1e-12, 1e-4, 1e-2, 0.3, 1.0, 10.0, 1e3, 1e6, 1e12, math.inf)
TAU_EXPLICIT = (0.6, 10.0, 1e3, 1e6, math.inf)
#: tau / dt at which the explicit update is certainly unstable (refused)
TAU_REFUSED = 0.1
PI = Decimal("3.141592653589793238462643383279502884197169399375105820974944")
#: samples per case
SAMPLES = 500
#: the sizes of the full study and of its smoke run
FULL = dict(steps=20_000, samples=SAMPLES, long=10_000_000, young=YOUNG, radius=RADIUS,
            ratio=RATIO, exponential=TAU_EXPONENTIAL, explicit=TAU_EXPLICIT)
SMOKE = dict(steps=500, samples=100, long=10_000, young=(1e3, 1e5, 1e8, 1e12),
             radius=(1e-6, 1e-3, 1.0), ratio=(0.01, 0.5, 1.0),
             exponential=(1e-300, 1e-4, 1.0, 1e3, math.inf), explicit=(0.6, 1e3, math.inf))


# -- decimal arithmetic ---------------------------------------------------------------
_dec = np.vectorize(Decimal, otypes=[object])
_sqrt = np.vectorize(lambda x: x.sqrt(), otypes=[object])
_float = np.vectorize(float, otypes=[np.float64])


def _norm(v):
    """Euclidean norm along the last axis of an object array of Decimals."""
    return _sqrt(np.sum(v * v, axis=-1))


def _matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _apply(A, y):
    return [sum(A[i][k] * y[k] for k in range(3)) for i in range(3)]


def _power(M, n):
    out = [[Decimal(int(i == j)) for j in range(3)] for i in range(3)]
    while n:
        if n & 1:
            out = _matmul(out, M)
        M = _matmul(M, M)
        n >>= 1
    return out


def factors(z, relaxation):
    """(a, g) of the relaxation update, Decimal, at z = dt / tau (0: elastic)."""
    if z == 0:
        return Decimal(1), Decimal(1)
    if relaxation == "explicit":
        return 1 - z, Decimal(1)
    a = (-z).exp()
    if z < Decimal("1e-9"):  # (1 - e^-z) / z without cancellation
        return a, 1 - z / 2 + z * z / 6 - z * z * z / 24
    return a, (1 - a) / z


def recurrence(W, a, g, V0, steps, interval):
    """The reference (U_k, V_k, P_k) at k = 0, interval, ..., steps, a Decimal
    (samples, 3) array: the module docstring's recurrence from U_0 = 0,
    V_0 = V0, P_0 = 0 (call inside a decimal context of DIGITS digits)."""
    one, zero = Decimal(1), Decimal(0)
    M = [[one, one - g * W, -a], [zero, one - g * W, -a], [zero, g * W, a]]
    y = _apply(_power(M, interval - 1), [V0, V0, zero])   # (U, V, P_{k-1}) at k = interval
    hop = _power(M, interval)
    out = [[zero, V0, zero]]
    for _ in range(steps // interval):
        out.append([y[0], y[1], a * y[2] + g * W * y[1]])
        y = _apply(hop, y)
    return np.array(out, dtype=object)


def bound(steps, x_over_a):
    """The worst-case round-off bound of the module docstring (relative)."""
    return ROUNDINGS * EPS * (np.asarray(steps, dtype=np.float64) + 1.0) * (1.0 + x_over_a)


def estimate(steps, x_over_a, theta):
    """The rounding model: random-walk rounding of the positions plus the
    phase drift of the rounded constants (relative, order of magnitude)."""
    steps = np.asarray(steps, dtype=np.float64)
    return EPS * (np.sqrt(steps + 1.0) * (1.0 + x_over_a) + steps * theta)


def rotation_bound(steps, x_over_a, x_over_d, theta):
    """The transverse bound of a free pair: :func:`bound` plus the worst case
    of the rigid rotation its round-off angular momentum drives (module
    docstring), relative to the amplitude."""
    steps = np.asarray(steps, dtype=np.float64)
    return bound(steps, x_over_a) + ROUNDINGS * EPS * steps**2 / 2 * x_over_d * theta


def rotation_estimate(steps, x_over_a, x_over_d, theta):
    """The rounding model of the transverse error: :func:`estimate` plus the
    rotation of a random-walking angular momentum, ~ K^(3/2)."""
    steps = np.asarray(steps, dtype=np.float64)
    return estimate(steps, x_over_a, theta) + EPS * steps**1.5 * x_over_d * theta


def _relative(observed, reference):
    """|observed - reference| / max |reference| per sample (float array)."""
    return _float(np.abs(observed - reference)) / float(np.max(np.abs(reference)))


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


# -- scenes -------------------------------------------------------------------------
def pair(young=BASE["young"], radius=BASE["radius"], ratio=BASE["ratio"]):
    """The oblique pair at rest (module docstring); (particles, bonds)."""
    r = np.array([radius, SECOND * radius])
    o = np.asarray(OFFSET) * radius
    p = Particles()
    p.add(position=[o, o + r.sum() * unit(AXIS)], radius=r, density=DENSITY)
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=ratio, young=young, poisson=POISSON)
    return p, b


def critical(p, b):
    """critical_timestep of the pair with the elastic law."""
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Elastic(), breakage=False)
    return critical_timestep(scene)


def law_of(relaxation):
    return Elastic() if relaxation == "elastic" else Maxwell(relaxation)


def simulate(p, b, law, dt, steps, columns, samples=SAMPLES):
    """States 0..steps, recorded every steps / samples steps, in one
    Scene.run; returns (Dataset, wall time of the run [s])."""
    scene = Scene(p, b)
    recorder = Recorder(every(max(1, steps // samples)), *columns)
    scene.pipeline = default_pipeline(scene, law=law, breakage=False, recorders=[recorder])
    clock = _time.perf_counter()
    ds = scene.run(steps=steps + 1, dt=dt, progress=False)
    return ds, _time.perf_counter() - clock


def _finish(result, err, transverse, x_over_a, x_over_d=0.0):
    observed = float(max(e.max() for e in err))
    K, theta = result["steps"], result["theta"]
    result.update(observed=observed, transverse=transverse, x_over_a=x_over_a,
                  bound=float(bound(K, x_over_a)), estimate=float(estimate(K, x_over_a, theta)),
                  transverse_bound=float(rotation_bound(K, x_over_a, x_over_d, theta)),
                  transverse_estimate=float(rotation_estimate(K, x_over_a, x_over_d, theta)))
    result["passed"] = bool(observed <= result["bound"]
                            and transverse <= result["transverse_bound"])
    result["_error"] = np.max(err, axis=0)
    return result


def axial(young=BASE["young"], radius=BASE["radius"], ratio=BASE["ratio"], tau_ratio=math.inf,
          relaxation="elastic", steps=1000, samples=SAMPLES, viscosity=None):
    """One axial case of the pair: run it, build its reference, compare.

    ``tau_ratio`` sets eta = tau_ratio dt E (or give ``viscosity`` [Pa s]);
    ``relaxation`` is "elastic" (the Elastic law) or Maxwell's update.
    Returns a dict of the case's scalars (see :func:`run`) plus, under keys
    starting with "_", the per-sample step, error, U / L_init, energies and
    the recorded Dataset.
    """
    p, b = pair(young, radius, ratio)
    crit = critical(p, b)
    dt = FRACTION * float(crit)
    b.viscosity = tau_ratio * dt * young if viscosity is None else viscosity
    tau_ratio = float(b.viscosity[0] / (young * dt))
    m1, m2 = (float(m) for m in p.mass)
    k_a = float(bond_stiffness(b)["k_a"][0])
    n = unit(p.position[1] - p.position[0])
    v0 = STRAIN * b.length_init[0] * math.sqrt(k_a * (1 / m1 + 1 / m2))
    p.velocity = np.array([-m2 / (m1 + m2) * v0 * n, m1 / (m1 + m2) * v0 * n])
    ds, wall = simulate(p, b, law_of(relaxation), dt, steps,
                        ("position", "velocity", "angular_velocity", "force_normal",
                         "force_tangential", "moment_normal", "moment_tangential"), samples)
    k = ds.step.values
    with localcontext() as ctx:
        ctx.prec = DIGITS
        x = _dec(ds.position.values)
        rc = x[:, 1] - x[:, 0]
        d0 = _norm(rc[0])
        n0 = rc[0] / d0
        h = Decimal(dt)
        inv_mu = 1 / Decimal(m1) + 1 / Decimal(m2)
        U = _norm(rc) - d0
        V = np.sum(_dec(ds.velocity.values[:, 1] - ds.velocity.values[:, 0]) * n0, -1) * h
        P = np.sum(_dec(ds.force_normal.values[:, 0]) * n0, -1) * h * h * inv_mu
        across = rc - np.sum(rc * n0, -1)[:, None] * n0[None, :]
        W = Decimal(young) * PI * Decimal(b.radius[0]) ** 2 / Decimal(b.length_init[0]) \
            * h * h * inv_mu
        z = Decimal(0) if relaxation == "elastic" or math.isinf(b.viscosity[0]) else \
            h * Decimal(young) / Decimal(b.viscosity[0])
        a, g = factors(z, relaxation)
        ref = recurrence(W, a, g, V[0], steps, int(k[1] - k[0]))
        err = [_relative(obs, ref[:, c]) for c, obs in enumerate((U, V, P))]
        amp = float(np.max(np.abs(ref[:, 0])))
        invariant = V * V + W * U * (U - V)   # the modified energy, scaled
        drift = _float(invariant / invariant[0] - 1)
        u_over_l = _float(U) / b.length_init[0]
        transverse = float(np.max(_float(_norm(across)))) / amp
        W = float(W)
    kinetic = kinetic_energy(ds, p, at="half_step").values
    half_step = (kinetic + stored_energy(ds, b).values) / kinetic[0]
    theta = 2 * math.asin(min(1.0, math.sqrt(W) / 2))
    result = dict(motion="axial", law=relaxation, young=young, radius=radius, ratio=ratio,
                  tau_ratio=tau_ratio, viscosity=float(b.viscosity[0]), steps=steps, dt=dt,
                  dt_crit=float(crit), branch=crit.branch, W=W, theta=theta,
                  V0=float(ref[0, 1]), amplitude=amp / b.length_init[0], a=float(a),
                  g=float(g), wall_s=wall, interval=int(k[1] - k[0]),
                  length_init=float(b.length_init[0]))
    X = float(np.max(np.linalg.norm(ds.position.values, axis=-1)))
    _finish(result, err, transverse, X / amp, X / float(d0))
    result.update(_k=k, _u=u_over_l, _drift=drift, _half_step=half_step, _ds=ds)
    return result


def rotor(young=BASE["young"], radius=BASE["radius"], ratio=BASE["ratio"], motion="bending",
          steps=1000, samples=SAMPLES):
    """One rotor case (module docstring): sphere 1 clamped, sphere 2's centre
    held, sphere 2 spinning about e (bending: across n; torsion: n)."""
    p, b = pair(young, radius, ratio)
    p.fixed_translation[:] = True
    p.fixed_rotation[0] = True
    crit = critical(p, b)
    dt = FRACTION * float(crit)
    s = bond_stiffness(b)
    rc = p.position[1] - p.position[0]
    n = unit(rc)
    e = n if motion == "torsion" else unit(TANGENT - np.dot(TANGENT, n) * n)
    stiff = float(s["k_tor"][0]) if motion == "torsion" else \
        float(s["k_b"][0] + s["k_s"][0] * np.dot(rc, rc) / 4)
    bend = float(s["k_b"][0] + s["k_s"][0] * np.dot(rc, rc) / 4)
    inertia = float(p.inertia[1])
    p.angular_velocity[1] = ROTATION * math.sqrt(stiff / inertia) * e
    ds, wall = simulate(p, b, Elastic(), dt, steps, ("angular_velocity", "torque"), samples)
    k = ds.step.values
    with localcontext() as ctx:
        ctx.prec = DIGITS
        w = _dec(p.angular_velocity[1])
        axis = w / _norm(w)
        E, R, L = Decimal(young), Decimal(b.radius[0]), Decimal(b.length_init[0])
        G = E / (2 * (1 + Decimal(POISSON)))
        if motion == "torsion":
            K = G * PI * R**4 / 2 / L
        else:
            d2 = np.sum(_dec(rc) ** 2)
            K = E * PI * R**4 / 4 / L + G * PI * R**2 / L * d2 / 4
        h, Ip = Decimal(dt), Decimal(inertia)
        torque = _dec(ds.torque.values[:, 1])
        spin = _dec(ds.angular_velocity.values[:, 1])
        along = np.sum(torque * axis, -1)
        U, V, P = -along / K, np.sum(spin * axis, -1) * h, -along * h * h / Ip
        W = K * h * h / Ip
        ref = recurrence(W, Decimal(1), Decimal(1), V[0], steps, int(k[1] - k[0]))
        err = [_relative(obs, ref[:, c]) for c, obs in enumerate((U, V, P))]

        def off(v, scale):
            return float(np.max(_float(_norm(v - np.sum(v * axis, -1)[:, None] * axis)))) \
                / scale
        transverse = max(off(spin, float(np.max(np.abs(ref[:, 1]))) / dt),
                         off(torque, float(np.max(np.abs(ref[:, 2])) / (h * h / Ip))))
        W = float(W)
    result = dict(motion=motion, law="elastic", young=young, radius=radius, ratio=ratio,
                  tau_ratio=math.inf, viscosity=math.inf, steps=steps, dt=dt,
                  dt_crit=float(crit), dt_crit_exact=2 / math.sqrt(bend / inertia),
                  branch=crit.branch, W=W, theta=2 * math.asin(min(1.0, math.sqrt(W) / 2)),
                  V0=float(ref[0, 1]), amplitude=float(np.max(np.abs(ref[:, 0]))), a=1.0,
                  g=1.0, wall_s=wall)
    _finish(result, err, transverse, 0.0)
    result.update(_k=k)
    return result


def length(ratio, radius=BASE["radius"]):
    """L_init of the pair against its 40-digit value (module docstring)."""
    p, b = pair(radius=radius, ratio=ratio)
    with localcontext() as ctx:
        ctx.prec = DIGITS
        x = _dec(p.position)
        d = _norm(x[1] - x[0])
        R = Decimal(b.radius[0])
        roots = [(Decimal(r) ** 2 - R * R).sqrt() for r in p.radius]
        exact = d - roots[0] - roots[1]
        observed = float(abs(Decimal(b.length_init[0]) - exact) / exact)
        terms = sum(float(s) + float(Decimal(r) ** 2 / s) for r, s in zip(p.radius, roots)
                    if s > 0)
        limit = 2 * EPS * (2 * float(d) + terms) / float(exact)
    return dict(motion="length", law="", young=BASE["young"], radius=radius, ratio=ratio,
                steps=0, observed=observed, bound=limit, estimate=EPS * float(d / exact),
                transverse=0.0, transverse_bound=limit, x_over_a=float(d / exact),
                passed=bool(observed <= limit))


def refusal(tau_ratio=TAU_REFUSED, steps=2000):
    """Explicit relaxation at tau / dt = ``tau_ratio`` on the base pair: refused
    without insist (ValueError naming the viscous branch), non-finite with it."""
    p, b = pair()
    dt = FRACTION * float(critical(p, b))
    b.viscosity = tau_ratio * dt * b.young
    p.velocity[1] = STRAIN * b.length_init[0] / dt * unit(AXIS)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("explicit"), breakage=False)
    limit = critical_timestep(scene)
    try:
        scene.run(steps=steps, dt=dt, progress=False)
        refused = ""
    except ValueError as err:
        refused = str(err)
    try:
        scene.run(steps=steps, dt=dt, progress=False, insist=True)
        blew = -1
    except NonFiniteError:
        blew = scene.step
    ok = "viscous" in refused and blew >= 0
    note = (f"refused: dt = {dt / limit.unstable_above:.3g} x the certainly-unstable step "
            f"({limit.unstable_branch} branch)" if refused else "NOT refused") + \
        (f"; insist=True: non-finite at step {blew}" if blew >= 0 else "; insist=True: ran")
    return dict(motion="refusal", law="explicit", young=BASE["young"], radius=BASE["radius"],
                ratio=BASE["ratio"], tau_ratio=tau_ratio, steps=steps, dt=dt,
                dt_crit=float(limit), branch=limit.branch, passed=bool(ok), note=note)


def compare(name, first, second, exact):
    """Two runs of the same problem: equal bit for bit (``exact``) or within
    the sum of their bounds (relative to the amplitude)."""
    if exact:
        a, b = first["_ds"], second["_ds"]
        same = all(np.array_equal(a[v].values, b[v].values) for v in a.data_vars)
        differ = 0.0 if same else float(np.max(np.abs(first["_u"] - second["_u"]))
                                        / first["amplitude"])
        limit = 0.0
    else:
        differ = float(np.max(np.abs(first["_u"] - second["_u"])) / first["amplitude"])
        limit = first["bound"] + second["bound"]
    return dict(motion="comparison", law=name, young=first["young"], radius=first["radius"],
                ratio=first["ratio"], tau_ratio=first["tau_ratio"], steps=first["steps"],
                observed=differ, bound=limit, transverse=0.0, transverse_bound=limit,
                x_over_a=first["x_over_a"],
                passed=bool(differ <= limit),
                note="bit for bit" if exact else "within the sum of the two bounds")


def invariance(cases, base):
    """Scale invariance of a sweep: each case's U / L_init against the base's,
    relative to the amplitude, with the sum of the two bounds, and the
    deviation of its scaled critical step (dt_crit sqrt(E) for E, / r for r)."""
    for c in cases:
        c["invariance"] = float(np.max(np.abs(c["_u"] - base["_u"])) / base["amplitude"])
        c["invariance_bound"] = c["bound"] + base["bound"]
        scaled = c["dt_crit"] * math.sqrt(c["young"]) / c["radius"]
        c["scaled_step_deviation"] = abs(scaled / (base["dt_crit"] * math.sqrt(base["young"])
                                                   / base["radius"]) - 1)


def probe_tau_underflow():
    """Maxwell exponential with eta = 5e-324 Pa s (tau = eta / E underflows to
    0): what the engine does (a valid, if absurd, positive viscosity)."""
    p, b = pair()
    dt = FRACTION * float(critical(p, b))
    p.velocity[1] = STRAIN * b.length_init[0] / dt * unit(AXIS)
    try:  # the table may refuse the value already
        b.viscosity = 5e-324
        scene = Scene(p, b)
        scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"), breakage=False)
        scene.run(steps=10, dt=dt, progress=False)
    except Exception as err:  # noqa: BLE001 - the probe reports whatever happens
        return f"{type(err).__name__}: {err}"
    return f"ran: |F_n| = {np.linalg.norm(b.force_normal[0]):.3g} N (a pure free drift: 0)"


# -- the study ------------------------------------------------------------------------
FIELDS = {  # name: (default, long_name)
    "sweep": ("", "which sweep the case belongs to"),
    "motion": ("", "axial, bending, torsion (rotor), length (L_init), comparison, refusal"),
    "law": ("", "elastic, Maxwell's relaxation update, or the compared pair"),
    "young": (np.nan, "Young modulus [Pa]"),
    "radius": (np.nan, "radius of the first sphere [m]"),
    "ratio": (np.nan, "bond radius / smaller particle radius"),
    "tau_ratio": (np.nan, "tau_n / dt (inf: elastic)"),
    "viscosity": (np.nan, "bond viscosity [Pa s]"),
    "steps": (0, "steps run"),
    "interval": (0, "steps between samples"),
    "length_init": (np.nan, "L_init of the bond [m]"),
    "dt": (np.nan, "time step [s]"),
    "dt_crit": (np.nan, "engine.critical_timestep of the scene [s]"),
    "dt_crit_exact": (np.nan, "closed-form critical step of the rotor, 2 / w_bend [s]"),
    "branch": ("", "critical_timestep's branch"),
    "W": (np.nan, "k dt^2 / mass (or inertia): the recurrence's (dt w0)^2"),
    "theta": (np.nan, "phase per step of the undamped recurrence [rad]"),
    "V0": (np.nan, "initial V = w0 dt (axial: [m], rotors: [rad])"),
    "a": (np.nan, "relaxation factor a of the recurrence"),
    "g": (np.nan, "gain g of the recurrence"),
    "amplitude": (np.nan, "largest |U| of the reference (axial: / L_init)"),
    "x_over_a": (np.nan, "largest |position| / amplitude (axial), d / L_init (length)"),
    "observed": (np.nan, "largest relative deviation from the exact answer"),
    "bound": (np.nan, "theoretical round-off bound of it"),
    "estimate": (np.nan, "rounding-model estimate of it (order of magnitude)"),
    "transverse": (np.nan, "largest transverse deviation / amplitude"),
    "transverse_bound": (np.nan, "theoretical round-off bound of it"),
    "transverse_estimate": (np.nan, "rounding-model estimate of it"),
    "passed": (False, "observed and transverse within their bounds"),
    "invariance": (np.nan, "largest deviation of U / L_init from the sweep's base case, "
                           "/ amplitude"),
    "invariance_bound": (np.nan, "sum of the case's and the base case's bounds"),
    "scaled_step_deviation": (np.nan, "relative deviation of dt_crit sqrt(E) / r from the "
                                      "base case's"),
    "wall_s": (np.nan, "wall time of the run [s]"),
    "note": ("", "remarks"),
}


def _label(c):
    sweep = c["sweep"]
    if sweep == "young":
        return f"E = {c['young']:.0e} Pa"
    if sweep == "radius":
        return f"r = {c['radius']:.0e} m"
    if sweep == "ratio":
        return f"ratio = {c['ratio']:g} {c['motion']}"
    if sweep == "viscosity":
        return f"tau/dt = {c['tau_ratio']:.3g} {c['law']}"
    if sweep == "refusal":
        return f"tau/dt = {c['tau_ratio']:g} explicit refused"
    if sweep == "long":
        return f"long run {c['steps']:.0e} steps"
    return c["law"]


def run(out=".", smoke=False):
    """The stress study; writes stress.nc and stress.png into ``out``, prints
    the summary table, returns the Dataset.

    Variables (case,): the FIELDS of this module (parameters, dt, the
    critical step and its branch, the recurrence constants, ``observed``,
    ``bound``, ``estimate``, ``transverse``, ``passed``, the invariance
    checks, wall time, notes); (case, sample) ``u_over_length`` (U / L_init
    of the axial cases); (long_sample,) the long run's ``long_error``,
    ``long_bound``, ``long_estimate``, ``long_half_step_energy`` (E_k / H)
    and ``long_modified_energy_drift`` (H_k / H_0 - 1). attrs: the
    constants, the long run's wall time, energy band (theory and observed)
    and the tau-underflow probe's outcome. Runs with one numba thread (the
    caller's setting is restored afterwards).
    """
    os.makedirs(out, exist_ok=True)
    # two spheres per scene: threads only add launch and wake-up costs (with
    # numba's default two threads the step loop ran 4-20x slower here)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        ds = _run(out, smoke)
    finally:
        numba.set_num_threads(threads)
    return ds


def _run(out, smoke):
    clock = _time.perf_counter()
    size = SMOKE if smoke else FULL
    steps, samples = size["steps"], size["samples"]
    cases = []

    def add(sweep, c):
        c["sweep"] = sweep
        cases.append(c)
        return c

    young = [add("young", axial(young=E, steps=steps, samples=samples)) for E in size["young"]]
    radius = [add("radius", axial(radius=r, steps=steps, samples=samples))
              for r in size["radius"]]
    invariance(young, next(c for c in young if c["young"] == BASE["young"]))
    invariance(radius, next(c for c in radius if c["radius"] == BASE["radius"]))
    for q in size["ratio"]:
        add("ratio", axial(ratio=q, steps=steps, samples=samples))
        add("ratio", rotor(ratio=q, motion="bending", steps=steps, samples=samples))
        add("ratio", rotor(ratio=q, motion="torsion", steps=steps, samples=samples))
        add("ratio", length(q))
    viscous = {}
    for relaxation in ("exponential", "explicit"):
        for s in size[relaxation]:
            viscous[relaxation, s] = add("viscosity", axial(tau_ratio=s, relaxation=relaxation,
                                                             steps=steps, samples=samples))
    elastic = next(c for c in young if c["young"] == BASE["young"])
    huge = axial(viscosity=1e300, relaxation="exponential", steps=steps, samples=samples)
    add("equality", compare("Maxwell exponential eta=inf vs Elastic",
                            viscous["exponential", math.inf], elastic, exact=False))
    add("equality", compare("Maxwell explicit eta=inf vs exponential eta=inf",
                            viscous["explicit", math.inf], viscous["exponential", math.inf],
                            exact=True))
    add("equality", compare("Maxwell exponential eta=1e300 vs eta=inf",
                            huge, viscous["exponential", math.inf], exact=True))
    add("refusal", refusal())
    longest = add("long", axial(steps=size["long"], samples=1000))
    probe = probe_tau_underflow()
    elapsed = _time.perf_counter() - clock
    ds = _dataset(cases, longest, probe, elapsed, smoke)
    ds.to_netcdf(os.path.join(out, "stress.nc"))
    _plot(out, ds)
    _summary(ds)
    return ds


def _dataset(cases, longest, probe, elapsed, smoke):
    labels = [_label(c) for c in cases]
    data = {}
    for name, (default, long_name) in FIELDS.items():
        values = [c.get(name, default) for c in cases]
        if isinstance(default, str):
            values = np.array(values, dtype=str)
        elif isinstance(default, bool):
            values = np.array(values, dtype=np.int8)
        elif isinstance(default, int):
            values = np.array(values, dtype=np.int64)
        else:
            values = np.array(values, dtype=np.float64)
        data[name] = ("case", values, {"long_name": long_name})
    width = max(len(c["_u"]) for c in cases if "_u" in c and c["sweep"] != "long")
    u = np.full((len(cases), width), np.nan)
    for row, c in enumerate(cases):
        if "_u" in c and c["sweep"] != "long":
            u[row, :len(c["_u"])] = c["_u"]
    data["u_over_length"] = (("case", "sample"), u,
                             {"long_name": "U / L_init of the axial cases (nan: none)"})
    k = longest["_k"]
    s = math.sqrt(longest["W"]) / 2
    band = (1 / (1 + s), 1 / (1 - s))
    hs = longest["_half_step"]
    long_vars = {
        "long_step": ("long_sample", k),
        "long_error": ("long_sample", longest["_error"],
                       {"long_name": "relative error against the exact discrete solution"}),
        "long_bound": ("long_sample", bound(k, longest["x_over_a"])),
        "long_estimate": ("long_sample", estimate(k, longest["x_over_a"], longest["theta"])),
        "long_half_step_energy": ("long_sample", hs,
                                  {"long_name": "energy of the half-step velocities / H"}),
        "long_modified_energy_drift": ("long_sample", longest["_drift"],
                                       {"long_name": "modified energy H_k / H_0 - 1"}),
    }
    data.update(long_vars)
    energy_factor = 4 / (1 - s)
    # growth of the running largest error over the last two decades of steps
    late = k >= k[-1] / 100
    growth = float(np.polyfit(np.log(k[late]), np.log(np.maximum.accumulate(
        longest["_error"])[late]), 1)[0])
    ds = xr.Dataset(data, coords={"case": labels})
    ds.attrs.update(
        smoke=int(smoke), eps=EPS, fraction=FRACTION, strain=STRAIN, rotation_rad=ROTATION,
        roundings=ROUNDINGS, digits=DIGITS, wall_time_s=elapsed,
        bound="ROUNDINGS eps (K + 1) (1 + X / a)",
        estimate="eps (sqrt(K + 1) (1 + X / a) + K theta)",
        long_steps=int(longest["steps"]), long_wall_time_s=longest["wall_s"],
        long_error_growth=growth,
        long_us_per_step=1e6 * longest["wall_s"] / (longest["steps"] + 1),
        long_band_theory_low=band[0], long_band_theory_high=band[1],
        long_band_observed_low=float(hs.min()), long_band_observed_high=float(hs.max()),
        long_band_fill=float((hs.max() - hs.min()) / (band[1] - band[0])),
        long_modified_energy_drift=float(np.max(np.abs(longest["_drift"]))),
        long_modified_energy_bound=energy_factor * float(bound(k[-1], longest["x_over_a"])),
        long_modified_energy_estimate=energy_factor * float(
            estimate(k[-1], longest["x_over_a"], longest["theta"])),
        probe_tau_underflow=probe)
    return ds


def _summary(ds):
    a = ds.attrs
    print(f"stress: {ds.sizes['case']} cases in {a['wall_time_s']:.1f} s; relative errors "
          f"against exact answers; bound = {a['bound']}, ROUNDINGS = {a['roundings']}, "
          f"eps = {a['eps']:.3g}; estimate = {a['estimate']}")
    print(f"  {'case':<50}{'steps':>9}{'X/a':>9}{'observed':>11}{'bound':>10}{'estimate':>10}"
          f"{'obs/est':>9}{'transverse':>12}{'t. bound':>10}  ok")
    for c in range(ds.sizes["case"]):
        row = ds.isel(case=c)
        est = float(row.estimate)
        ratio = float(row.observed) / est if est > 0 else np.nan
        print(f"  {str(row.case.values):<50}{int(row.steps):>9}{float(row.x_over_a):>9.2g}"
              f"{float(row.observed):>11.2e}{float(row.bound):>10.2e}{est:>10.2e}"
              f"{ratio:>9.2g}{float(row.transverse):>12.2e}{float(row.transverse_bound):>10.2e}"
              f"  {'ok' if int(row.passed) else 'FAIL'}"
              + (f"  ({row.note.values})" if str(row.note.values) else ""))
    young, radius = ds.where(ds.sweep == "young", drop=True), ds.where(ds.sweep == "radius",
                                                                       drop=True)
    for name, part in (("E", young), ("radius", radius)):
        print(f"  scale invariance across {name}: U / L_init within "
              f"{float((part.invariance / part.invariance_bound).max()):.2g} of the bound "
              f"(largest {float(part.invariance.max()):.2e}); dt_crit scaled deviation "
              f"{float(part.scaled_step_deviation.max()):.2e}")
    print(f"  long run: {a['long_steps']} steps in {a['long_wall_time_s']:.1f} s "
          f"({a['long_us_per_step']:.1f} us/step); error {float(ds.long_error.max()):.2e} "
          f"(bound {float(ds.long_bound[-1]):.2e}, estimate {float(ds.long_estimate[-1]):.2e}, "
          f"growing like k^{a['long_error_growth']:.2f});"
          f" modified energy drift {a['long_modified_energy_drift']:.2e} (bound "
          f"{a['long_modified_energy_bound']:.2e}, estimate "
          f"{a['long_modified_energy_estimate']:.2e}); half-step energy / H in "
          f"[{a['long_band_observed_low']:.6f}, {a['long_band_observed_high']:.6f}], theory "
          f"[{a['long_band_theory_low']:.6f}, {a['long_band_theory_high']:.6f}] (filled "
          f"{a['long_band_fill']:.3f})")
    print(f"  probe, Maxwell exponential with eta = 5e-324 Pa s: {a['probe_tau_underflow']}")


@style()
def _plot(out, ds):
    fig, axes = figure(nrows=2, ncols=3, figsize=(16, 9))
    sweep = ds.sweep.values
    error = label("relative error", "1")

    def panel(ax, mask, x, xlabel, title):
        ax.loglog(x[mask], ds.observed.values[mask], "o", label="observed")
        ax.loglog(x[mask], ds.bound.values[mask], "k_", ms=12, label="bound")
        ax.loglog(x[mask], ds.estimate.values[mask], "x", color="0.5", label="estimate")
        ax.set(xlabel=xlabel, ylabel=error, title=title)

    panel(axes[0, 0], sweep == "young", ds.young.values, label("E", "Pa"),
          "Young modulus (elastic pair, dt = 0.1 dt_crit)")
    panel(axes[0, 1], sweep == "radius", ds.radius.values, label("r", "m"), "Particle radius")
    ax = axes[0, 2]
    for motion, marker in (("axial", "o"), ("bending", "s"), ("torsion", "^"), ("length", "D")):
        m = (sweep == "ratio") & (ds.motion.values == motion)
        q = ds.ratio.values[m]
        ax.loglog(q, ds.observed.values[m], marker, label=f"{motion}")
        ax.loglog(q, ds.bound.values[m], "_", ms=12, color=ax.lines[-1].get_color())
    ax.set(xlabel=label("bond radius / particle radius", "1"), ylabel=error,
           title="Radius ratio (marks: observed, dashes: bound)")
    ax.legend()
    ax = axes[1, 0]
    viscous = sweep == "viscosity"
    taus = np.unique(ds.tau_ratio.values[viscous])  # inf sorts last
    for law, marker in (("exponential", "o"), ("explicit", "s")):
        m = viscous & (ds.law.values == law)
        x = np.searchsorted(taus, ds.tau_ratio.values[m])
        ax.semilogy(x, ds.observed.values[m], marker, label=f"{law}")
        ax.semilogy(x, ds.bound.values[m], "_", ms=12, color=ax.lines[-1].get_color())
    ax.set_xticks(range(len(taus)), [f"{t:.0e}" if np.isfinite(t) else "inf" for t in taus],
                  rotation=45, fontsize=7)
    ax.set(xlabel=label(r"$\tau / dt$", "1"), ylabel=error,
           title="Maxwell viscosity (marks: observed, dashes: bound)")
    ax.legend()
    ax = axes[1, 1]
    k = ds.long_step.values
    ax.loglog(k[1:], np.maximum(ds.long_error.values[1:], 1e-17), ".", ms=3, label="observed")
    ax.loglog(k[1:], ds.long_bound.values[1:], "k-", label="bound")
    ax.loglog(k[1:], ds.long_estimate.values[1:], "--", color="0.5", label="estimate")
    ax.set(xlabel=label("step", "1"), ylabel=error,
           title=f"Long run, elastic pair: {ds.attrs['long_steps']:.0e} steps in "
                 f"{ds.attrs['long_wall_time_s']:.0f} s")
    ax.legend()
    ax = axes[1, 2]
    a = ds.attrs
    ax.plot(k, ds.long_half_step_energy.values, ".", ms=2, label="half-step energy / H")
    for level in (a["long_band_theory_low"], a["long_band_theory_high"]):
        ax.axhline(level, color="k", lw=1)
    ax.set(xlabel=label("step", "1"), ylabel=label("$E_k / H$", "1"),
           title=f"Half-step energy in 1 / (1 +- dt w0 / 2)\nmodified energy drift "
                 f"{a['long_modified_energy_drift']:.1e}")
    for ax in axes.flat[:2]:
        ax.legend()
    fig.suptitle("Stress tests: observed error against the exact answer and its round-off "
                 "bound")
    save(fig, out, "stress.png")
