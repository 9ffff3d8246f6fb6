"""Plain vectorised numpy twins of the bond kernels, and a whole bonded step built from them.

Written vectorised over bonds and from the formulas of SPEC.md (axis-angle
form of the rotations), not translated from the kernels: independent
references for the tests (``tests/reference.py`` re-exports them) and the
numpy baseline of the benchmark study (:class:`NumpyStep`).
"""

from __future__ import annotations

import numpy as np


def skew(v):
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def axis_angle(axis, angle):
    """Rodrigues: rotation matrices for unit axes (..., 3) and angles (...)."""
    K = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * K @ K


def kinematics(x, v, w, r, i, j, rb, n_prev, dt):
    """Returns (n, L_b, T, dd_n, dd_t, dphi_n, dphi_t) for every bond: SPEC's
    v_rel dt and w_rel dt in the mid-step geometry, the mean rotation's lever
    in Cayley form, split about the mid-step normal and turned onto the
    current one; T the mean rotation of the spheres corrected onto n.

    x, v, w : (n, 3) positions [m], half-step velocities [m/s] and angular
    velocities [rad/s]; r : (n,) radii [m]; i, j : (nb,) int particles;
    rb : (nb,) bond radii [m]; n_prev : (nb, 3) previous unit normals;
    dt : float [s], the span of the motion. T is (nb, 3, 3), the rest (nb, 3)
    (L_b (nb,) [m]).
    """
    rc = x[j] - x[i]
    unit = lambda u: u / np.linalg.norm(u, axis=1, keepdims=True)
    n = unit(rc)
    L = np.linalg.norm(rc, axis=1) - np.sqrt(r[i] ** 2 - rb**2) - np.sqrt(r[j] ** 2 - rb**2)
    D = (v[j] - v[i]) * dt
    mid = rc - D / 2
    m = unit(mid)
    phi = (w[i] + w[j]) * dt / 2
    a = np.linalg.norm(phi, axis=1, keepdims=True)
    g = phi * np.where(a > 0, 2 * np.tan(a / 2) / np.where(a > 0, a, 1), 1.0)
    ends = D - np.cross(g, mid)
    apply = lambda R, u: np.einsum("bij,bj->bi", R, u)
    along = lambda u: m * np.sum(m * u, axis=1, keepdims=True)
    turn = rotation_between(m, n)
    w_rel = (w[i] - w[j]) * dt
    dd_n, dphi_n = apply(turn, along(ends)), apply(turn, along(w_rel))
    dd_t, dphi_t = apply(turn, ends - along(ends)), apply(turn, w_rel - along(w_rel))
    mean = rotation_vector(phi)
    T = rotation_between(apply(mean, n_prev), n) @ mean
    return n, L, T, dd_n, dd_t, dphi_n, dphi_t


def rotation_vector(phi):
    """Rotation matrices of rotation vectors (..., 3)."""
    angle = np.linalg.norm(phi, axis=-1)
    axis = np.where(angle[..., None] > 0, phi / np.where(angle > 0, angle, 1)[..., None],
                    [1.0, 0, 0])
    return axis_angle(axis, angle)


def rotation_between(a, b):
    """Rotations about a x b taking unit vectors a onto b (axis-angle form)."""
    c = np.cross(a, b)
    s = np.linalg.norm(c, axis=1)
    angle = np.arctan2(s, np.sum(a * b, axis=1))
    axis = np.where(s[:, None] > 0, c / np.where(s > 0, s, 1)[:, None], [1.0, 0, 0])
    return axis_angle(axis, angle)


def maxwell(state, T, n, increments, radius, young, poisson, viscosity, length_init, dt,
            exponential=False, relax_moments=False):
    """One Maxwell update: state = (F_n, F_t, M_n, M_t) (nb, 3) each [N, N m];
    returns the new one. T (nb, 3, 3), n (nb, 3) and ``increments`` =
    (dd_n, dd_t, dphi_n, dphi_t) as :func:`kinematics` returns them; radius,
    young, poisson, viscosity, length_init (nb,); explicit relaxation
    (a = 1 - dt / tau, g = 1) or ``exponential`` (a = exp(-dt / tau),
    g = (1 - a) tau / dt)."""
    F_n, F_t, M_n, M_t = (np.einsum("bij,bj->bi", T, s) for s in state)
    dd_n, dd_t, dphi_n, dphi_t = increments
    along = lambda u: n * np.sum(n * u, axis=1, keepdims=True)
    F_n, M_n = along(F_n), along(M_n)
    F_t, M_t = F_t - along(F_t), M_t - along(M_t)
    A, I = np.pi * radius**2, np.pi * radius**4 / 4
    J = 2 * I
    kn, kt = young, young / (2 * (1 + poisson))

    def factors(tau):
        z = dt / tau
        if not exponential:
            return 1 - z, np.ones_like(z)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.exp(-z), np.where(z > 0, (1 - np.exp(-z)) / z, 1.0)

    (an, gn), (at, gt) = factors(viscosity / kn), factors(viscosity / kt)
    one = (np.ones_like(an), np.ones_like(an))
    (amt, gmt), (amn, gmn) = ((an, gn), (at, gt)) if relax_moments else (one, one)
    c = lambda k: (k / length_init)[:, None]
    return (an[:, None] * F_n + gn[:, None] * c(kn * A) * dd_n,
            at[:, None] * F_t + gt[:, None] * c(kt * A) * dd_t,
            amn[:, None] * M_n - gmn[:, None] * c(kt * J) * dphi_n,
            amt[:, None] * M_t - gmt[:, None] * c(kn * I) * dphi_t)


def _scatter(index, values, n):
    """(n, 3): the rows of ``values`` (m, 3) summed by ``index`` (m,)."""
    return np.stack([np.bincount(index, values[:, d], minlength=n) for d in range(3)], 1)


def bond_loads(x, i, j, state, n_particles):
    """Total force [N] and torque [N m] on each particle, (n_particles, 3)
    each, from the bonds' state (F_n, F_t, M_n, M_t) acting on particle i
    (equal and opposite on j, each end taking half the lever)."""
    F_n, F_t, M_n, M_t = state
    f, m = F_n + F_t, M_n + M_t
    lever = np.cross((x[j] - x[i]) / 2, F_t)
    force = _scatter(i, f, n_particles) - _scatter(j, f, n_particles)
    torque = _scatter(i, m + lever, n_particles) + _scatter(j, lever - m, n_particles)
    return force, torque


def stresses(state, n, radius):
    """(sigma, tau) [Pa] of SPEC.md's breakage criteria, (nb,) each."""
    F_n, F_t, M_n, M_t = state
    A, I = np.pi * radius**2, np.pi * radius**4 / 4
    sigma = np.sum(F_n * n, axis=1) / A + np.linalg.norm(M_t, axis=1) * radius / I
    tau = np.linalg.norm(F_t, axis=1) / A + np.linalg.norm(M_n, axis=1) * radius / (2 * I)
    return sigma, tau


#: the bond state columns, in the order of :func:`maxwell`'s ``state``
STATE = ("force_normal", "force_tangential", "moment_normal", "moment_tangential")


class NumpyStep:
    """A bonded scene advanced with numpy only: the step of
    ``[BondKinematics(), BondForce(Maxwell(relaxation)), BondBreakage(), Leapfrog()]``.

    Each step: :func:`kinematics` of the intact bonds over the step that
    led to the current state (``last_dt``, 0 at the first), the Maxwell
    update (:func:`maxwell`), the strength check (:func:`stresses`: a bond
    at or above a strength is flagged broken at the current time and
    transmits nothing from this step on), the loads (:func:`bond_loads`),
    then the kick-drift leapfrog v += F / m h, w += M / I h with
    h = (last_dt + dt) / 2, x += v dt (fixed velocities kept).

    Parameters
    ----------
    particles, bonds : Particles, Bonds
        Copied at construction; the scene's tables are not touched.
    relaxation : {"explicit", "exponential"}
    relax_moments : bool
    breakage : bool
        Check the strengths (as a pipeline with BondBreakage).

    Examples
    --------
    >>> from viscobond.components import Bonds, Particles
    >>> p = Particles()
    >>> _ = p.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0,
    ...           velocity=[[0, 0, 0], [1e-2, 0, 0]])
    >>> b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    >>> twin = NumpyStep(p, b)
    >>> twin.run(10, 1e-7)
    >>> bool(twin.force_normal[0, 0] > 0)  # stretched: pulls particle 0 towards 1
    True
    """

    def __init__(self, particles, bonds, relaxation="explicit", relax_moments=False,
                 breakage=True):
        if relaxation not in ("explicit", "exponential"):
            raise ValueError(f"NumpyStep: relaxation must be 'explicit' or 'exponential', "
                             f"got {relaxation!r}")
        p, b = particles, bonds
        self.position, self.velocity = p.position.copy(), p.velocity.copy()
        self.angular_velocity = p.angular_velocity.copy()
        self.radius, self.mass, self.inertia = p.radius.copy(), p.mass.copy(), p.inertia.copy()
        self.free_translation, self.free_rotation = ~p.fixed_translation, ~p.fixed_rotation
        self.i, self.j = b.i.copy(), b.j.copy()
        for name in ("radius", "young", "poisson", "viscosity", "length_init", "sigma_max",
                     "tau_max"):
            setattr(self, "bond_" + name, getattr(b, name).copy())
        self.intact, self.broken_time = b.intact.copy(), b.broken_time.copy()
        self.normal = b.normal.copy()
        for name in STATE:
            setattr(self, name, getattr(b, name).copy())
        self.exponential = relaxation == "exponential"
        self.relax_moments, self.breakage = bool(relax_moments), bool(breakage)
        self.time, self.last_dt = 0.0, 0.0

    def step(self, dt):
        """Advance one step of ``dt`` [s]."""
        live = np.flatnonzero(self.intact)
        i, j = self.i[live], self.j[live]
        rb = self.bond_radius[live]
        n, _, T, *increments = kinematics(self.position, self.velocity, self.angular_velocity,
                                          self.radius, i, j, rb, self.normal[live],
                                          self.last_dt)
        state = maxwell(tuple(getattr(self, s)[live] for s in STATE), T, n, increments, rb,
                        self.bond_young[live], self.bond_poisson[live],
                        self.bond_viscosity[live], self.bond_length_init[live], self.last_dt,
                        self.exponential, self.relax_moments)
        self.normal[live] = n
        for name, value in zip(STATE, state):
            getattr(self, name)[live] = value
        keep = np.ones(len(live), dtype=bool)
        if self.breakage:
            sigma, tau = stresses(state, n, rb)
            keep = (sigma < self.bond_sigma_max[live]) & (tau < self.bond_tau_max[live])
            self.intact[live[~keep]] = False
            self.broken_time[live[~keep]] = self.time
        force, torque = bond_loads(self.position, i[keep], j[keep],
                                   tuple(s[keep] for s in state), len(self.mass))
        kick = 0.5 * (self.last_dt + dt)
        ft, fr = self.free_translation, self.free_rotation
        self.velocity[ft] += force[ft] / self.mass[ft, None] * kick
        self.angular_velocity[fr] += torque[fr] / self.inertia[fr, None] * kick
        self.position += self.velocity * dt
        self.time += dt
        self.last_dt = dt

    def run(self, steps, dt):
        """Advance ``steps`` steps of ``dt`` [s]."""
        for _ in range(int(steps)):
            self.step(dt)
