"""Cantilever study: a clamped chain of bonded spheres under a constant end load,
creeping through its Maxwell bonds, against the closed forms.

The scene
---------
N_b + 1 equal touching spheres of radius r, centres x_k = x_0 + 2 r k a
(k = 0..N_b, unit axis a), bond b joining spheres b and b + 1. Sphere 0 is
clamped (``fixed_translation`` and ``fixed_rotation``); a constant force P e,
e a unit vector normal to a, acts on the centre of sphere N_b. The spheres are
rigid; only the bonds deform. With d = 2 r (centre distance) and the bond
constants of SPEC.md::

    L_init = d - 2 sqrt(r^2 - R_b^2),   A = pi R_b^2,   I = pi R_b^4 / 4
    k_b = E I / L_init   (bending)      k_s = G A / L_init   (shear)

Static tip deflection (elastic limit)
-------------------------------------
Small deflections, so the linearised law. Write u_k for the displacement of
centre k along e and theta_k for its rotation about a x e. For bond b
(i = b, j = b + 1, r_c = d a) SPEC's kinematics give, integrated over the
motion,

    shear      delta_b = u_{b+1} - u_b - d (theta_b + theta_{b+1}) / 2
    bending    phi_b   = theta_b - theta_{b+1}

and the law F_t = k_s delta_b e, M_t = -k_b phi_b (a x e) on sphere b.
The shear is the slip of the bond *midpoint*: a rotation of the two spheres
about the midpoint m_b (theta_b = theta_{b+1} = theta, u_{b+1} - u_b =
d theta) gives delta_b = 0. So a bond is a rotational spring (hinge) k_b at
its midpoint in series with a shear spring k_s.

Equilibrium. Sphere N_b carries P and the force -F_t of bond N_b - 1, so
that bond's shear force is P; every other sphere is free, so every bond
carries shear force P (statically determinate). Torques about the centres,
with mu_b = k_b (theta_{b+1} - theta_b) and the lever (r_c / 2) x F_t =
(d / 2) P on both spheres of a bond: the tip gives mu_{N_b-1} = P d / 2 and
sphere k gives mu_{k-1} = mu_k + P d, so

    mu_b = P d (N_b - b - 1/2) = P (x_N - m_b),

the moment of the load about the hinge of bond b. Geometry. theta_0 = 0 and
theta_{b+1} = theta_b + mu_b / k_b; u_{b+1} = u_b + delta_b + d (theta_b +
theta_{b+1}) / 2. Hinge b's rotation mu_b / k_b turns everything beyond its
midpoint rigidly, moving the tip by (x_N - m_b) mu_b / k_b; each shear slip
P / k_s translates everything beyond it. Summing::

    u = P sum_{b=0}^{N_b-1} [ (x_N - m_b)^2 / k_b + 1 / k_s ]
      = P [ d^2 (N_b^3 / 3 - N_b / 12) / k_b + N_b / k_s ]

(with x_N - m_b = 2 r (N_b - b - 1/2)). Euler-Bernoulli with E I over the
chain length N_b d, P (N_b d)^3 / (3 E I), is wrong by d / L_init: the spheres
are rigid and only the short bonds bend. :func:`linear_stiffness` assembles
the linearised law of every bond in 3-D; its static solution equals the sum
above to round-off for any axis (the tests check this).

Maxwell creep
-------------
With viscosity eta, tau_t = eta / G, F_t <- F_t (1 - dt / tau_t) + k_s dd_t.
The structure is statically determinate, so once the elastic transient has
gone every bond carries F_t = P for ever, and the law asks for
dd_t / dt = P / (k_s tau_t) = P L_init / (eta A): every bond's midpoint slips
at that rate (exactly, for the explicit and the exponential update alike).
The moments do not relax (``relax_moments=False``, SPEC's default), so the
rotations stay at their elastic values and the slips add up at the tip::

    du/dt = N_b P L_init / (eta A),    u(t) = u_static + N_b P L_init t / (eta A)

after the transient (the bending part is elastic for ever; the axial force is
of second order in the deflection). A suddenly applied load makes the tip
lag the quasi-static response by a fraction of the first period, so the
simulated line sits below this one by about (creep rate) x (that lag).

In steady creep every sphere moves at a constant velocity, so its net force
vanishes and Cundall's local damping, which only scales net forces, would not
change the rate; but the transient never quite dies under it: once the
oscillation's velocity is below the creep velocity, v keeps its sign, the
damping no longer dissipates the oscillation, and the damped force
F (1 - c sign(F v)) of an oscillating F no longer averages to its mean (for
F about 0 it averages to -c <|F|>, a friction against the creep). On the
chain of :func:`run` (c = 0.7, tau_t = 5 periods, rate fitted over periods
8..25) damping left on biases the rate by +3e-3, damping over the first 6
periods only by +1e-4; c = 0.2 left on, which has not killed the transient
by then, by -30 %. The study and the tests therefore damp the start-up
transient only (``damping_until``), then let the chain creep undamped and fit
the rate over many periods of the small residual oscillation (velocity
amplitude about the creep velocity).

Time scales
-----------
:func:`frequencies` gives the undamped angular frequencies of the clamped chain
from :func:`linear_stiffness`: the highest (axial and rotational, the lever
term k_s (d / 2)^2 / I_p and bending 4 k_b / I_p are as high as the axial
k_a / m) sets the leapfrog limit dt < 2 / w_max, the lowest (the first bending
mode) the period the relaxation time is chosen against.
"""

from __future__ import annotations

import os
import time as _time

import numpy as np

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, Trigger, default_pipeline, every
from viscobond.studies.analysis import with_geometry
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems import LocalDamping, PointLoad, Recorder
from viscobond.systems.bond_laws import Maxwell

#: Material and geometry of the study (SI units): glass-like spheres of 1 mm,
#: bonds of half the sphere radius, a soft (polymer-like) binder.
MATERIAL = {"radius": 1e-3, "radius_ratio": 0.5, "young": 1e8, "poisson": 0.3, "density": 2500.0}
#: The study's chain: bonds, end load [N], Cundall damping of the start-up.
N_BONDS, LOAD, DAMPING = 4, 5e-6, 0.7
#: Time step as a fraction of the stable step; damping lasts DAMPED first periods.
DT_FRACTION, DAMPED = 0.2, 6.0


# -- geometry and constants ---------------------------------------------------
def constants(radius=MATERIAL["radius"], radius_ratio=MATERIAL["radius_ratio"],
              young=MATERIAL["young"], poisson=MATERIAL["poisson"],
              density=MATERIAL["density"]) -> dict:
    """Per-bond and per-sphere constants of the chain (SPEC.md), SI units:
    L_init, A, I, J, G, the stiffnesses k_a = E A / L, k_s = G A / L,
    k_b = E I / L, k_tor = G J / L, the sphere mass m and inertia I_p."""
    r = float(radius)
    rb = radius_ratio * r
    length = 2 * r - 2 * np.sqrt(r * r - rb * rb)
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4
    shear = young / (2 * (1 + poisson))
    mass = density * 4.0 / 3.0 * np.pi * r**3
    return {"r": r, "d": 2 * r, "bond_radius": rb, "L_init": float(length), "A": area,
            "I": bend, "J": 2 * bend, "G": shear, "k_a": young * area / length,
            "k_s": shear * area / length, "k_b": young * bend / length,
            "k_tor": shear * 2 * bend / length, "m": mass, "I_p": 0.4 * mass * r * r}


def _unit(v, name):
    v = np.asarray(v, dtype=np.float64)
    norm = np.linalg.norm(v)
    if v.shape != (3,) or not np.isfinite(norm) or norm == 0:
        raise ValueError(f"cantilever.{name}: expected a non-zero 3-vector, got {v!r}")
    return v / norm


def directions(axis=(1.0, 0.0, 0.0), load_direction=None):
    """(a, e): the unit chain axis and the unit load direction normal to it.
    By default e is the part of y (of z for an axis along y) normal to a."""
    a = _unit(axis, "axis")
    if load_direction is None:
        trial = np.array([0.0, 1.0, 0.0]) if abs(a[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
        e = trial - a * (a @ trial)
    else:
        e = np.asarray(load_direction, dtype=np.float64)
        if abs(_unit(e, "load_direction") @ a) > 1e-12:
            raise ValueError("cantilever.load_direction: must be normal to the axis")
    return a, _unit(e, "load_direction")


# -- closed forms -------------------------------------------------------------
def static_deflection(n_bonds, load, parts=False, **material):
    """Elastic tip deflection along the load [m] (module docstring):
    u = P sum_b [(x_N - m_b)^2 / k_b + 1 / k_s], x_N - m_b = 2 r (N_b - b - 1/2).
    ``parts=True`` returns (bending, shear)."""
    c = constants(**material)
    arm = c["d"] * (n_bonds - np.arange(n_bonds) - 0.5)
    bending = load * float(np.sum(arm**2)) / c["k_b"]
    shear = load * n_bonds / c["k_s"]
    return (bending, shear) if parts else bending + shear


def creep_rate(n_bonds, load, viscosity, **material):
    """Steady Maxwell creep rate of the tip along the load [m/s]:
    N_b P L_init / (eta A) (only the shear creeps; 0 for eta = inf)."""
    c = constants(**material)
    return n_bonds * load * c["L_init"] / (viscosity * c["A"])


def linear_stiffness(n_bonds, axis=(1.0, 0.0, 0.0), **material):
    """Stiffness matrix of the clamped chain, linearised law of SPEC.md.

    Degrees of freedom (u_k, theta_k) of spheres 1..N_b, 6 each. Per bond,
    delta = u_j - u_i + [r_c]x (theta_i + theta_j) / 2 and
    phi = theta_i - theta_j carry the energy
    k_a |delta_n|^2 / 2 + k_s |delta_t|^2 / 2 + k_tor |phi_n|^2 / 2 + k_b |phi_t|^2 / 2,
    whose gradient is the law (F_t = k_s delta_t, M_t = -k_b phi_t on sphere i,
    torque (r_c / 2) x F_t on both). Returns (K, M): M the diagonal of masses
    and inertias."""
    c = constants(**material)
    a, _ = directions(axis)
    rc = c["d"] * a
    skew = np.array([[0, -rc[2], rc[1]], [rc[2], 0, -rc[0]], [-rc[1], rc[0], 0]])
    along = np.outer(a, a)
    across = np.eye(3) - along
    D = np.zeros((6, 12))
    D[:3, 0:3], D[:3, 6:9] = -np.eye(3), np.eye(3)
    D[:3, 3:6] = D[:3, 9:12] = 0.5 * skew
    D[3:, 3:6], D[3:, 9:12] = np.eye(3), -np.eye(3)
    C = np.zeros((6, 6))
    C[:3, :3] = c["k_a"] * along + c["k_s"] * across
    C[3:, 3:] = c["k_tor"] * along + c["k_b"] * across
    kb = D.T @ C @ D
    K = np.zeros((6 * (n_bonds + 1),) * 2)
    for b in range(n_bonds):
        K[6 * b:6 * b + 12, 6 * b:6 * b + 12] += kb
    M = np.tile([c["m"]] * 3 + [c["I_p"]] * 3, n_bonds)
    return K[6:, 6:], M


def frequencies(n_bonds, **material):
    """Undamped angular frequencies [rad/s] of the clamped chain, ascending."""
    K, M = linear_stiffness(n_bonds, **material)
    s = 1 / np.sqrt(M)
    return np.sqrt(np.abs(np.linalg.eigvalsh(K * np.outer(s, s))))


def critical_timestep(n_bonds, **material):
    """Leapfrog's stable step 2 / w_max of the elastic chain [s]."""
    return 2.0 / frequencies(n_bonds, **material)[-1]


# -- scene ----------------------------------------------------------------------
class before(Trigger):
    """Every step whose time is below ``time`` [s] (a transient-only system).

    >>> [k for k in range(5) if before(2.5)(k, 1.0 * k, 1.0)]
    [0, 1, 2]
    """

    def __init__(self, time: float):
        self.time = float(time)

    def __call__(self, step, time, dt):
        return time < self.time

    def __repr__(self):
        return f"before({self.time!r})"


def build(n_bonds=N_BONDS, load=LOAD, viscosity=np.inf, axis=(1.0, 0.0, 0.0), load_direction=None,
          origin=(0.0, 0.0, 0.0), damping=0.0, damping_until=None, relaxation="explicit",
          sample=100, columns=("position",), path=None, **material):
    """The clamped chain: N_b + 1 touching spheres along ``axis``, sphere 0
    clamped, a PointLoad of ``load`` [N] along ``load_direction`` (normal to
    the axis) on the last centre, Maxwell bonds of ``viscosity`` [Pa s]
    (inf: elastic), breakage off, Cundall ``damping`` (only while the time is
    below ``damping_until`` [s] if given), a Recorder of ``columns`` every
    ``sample`` steps (or on the Trigger ``sample``), streamed to ``path`` if
    given. ``material`` overrides :data:`MATERIAL`.

    Cundall damping only scales net forces, so it leaves a static equilibrium
    and a steady creep alone, but not a creep with an oscillation on top
    (module docstring): for creep, damp the start-up transient only."""
    m = {**MATERIAL, **material}
    a, e = directions(axis, load_direction)
    n = n_bonds + 1
    particles = Particles()
    particles.add(position=np.asarray(origin, float) + 2 * m["radius"] * np.arange(n)[:, None] * a,
                  radius=m["radius"], density=m["density"])
    particles.fixed_translation[0] = particles.fixed_rotation[0] = True
    bonds = Bonds.from_pairs(particles, np.c_[np.arange(n_bonds), np.arange(1, n)],
                             radius_ratio=m["radius_ratio"], young=m["young"],
                             poisson=m["poisson"], viscosity=viscosity)
    scene = Scene(particles, bonds, seed=0)
    scene.pipeline = default_pipeline(
        scene, law=Maxwell(relaxation=relaxation), breakage=False, damping=damping,
        loads=[PointLoad([n_bonds], force=load * e)],
        recorders=[Recorder(sample if isinstance(sample, Trigger) else every(sample), *columns,
                            path=path)])
    if damping and damping_until is not None:
        k = next(k for k, s in enumerate(scene.pipeline) if isinstance(s, LocalDamping))
        scene.pipeline[k] = LocalDamping(damping, trigger=before(damping_until))
    return scene


def tip_deflection(ds, load_direction, start=None):
    """Displacement of the last centre along the load [m], per sample, from
    ``start`` (default: the first recorded position)."""
    tip = ds.position.isel(particle=-1).values
    ref = tip[0] if start is None else np.asarray(start)
    return (tip - ref) @ np.asarray(load_direction)


def fit_line(t, u):
    """Least-squares (intercept, slope) of u(t)."""
    slope, intercept = np.polyfit(np.asarray(t), np.asarray(u), 1)
    return float(intercept), float(slope)


# -- the study -------------------------------------------------------------------


def setup(n_bonds=N_BONDS, tau_periods=10.0, **material):
    """Time scales of a creep run: dict of the first (bending) period, the
    stable step, dt, tau_t (``tau_periods`` first periods) and the viscosity
    eta = G tau_t that gives it."""
    w = frequencies(n_bonds, **material)
    period = 2 * np.pi / w[0]
    tau_t = tau_periods * period
    return {"period": period, "critical_dt": 2.0 / w[-1], "dt": DT_FRACTION * 2.0 / w[-1],
            "tau_t": tau_t, "viscosity": tau_t * constants(**material)["G"]}


def creep(n_bonds=N_BONDS, load=LOAD, tau_periods=10.0, periods=250.0, fit_from=None,
          relaxation="explicit", axis=(1.0, 0.0, 0.0), samples=400, path=None,
          columns=("position",)):
    """Run the creeping cantilever for ``periods`` first bending periods,
    damping the first :data:`DAMPED`; fit u(t) from ``fit_from`` periods
    (default DAMPED + 2) on. About ``samples`` samples over the run, plus 40
    a period before the fit window (the start-up transient). Returns
    (Dataset of the recorded ``columns`` and the chain's geometry (see
    :func:`studies.analysis.with_geometry`), dict of results)."""
    ts = setup(n_bonds, tau_periods)
    steps = int(np.rint(periods * ts["period"] / ts["dt"]))
    _, e = directions(axis)
    start = (DAMPED + 2.0 if fit_from is None else fit_from) * ts["period"]
    fine = max(1, int(ts["period"] / ts["dt"] / 40))
    sample = every(max(1, steps // samples)) | (before(start) & every(fine))
    scene = build(n_bonds, load, ts["viscosity"], axis=axis, damping=DAMPING,
                  damping_until=DAMPED * ts["period"], relaxation=relaxation,
                  sample=sample, columns=columns, path=path)
    x0 = scene.particles.position[-1].copy()
    clock = _time.perf_counter()
    ds = scene.run(steps=steps, dt=ts["dt"], progress=False)
    wall = _time.perf_counter() - clock
    ds = with_geometry(ds, scene.particles, scene.bonds)
    t, u = ds.time.values, tip_deflection(ds, e, x0)
    window = t >= start
    intercept, slope = fit_line(t[window], u[window])
    bending, shear = static_deflection(n_bonds, load, parts=True)
    rate = creep_rate(n_bonds, load, ts["viscosity"])
    res = dict(n_bonds=n_bonds, load=load, relaxation=relaxation, steps=steps, wall=wall,
               fit_from=start, bending=bending, shear=shear, static=bending + shear,
               rate=rate, measured_rate=slope, rate_error=slope / rate - 1,
               intercept=intercept, intercept_error=intercept / (bending + shear) - 1,
               lag_periods=(bending + shear - intercept) / (rate * ts["period"]), t=t, u=u,
               **ts)
    return ds, res


def run(out=".", smoke=False):
    """The creeping cantilever: a clamped chain of 5 spheres (4 bonds) under a
    constant end load, Maxwell bonds. Writes cantilever.nc (positions and bond
    forces and moments, streamed while the run goes, then rewritten with the
    tip deflection, the geometry that ``viscobond render`` needs and the
    closed-form numbers: the returned Dataset) and
    cantilever.png (tip deflection against time with the analytic creep
    line) into ``out``; returns the Dataset, the closed-form and measured
    numbers in its attrs.

    Choices. P = 5e-6 N gives a tip deflection of 2.3e-8 m, 2.9e-6 of the
    8 mm chain, so the geometric non-linearity (relative order (u / L)^2) is
    nil. dt = 0.2 of the elastic chain's stable step (from :func:`frequencies`,
    rotational branch included; 1/1370 of the first period). The shear
    relaxation time tau_t = eta / G is 10 first bending periods (5 with
    ``smoke``), so the creep is slow against the dynamics and the elastic
    response is reached long before the creep counts; Cundall damping 0.7
    over the first 6 periods kills the start-up transient, then the chain
    creeps undamped (see the module docstring on why), for 250 periods = 25
    tau_t (25 periods = 5 tau_t with ``smoke``). Creep over 25 tau_t adds a
    fifth of the elastic deflection: the bending part, which stays elastic,
    is 129 times the shear part for this chain. The rate is fitted from
    period 8 on.
    """
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "cantilever.nc")
    tau_periods, periods = (5.0, 25.0) if smoke else (10.0, 250.0)
    ds, res = creep(tau_periods=tau_periods, periods=periods, path=path,
                    columns=("position", "force_normal", "force_tangential", "moment_normal",
                             "moment_tangential"))
    t, u = res["t"], res["u"]
    ds["tip_deflection"] = ("time", u, {"units": "m",
                                        "long_name": "tip displacement along the load"})
    ds["tip_deflection_analytic"] = ("time", res["static"] + res["rate"] * t,
                                     {"units": "m", "long_name": "u_static + creep rate * t"})
    attrs = {"n_bonds": res["n_bonds"], "load_N": res["load"], "relaxation": res["relaxation"],
             "viscosity_Pa_s": res["viscosity"], "tau_t_s": res["tau_t"], "damping": DAMPING,
             "damped_until_s": DAMPED * res["period"], "first_period_s": res["period"],
             "critical_dt_s": res["critical_dt"], "L_init_m": constants()["L_init"],
             "static_bending_m": res["bending"], "static_shear_m": res["shear"],
             "static_deflection_m": res["static"], "creep_rate_analytic_m_s": res["rate"],
             "creep_rate_measured_m_s": res["measured_rate"],
             "creep_rate_rel_error": res["rate_error"], "fit_from_s": res["fit_from"],
             "intercept_measured_m": res["intercept"],
             "intercept_rel_error": res["intercept_error"],
             "lag_periods": res["lag_periods"], "wall_time_s": res["wall"]}
    ds.attrs.update(attrs)
    ds.to_netcdf(path)
    _plot(out, ds, res)
    print(f"cantilever: {res['n_bonds']} bonds, P = {res['load']:.3g} N, "
          f"tau_t = {res['tau_t']:.4g} s = {tau_periods:g} bending periods, "
          f"{res['steps']} steps of {res['dt']:.3g} s in {res['wall']:.1f} s")
    print(f"  {'quantity':<26}{'measured':>13}{'analytic':>13}{'rel. error':>12}")
    print(f"  {'creep rate [m/s]':<26}{res['measured_rate']:13.5e}{res['rate']:13.5e}"
          f"{res['rate_error']:12.2e}")
    print(f"  {'u(0) of the fitted line [m]':<26}{res['intercept']:13.5e}{res['static']:13.5e}"
          f"{res['intercept_error']:12.2e}")
    print(f"  (the line's offset is a start-up lag of {res['lag_periods']:.2f} first periods)")
    return ds


@style()
def _plot(out, ds, res):
    t, u, tau = res["t"], res["u"], res["tau_t"]
    bending, shear, rate = res["bending"], res["shear"], res["rate"]
    s = t / tau
    nm = 1e9
    fig, (top, bottom) = figure(nrows=2, figsize=(7, 6.5), sharex=True)
    top.plot(s, u * nm, "-", color="C0", lw=1.2, label="simulation")
    top.plot(s, (bending + shear + rate * t) * nm, "--", color="k", lw=1,
             label=r"analytic $u_{static} + N_b P L_{init}\, t / (\eta A)$")
    top.axhline(bending * nm, color="C2", ls=":", lw=1, label="bending part (elastic)")
    top.axvspan(0, DAMPED * res["period"] / tau, color="C1", alpha=0.15, lw=0,
                label="local damping on")
    if s[-1] > 4 * res["fit_from"] / tau:  # a long run: zoom on the start-up
        inset = top.inset_axes([0.3, 0.1, 0.33, 0.5])
        early = t <= 1.5 * res["fit_from"]
        inset.plot(s[early], u[early] * nm, "-", color="C0", lw=1)
        inset.plot(s[early], (bending + shear + rate * t[early]) * nm, "--", color="k", lw=1)
        inset.axvspan(0, DAMPED * res["period"] / tau, color="C1", alpha=0.15, lw=0)
        inset.set_title("start-up", fontsize=8)
        inset.tick_params(labelsize=7)
    top.set(ylabel=label(ds.tip_deflection, units="nm"), ylim=(0, None),
            title=f"Creeping cantilever: {res['n_bonds']} Maxwell bonds, end load "
                  f"{res['load']:.0e} N")
    top.legend(loc="lower right")
    creep_part = u - bending - shear
    bottom.plot(s, creep_part * nm, "-", color="C0", lw=1.2, label="simulation")
    bottom.plot(s, rate * t * nm, "--", color="k", lw=1, label="analytic")
    bottom.axvspan(res["fit_from"] / tau, s[-1], color="0.92", lw=0, zorder=0,
                   label="fit window")
    top_value = rate * t[-1] * nm
    bottom.set(xlabel=label(r"time / $\tau_t$   ($\tau_t = \eta / G$)", "1"),
               ylabel=label(r"$u - u_{static}$", "nm"),
               ylim=(-0.15 * top_value, 1.15 * top_value),
               title=f"creep: rate {res['measured_rate']:.4e} m/s, analytic "
                     f"{res['rate']:.4e} m/s (error {res['rate_error']:+.1e})")
    bottom.legend(loc="upper left")
    save(fig, out, "cantilever.png")
