"""Stability study: a map of stable / unstable runs over dt / dt_crit and
tau / dt, with the theoretical boundaries drawn over it (REFERENCE.md
"Stability").

Cases
-----
*Axial.* One sphere on a bond to a clamped one, rotations held: the axial
mode w0 = sqrt(k_a / m) is the fastest and dt_crit = 2 / w0 (what
:func:`engine.critical_timestep` gives for the elastic bond, checked). The
Maxwell bond (tau = eta / E) is run with both relaxation updates over a grid
of dt / dt_crit and tau / dt, plus the elastic limit (viscosity = inf).
With W = (dt w0)^2 and z = dt / tau, leapfrog and the force update
F <- a F + g k du act on (dt v, dt^2 F / m) by [[1, -1], [g W, a - g W]]
(trace 1 + a - g W, determinant a), stable while |a| < 1 and
|1 + a - g W| < 1 + a:

- explicit (a = 1 - z, g = 1): W + 2 z < 4;
- exponential (a = e^-z, g = (1 - e^-z) / z): W < 2 z coth(z / 2);
- elastic (a = 1, g = 1): dt w0 < 2;
- trapezoidal (a = (1 - z / 2) / (1 + z / 2), g = 1 / (1 + z / 2), not
  mapped here): 2 (1 + a) / g = 4, so dt w0 < 2 for every tau, as elastic.

*Rotational.* A free chain of four light spheres (a tenth of the solid
sphere's inertia) on fat bonds, elastic: its fastest mode lives in the
rotations (lever k_s (d / 2)^2 / I and bending). dt is given over the exact
2 / w_max of the linearised scene (assembled from the bonds' 12 x 12 blocks
of engine.timestep); marked on it: the estimate critical_timestep (rotational
branch) and the exact step with the rotations left out (all rotations
clamped), which is too large: it is run too and blows up.

Classification
--------------
Each run starts from a small velocity kick (displacements ~1e-6 of the bond
length: linear) and runs ``STEPS`` steps with ``insist=True``; the energy
(kinetic, from the half-step velocities, plus the elastic energy stored in
the bonds, |F|^2 / 2k per spring) is evaluated every ``CHUNK`` steps. A run
is unstable if it goes non-finite (NonFiniteError) or its energy exceeds
``GROWTH`` = 1e3 times the initial one. Why 1e3: a stable linear run never
gains energy beyond a bounded factor that only becomes large as the point
nears the boundary (that energy mixes the force at step n with the velocity
at n + 1/2; relaxation only removes energy), while an unstable one grows
like rho^(2 n), rho the spectral radius of the step map. Measured on the
full grid: at most 7.7 at the points more than 5 % inside the boundaries
(35 elastic at dt w0 = 1.95), and rho >= 1.14 at those more than 5 % beyond,
which passes 1e3 within ~25 of the STEPS = 400 steps; the threshold sits
more than a factor 100 from both. ``spectral_radius`` (the
linear map's) is stored alongside for comparison.
"""

from __future__ import annotations

import math
import os
import time as _time

import numpy as np
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, Scene, critical_timestep, default_pipeline
from viscobond.engine.timestep import bond_blocks
from viscobond.studies.analysis import bond_stiffness, table_energies
from viscobond.studies.plotting import figure, label, save, style
from viscobond.systems.bond_laws import Elastic, Maxwell

RELAXATION = ("explicit", "exponential")
#: energy growth factor above which a run counts as unstable
GROWTH = 1e3
STEPS = 400
CHUNK = 20
#: initial kick: this fraction of w0 L_init as a velocity
KICK = 1e-6


# -- theory ---------------------------------------------------------------------------
def boundary(relaxation, tau_ratio):
    """The boundary dt / dt_crit (dt_crit = 2 / w0) at tau / dt for the axial
    case: the largest r with (2 r)^2 below the limit at z = 1 / tau_ratio
    (nan where no dt is stable, explicit with tau / dt <= 1 / 2)."""
    s = np.asarray(tau_ratio, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = 1.0 / s
        if relaxation == "explicit":
            limit = 4.0 - 2.0 * z
        elif relaxation == "exponential":
            limit = np.where(np.isinf(s), 4.0, 2.0 * z / np.tanh(z / 2.0))
        elif relaxation in ("elastic", "trapezoidal"):
            limit = np.full_like(s, 4.0)
        else:
            raise ValueError(relaxation)
        return np.where(limit > 0, np.sqrt(np.maximum(limit, 0.0)) / 2.0, np.nan)


def spectral_radius(relaxation, dt_ratio, tau_ratio):
    """Spectral radius of the (dt v, dt^2 F / m) step map (module docstring)."""
    W = (2.0 * dt_ratio) ** 2
    z = 0.0 if np.isinf(tau_ratio) or relaxation == "elastic" else 1.0 / tau_ratio
    if z == 0.0:
        a, g = 1.0, 1.0
    elif relaxation == "explicit":
        a, g = 1.0 - z, 1.0
    elif relaxation == "trapezoidal":
        a, g = (1.0 - z / 2) / (1.0 + z / 2), 1.0 / (1.0 + z / 2)
    else:
        a, g = math.exp(-z), -math.expm1(-z) / z
    return float(np.abs(np.linalg.eigvals([[1.0, -1.0], [g * W, a - g * W]])).max())


# -- scenes ---------------------------------------------------------------------------
def axial():
    """Sphere 1 on a bond to the clamped sphere 0 along x, rotations held.
    Returns (particles, bonds, w0)."""
    p = Particles()
    p.add(position=[[0.0, 0.0, 0.0], [2e-3, 0.0, 0.0]], radius=1e-3, density=2500.0)
    p.fixed_translation[0] = True
    p.fixed_rotation[:] = True
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    w0 = math.sqrt(float(bond_stiffness(b)["k_a"][0]) / float(p.mass[1]))
    return p, b, w0


def light_spheres():
    """Rotation-dominated: a free chain of 4 spheres of unequal radii whose
    inertia is 0.04 m r^2 (a tenth of the solid sphere's), fat bonds (radius
    ratio 0.9): the highest mode is rotational (lever + bending)."""
    r = np.array([1e-3, 1.2e-3, 0.9e-3, 1.1e-3])
    x = np.concatenate([[0], np.cumsum(r[:-1] + r[1:])])
    p = Particles()
    mass = 2500.0 * 4 / 3 * np.pi * r**3
    p.add(position=np.stack([x, 0.2 * x, 0 * x], 1), radius=r, mass=mass,
          inertia=0.04 * mass * r**2)
    b = Bonds.from_pairs(p, [(0, 1), (1, 2), (2, 3)], radius_ratio=0.9, young=1e8, poisson=0.3)
    return p, b


def exact_step(p, b):
    """(2 / w_max, top eigenvector's rotational share) of the linearised scene,
    the full 6n x 6n matrix from engine.timestep's bond blocks."""
    k = bond_stiffness(b)
    n = len(p)
    st = np.where(p.fixed_translation, 0.0, 1.0 / np.sqrt(p.mass))
    sr = np.where(p.fixed_rotation, 0.0, 1.0 / np.sqrt(p.inertia))
    per = np.concatenate([np.repeat(st[:, None], 3, 1), np.repeat(sr[:, None], 3, 1)], 1)
    dof = np.concatenate([6 * b.i[:, None] + np.arange(6), 6 * b.j[:, None] + np.arange(6)], 1)
    rc = p.position[b.j] - p.position[b.i]
    blocks = bond_blocks(rc, k["k_a"], k["k_s"], k["k_b"], k["k_tor"], per.reshape(-1)[dof])
    A = np.zeros((6 * n, 6 * n))
    for e in range(len(b)):
        A[np.ix_(dof[e], dof[e])] += blocks[e]
    w2, vec = np.linalg.eigh(A)
    rot = np.tile([False] * 3 + [True] * 3, n)
    return 2.0 / math.sqrt(w2[-1]), float(np.sum(vec[rot, -1] ** 2))


def energy(p, b):
    """Kinetic (half-step velocities) + stored elastic energy [J] of the
    tables' current state (:func:`studies.analysis.table_energies`)."""
    return sum(table_energies(p, b))


def classify(p, b, law, dt, steps=STEPS):
    """Run from the particles' current (kicked) state; returns (stable, growth)
    with growth the largest energy / initial energy seen (inf: non-finite)."""
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=law, breakage=False)
    e0 = energy(p, b)
    growth = 1.0
    done = 0
    while done < steps:
        n = min(CHUNK, steps - done)
        try:
            scene.run(steps=n, dt=dt, insist=True, progress=False)
        except NonFiniteError:
            return False, math.inf
        done += n
        e = energy(p, b)
        if not math.isfinite(e):
            return False, math.inf
        growth = max(growth, e / e0)
        if growth > GROWTH:
            return False, growth
    return True, growth


def axial_run(relaxation, dt_ratio, tau_ratio, dt_crit):
    p, b, w0 = axial()
    dt = dt_ratio * dt_crit
    if relaxation == "elastic" or np.isinf(tau_ratio):
        law = Elastic()
    else:
        law = Maxwell(relaxation)
        b.viscosity = b.young * tau_ratio * dt  # tau = eta / E
    L = float(b.length_init[0])
    p.velocity[1] = KICK * w0 * L * np.array([1.0, 0.3, -0.2])
    return classify(p, b, law, dt)


def rotation_run(dt):
    p, b = light_spheres()
    rng = np.random.default_rng(0)
    L = float(b.length_init.min())
    w = math.sqrt(float(bond_stiffness(b)["k_a"].max() / p.mass.min()))
    p.velocity = rng.normal(0, KICK * w * L, (len(p), 3))
    p.angular_velocity = rng.normal(0, KICK * w * L / p.radius.min(), (len(p), 3))
    return classify(p, b, Elastic(), dt, steps=3 * STEPS)


# -- the study ------------------------------------------------------------------------
def run(out=".", smoke=False):
    """The stability map; writes stability.nc and stability.png into ``out``,
    prints a summary table, returns the Dataset.

    Variables: (relaxation, dt_ratio, tau_ratio) ``stable`` (int 0/1),
    ``growth`` (largest energy / initial, inf: non-finite),
    ``spectral_radius`` (the linear step map's); (relaxation, tau_ratio)
    ``boundary`` (theory, dt / dt_crit); (dt_ratio,) ``stable_elastic``,
    ``growth_elastic``; (rotation_ratio,) ``stable_rotation``,
    ``growth_rotation``. attrs: w0, dt_crit, the rotational case's exact
    step, estimate and rotations-left-out step (and that step's run), the
    criterion.
    """
    os.makedirs(out, exist_ok=True)
    clock = _time.perf_counter()
    if smoke:
        dt_ratio = np.linspace(0.5, 1.3, 9)
        tau_ratio = np.logspace(math.log10(0.3), 2.0, 7)
        rotation_ratio = np.linspace(0.5, 1.3, 9)
    else:
        dt_ratio = np.linspace(0.5, 1.3, 33)
        tau_ratio = np.logspace(math.log10(0.3), 2.0, 25)
        rotation_ratio = np.linspace(0.5, 1.3, 33)
    p, b, w0 = axial()
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Elastic(), breakage=False)
    estimate = critical_timestep(scene)
    dt_crit = 2.0 / w0
    if abs(float(estimate) / dt_crit - 1) > 1e-9:
        raise RuntimeError(f"stability: critical_timestep {float(estimate)} != 2 / w0 {dt_crit}")

    shape = (len(RELAXATION), len(dt_ratio), len(tau_ratio))
    stable = np.zeros(shape, dtype=np.int8)
    growth = np.zeros(shape)
    rho = np.zeros(shape)
    for m, mode in enumerate(RELAXATION):
        for i, r in enumerate(dt_ratio):
            for j, s in enumerate(tau_ratio):
                ok, g = axial_run(mode, r, s, dt_crit)
                stable[m, i, j], growth[m, i, j] = ok, g
                rho[m, i, j] = spectral_radius(mode, r, s)
    elastic = [axial_run("elastic", r, np.inf, dt_crit) for r in dt_ratio]
    t_axial = _time.perf_counter() - clock

    p, b = light_spheres()
    exact, rot_share = exact_step(p, b)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Elastic(), breakage=False)
    rot_estimate = critical_timestep(scene)
    p.fixed_rotation[:] = True
    no_rotation = exact_step(p, b)[0]
    rotation = [rotation_run(q * exact) for q in rotation_ratio]
    no_rotation_run = rotation_run(no_rotation)
    elapsed = _time.perf_counter() - clock

    dims = ("relaxation", "dt_ratio", "tau_ratio")
    ds = xr.Dataset(
        {"stable": (dims, stable, {"long_name": "1: stable, 0: unstable (growth > "
                                                f"{GROWTH:g} or non-finite)"}),
         "growth": (dims, growth, {"long_name": "largest energy / initial energy (inf: "
                                                "non-finite)"}),
         "spectral_radius": (dims, rho, {"long_name": "spectral radius of the linear step map"}),
         "boundary": (("relaxation", "tau_ratio"),
                      np.stack([boundary(m, tau_ratio) for m in RELAXATION]),
                      {"long_name": "theoretical boundary dt / dt_crit (nan: none stable)"}),
         "stable_elastic": ("dt_ratio", np.array([e[0] for e in elastic], np.int8)),
         "growth_elastic": ("dt_ratio", np.array([e[1] for e in elastic])),
         "stable_rotation": ("rotation_ratio", np.array([e[0] for e in rotation], np.int8)),
         "growth_rotation": ("rotation_ratio", np.array([e[1] for e in rotation]))},
        coords={"relaxation": list(RELAXATION),
                "dt_ratio": ("dt_ratio", dt_ratio, {"long_name": "dt / dt_crit, dt_crit = 2 / w0"}),
                "tau_ratio": ("tau_ratio", tau_ratio, {"long_name": "tau / dt"}),
                "rotation_ratio": ("rotation_ratio", rotation_ratio,
                                   {"long_name": "dt / (2 / w_max), rotational case"})})
    ds.attrs.update(
        w0_rad_s=w0, dt_crit_s=dt_crit, critical_timestep_s=float(estimate),
        growth_threshold=GROWTH, steps=STEPS, rotation_steps=3 * STEPS, check_every=CHUNK,
        kick=KICK, rotation_exact_step_s=exact, rotation_top_mode_rotational_share=rot_share,
        rotation_estimate_s=float(rot_estimate), rotation_estimate_branch=rot_estimate.branch,
        rotation_estimate_ratio=float(rot_estimate) / exact,
        rotation_left_out_step_s=no_rotation, rotation_left_out_ratio=no_rotation / exact,
        rotation_left_out_stable=int(no_rotation_run[0]),
        rotation_left_out_growth=no_rotation_run[1],
        wall_time_s=elapsed, wall_time_axial_s=t_axial,
        criterion=f"unstable: NonFiniteError or (kinetic + stored) energy > {GROWTH:g} x "
                  f"initial within the run, checked every {CHUNK} steps")
    ds.to_netcdf(os.path.join(out, "stability.nc"))
    _plot(out, ds)
    _summary(ds)
    return ds


def disagreements(ds, relaxation, margin):
    """(points more than ``margin`` inside the boundary that blew up, points
    more than ``margin`` beyond it that stayed stable, points compared)."""
    r = ds.dt_ratio.values[:, None]
    bound = ds.boundary.sel(relaxation=relaxation).values[None, :]
    st = ds.stable.sel(relaxation=relaxation).values.astype(bool)
    inside = np.where(np.isnan(bound), False, r < (1 - margin) * bound)
    beyond = np.where(np.isnan(bound), True, r > (1 + margin) * bound)
    return int(np.sum(inside & ~st)), int(np.sum(beyond & st)), int(np.sum(inside | beyond))


def _summary(ds):
    a = ds.attrs
    n = ds.stable.size + ds.dt_ratio.size + ds.rotation_ratio.size + 1
    print(f"stability: {n} runs of {a['steps']} steps ({a['rotation_steps']} rotational) in "
          f"{a['wall_time_s']:.1f} s; unstable: non-finite or energy > {a['growth_threshold']:g}"
          f" x initial")
    print(f"  {'case':<14}{'stable':>8}{'unstable':>10}{'wrong side >5%':>16}{'>10%':>7}"
          f"{'compared(5%)':>14}")
    for mode in RELAXATION:
        st = ds.stable.sel(relaxation=mode).values
        w5 = disagreements(ds, mode, 0.05)
        w10 = disagreements(ds, mode, 0.10)
        print(f"  {mode:<14}{int(st.sum()):8d}{int(st.size - st.sum()):10d}"
              f"{w5[0] + w5[1]:16d}{w10[0] + w10[1]:7d}{w5[2]:14d}")
    r, se = ds.dt_ratio.values, ds.stable_elastic.values.astype(bool)
    wrong = int(np.sum((r < 0.95) & ~se) + np.sum((r > 1.05) & se))
    print(f"  {'elastic':<14}{int(se.sum()):8d}{int((~se).sum()):10d}{wrong:16d}")
    q, sr = ds.rotation_ratio.values, ds.stable_rotation.values.astype(bool)
    wrong = int(np.sum((q < 0.95) & ~sr) + np.sum((q > 1.05) & sr))
    print(f"  {'rotational':<14}{int(sr.sum()):8d}{int((~sr).sum()):10d}{wrong:16d}")
    print(f"  rotational case: estimate / exact = {a['rotation_estimate_ratio']:.4f} "
          f"({a['rotation_estimate_branch']} branch), rotations left out / exact = "
          f"{a['rotation_left_out_ratio']:.4f} (run there: "
          f"{'stable' if a['rotation_left_out_stable'] else 'unstable'})")


@style()
def _plot(out, ds):
    fig, axes = figure(nrows=1, ncols=3, figsize=(15, 4.8))
    s = ds.tau_ratio.values
    r = ds.dt_ratio.values
    fine = np.logspace(np.log10(s[0]), np.log10(s[-1]), 400)
    for ax, mode in zip(axes[:2], RELAXATION):
        st = ds.stable.sel(relaxation=mode).values.astype(bool)
        S, R = np.meshgrid(s, r)
        ax.scatter(S[st], R[st], marker="o", s=18, color="tab:green", label="stable run")
        ax.scatter(S[~st], R[~st], marker="x", s=18, color="tab:red", label="unstable run")
        ax.plot(fine, boundary(mode, fine), "k-", lw=1.5, label=f"theory ({mode})")
        ax.axhline(1.0, color="0.4", ls="--", lw=1, label=r"elastic $dt\,w_0 = 2$")
        other = RELAXATION[1 - RELAXATION.index(mode)]
        ax.plot(fine, boundary(other, fine), ":", color="0.5", lw=1, label=f"theory ({other})")
        ax.set(xscale="log", xlabel=label(r"$\tau / dt$", "1"),
               ylabel=label(r"$dt / dt_{crit}$, $dt_{crit} = 2/w_0$", "1"),
               ylim=(r[0] - 0.05, r[-1] + 0.05),
               title=f"Maxwell, {mode} relaxation: axial bond to a clamp")
        formula = (r"$(dt\,w_0)^2 + 2\,dt/\tau = 4$" if mode == "explicit"
                   else r"$(dt\,w_0)^2 = 2z\coth(z/2)$, $z = dt/\tau$")
        ax.text(0.97, 0.03, formula, transform=ax.transAxes, ha="right", fontsize=9,
                bbox=dict(fc="w", ec="0.7"))
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
    # elastic row, drawn as a strip on the right of both maps
    se = ds.stable_elastic.values.astype(bool)
    for ax in axes[:2]:
        x = s[-1] * 1.6
        ax.scatter(np.full(se.sum(), x), r[se], marker="o", s=18, color="tab:green")
        ax.scatter(np.full((~se).sum(), x), r[~se], marker="x", s=18, color="tab:red")
        ax.set_xlim(s[0] / 1.3, x * 1.4)
        ax.text(x, r[-1] + 0.02, r"$\tau=\infty$", ha="center", fontsize=7)
    ax = axes[2]
    q = ds.rotation_ratio.values
    g = np.minimum(ds.growth_rotation.values, 1e30)
    sr = ds.stable_rotation.values.astype(bool)
    ax.semilogy(q[sr], g[sr], "o", color="tab:green", label="stable run")
    ax.semilogy(q[~sr], g[~sr], "x", color="tab:red", label="unstable run (capped 1e30)")
    a = ds.attrs
    ax.axvline(1.0, color="k", lw=1.5, label=r"exact $2/w_{max}$ (rotational mode)")
    ax.axvline(a["rotation_estimate_ratio"], color="tab:blue", ls="--",
               label=f"critical_timestep ({a['rotation_estimate_branch']}): "
                     f"{a['rotation_estimate_ratio']:.3f}")
    right = max(q[-1], 1.0) + 0.08
    ax.text(0.02, 0.97, "rotations left out:\n"
            f"2/w_max = {a['rotation_left_out_ratio']:.2f} x exact\n"
            f"(off the axis) -->\nrun there: "
            f"{'stable' if a['rotation_left_out_stable'] else 'blows up'}",
            transform=ax.transAxes, ha="left", va="top", fontsize=8, color="tab:orange")
    ax.axhline(a["growth_threshold"], color="0.5", ls=":", lw=1, label="threshold")
    ax.set(xlabel=label(r"$dt / (2/w_{max})$", "1"), ylabel=label("largest energy / initial", "1"),
           title="Rotational branch: 4 light spheres, elastic",
           xlim=(min(q[0], 0.5) - 0.05, right))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.suptitle(f"Leapfrog stability: stable / unstable runs ({a['steps']} steps, unstable: "
                 f"non-finite or energy x{a['growth_threshold']:g}) against theory")
    save(fig, out, "stability.png")
