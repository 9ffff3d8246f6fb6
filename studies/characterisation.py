"""Viscoelastic characterisation: the laboratory tests (creep, relaxation,
dynamic mechanical analysis) run on a specimen scene, returned as tidy
Datasets, with the laws' closed forms to compare them with.

Specimens
---------
A :class:`Specimen` is a bonded scene with two ends along an ``axis``: the
``clamped`` particles (held) and the ``driven`` ones (loaded, or moved by
:class:`systems.motion.PrescribedMotion`). :func:`bond` (two spheres, one
bond), :func:`chain` (``n`` bonds in a line) and :func:`block` (a simple
cubic block of ``n`` x ``n`` columns of ``m`` bonds) build them; any scene
with its ends named is one.

Stress and strain
-----------------
The bond law acts on the bond's normal force F_n and its elongation
dd_n = d(L_b), L_b the bond length of SPEC.md (the centre distance less two
constants of the radii), with the spring k_n A / L_init: so in

    sigma = F_n / A        (A = pi R_b^2, the bond's cross-section)
    eps   = (L_b - L_init) / L_init = (|r_c| - d_init) / L_init

every law is, exactly, its one-dimensional law sigma(eps) with moduli E,
E_K and viscosities eta, eta_K (Maxwell: d sigma / dt = E d eps / dt -
sigma E / eta). Referring the strain to the centre distance d_init instead
would scale every modulus by d_init / L_init (3.7 for touching spheres
with R_b = r / 2), and the stress to the spheres' cross-section by
A / (pi r^2): those are the block's continuum moduli, not the law's.

The chain's and the block's response
------------------------------------
A chain of N equal bonds in series along the axis, each carrying the same
force F (no inertia), elongates by the sum N x of the bonds' elongations,
so with eps = displacement / (N L_init) and sigma = F / A its modulus is the
law's, exactly. In the simple cubic block, loaded along a lattice axis with
the end faces moved uniformly and the sides free, the uniform state in
which every column stretches alike solves the equations: the transverse
bonds keep their length (a lattice of nearest-neighbour bonds has no
Poisson effect), so they carry no force, and nothing shears. The block is
then n^2 chains in parallel: with sigma = F / (n^2 A) and eps =
displacement / (m L_init) it too has the law's modulus exactly.
(:attr:`Specimen.area` and :attr:`Specimen.gauge_length` are these.) Its
continuum Young modulus is E* A d / (L_init d^2), d the lattice spacing.

Inertia
-------
These hold while the masses' inertia is negligible (the quasi-static
condition). A single bond between two prescribed spheres has no free mass:
its response is the law's at any frequency. A column of N bonds (complex
stiffness k* = E* A / L_init at the drive frequency w) with its N - 1
free masses m, ends prescribed (u_0 = 0, u_N = U), obeys in the steady
state

    -w^2 m u_i = k* (u_{i+1} - 2 u_i + u_{i-1}),   i = 1 .. N - 1

whose solution (:func:`column_modulus`) gives the end tensions
F_N = k* (u_N - u_{N-1}) and F_0 = k* u_1, and the measured modulus of
the mean end force, E*_col = E* N (u_N - u_{N-1} + u_1) / (2 U): E* to
O((w / w_1*)^4) against E* (1 - O(w^2)) of one end's force
(the mean cancels the first order), w_1* = 2 sqrt(|k*| / m) sin(pi / (2 N))
the lowest mode at that stiffness. The difference of the two end forces is
the masses' inertial force, |sum m a| = w^2 m U (N - 1) / 2 to first
order, so relative to the end force

    inertia ratio = w^2 m N (N - 1) / (2 |k*|)

which :func:`dma` measures (``inertia_ratio``) as the check that the
condition held: keep it below the accuracy wanted. The block's columns
move alike (no transverse force), so the same holds per column.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, at_steps, critical_timestep, default_pipeline, every
from viscobond.systems import Leapfrog, PointLoad, Recorder
from viscobond.systems.motion import EndDamper, PrescribedMotion

#: The material columns of the laws (moduli [Pa] and viscosities [Pa s]).
LAW_COLUMNS = ("young", "viscosity", "kelvin_young", "kelvin_viscosity")
#: Default specimen: 1 mm spheres, bonds of half their radius, a soft binder.
GEOMETRY = {"radius": 1e-3, "radius_ratio": 0.5, "density": 2500.0, "poisson": 0.3}


# -- specimens ------------------------------------------------------------------------------
@dataclass
class Specimen:
    """A bonded scene to test: its tables, its bond law, its ends and the
    factors that turn end forces and displacements into stress and strain.

    Attributes
    ----------
    particles, bonds : the tables (the specimen at rest, unloaded)
    law : the bond law
    clamped, driven : (q,) int64, the particles of the held end and of the
        loaded or moved end (on the +axis side)
    axis : (3,) float64, unit vector from the clamped end to the driven one
    gauge_length : float [m], strain = displacement / gauge_length
    area : float [m2], stress = axial end force / area
    name : str ("bond", "chain", "block")
    material : dict, the bond columns the law reads (moduli, viscosities)
    """

    particles: Particles
    bonds: Bonds
    law: object
    clamped: np.ndarray
    driven: np.ndarray
    axis: np.ndarray
    gauge_length: float
    area: float
    name: str = "specimen"
    material: dict = field(default_factory=dict)

    def attrs(self):
        """The Dataset attrs of a test on it: the law, its options and the material."""
        out = {"specimen": self.name, "law": repr(self.law), "law_class": type(self.law).__name__,
               "gauge_length_m": self.gauge_length, "area_m2": self.area}
        out.update({f"law_{k}": str(v) for k, v in self.law.parameters().items()})
        out.update({k: float(v) for k, v in self.material.items()})
        return out


def _finite_positive(name, value, infinite=False):
    """value as a float, ValueError naming ``name`` unless > 0 (and finite
    unless ``infinite``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (v > 0 and (infinite or math.isfinite(v))):
        kind = "a number > 0 (inf allowed)" if infinite else "a finite number > 0"
        raise ValueError(f"{name}: expected {kind}, got {value!r}")
    return v


def _columns(law, young, viscosity, kelvin_young, kelvin_viscosity):
    """The validated material columns; those the law does not read are inf."""
    reads = set(law.reads)
    given = {"young": young, "viscosity": viscosity, "kelvin_young": kelvin_young,
             "kelvin_viscosity": kelvin_viscosity}
    out = {}
    for name, value in given.items():
        if name == "young" or f"bonds.{name}" in reads:
            out[name] = _finite_positive(name, value, infinite=name != "young")
        else:
            out[name] = math.inf
    return out


def _specimen(name, law, position, pairs, clamped, driven, series, columns, geometry):
    """The specimen of spheres at ``position`` bonded as ``pairs``: clamped
    ends held, ``series`` bonds per column, one column per driven particle."""
    g = {**GEOMETRY, **geometry}
    radius = _finite_positive("radius", g["radius"])
    ratio = _finite_positive("radius_ratio", g["radius_ratio"])
    density = _finite_positive("density", g["density"])
    particles = Particles()
    particles.add(position=position, radius=radius, density=density)
    particles.fixed_translation[clamped] = particles.fixed_rotation[clamped] = True
    bonds = Bonds.from_pairs(particles, pairs, radius_ratio=ratio, young=columns["young"],
                             poisson=g["poisson"])
    for key in LAW_COLUMNS[1:]:
        if math.isfinite(columns[key]) or key == "viscosity":
            setattr(bonds, key, columns[key])
    law.check(bonds)
    area = math.pi * float(bonds.radius[0]) ** 2
    material = {**columns, "poisson": float(g["poisson"]), "radius_m": radius,
                "bond_radius_m": float(bonds.radius[0]), "density_kg_m3": density,
                "length_init_m": float(bonds.length_init[0]), "bond_area_m2": area}
    return Specimen(particles, bonds, law, np.asarray(clamped, np.int64),
                    np.asarray(driven, np.int64), np.array([1.0, 0.0, 0.0]),
                    series * float(bonds.length_init[0]), len(driven) * area, name, material)


def bond(law, young=1e8, viscosity=math.inf, kelvin_young=math.inf, kelvin_viscosity=math.inf,
         **geometry):
    """Two spheres along x, one bond: sphere 0 clamped, sphere 1 driven.

    ``law`` is the bond law; ``young``, ``viscosity``, ``kelvin_young``,
    ``kelvin_viscosity`` [Pa, Pa s] its material (those the law does not
    read are ignored); ``geometry`` overrides :data:`GEOMETRY` (radius [m],
    radius_ratio, density [kg/m3], poisson).

    >>> from viscobond.systems.bond_laws import Maxwell
    >>> s = bond(Maxwell(), young=1e8, viscosity=1e3)
    >>> s.driven.tolist(), float(s.gauge_length / s.bonds.length_init[0])
    ([1], 1.0)
    """
    return chain(1, law, young, viscosity, kelvin_young, kelvin_viscosity, **geometry)


def chain(n, law, young=1e8, viscosity=math.inf, kelvin_young=math.inf,
          kelvin_viscosity=math.inf, **geometry):
    """``n`` bonds in a line along x (n + 1 touching spheres): sphere 0
    clamped, sphere n driven. Material and geometry as for :func:`bond`."""
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"chain: n (bonds) must be an integer >= 1, got {n!r}")
    columns = _columns(law, young, viscosity, kelvin_young, kelvin_viscosity)
    r = geometry.get("radius", GEOMETRY["radius"])
    position = np.c_[np.arange(n + 1) * 2.0 * _finite_positive("radius", r), np.zeros((n + 1, 2))]
    pairs = [(k, k + 1) for k in range(n)]
    return _specimen("bond" if n == 1 else "chain", law, position, pairs, [0], [n], n, columns,
                     geometry)


def block(n, m, law, young=1e8, viscosity=math.inf, kelvin_young=math.inf,
          kelvin_viscosity=math.inf, **geometry):
    """A simple cubic block of touching spheres, ``m`` + 1 layers along x of
    ``n`` x ``n``, nearest neighbours bonded: the layer x = 0 clamped, the
    last layer driven (module docstring: ``n`` ^2 columns of ``m`` bonds).
    Material and geometry as for :func:`bond`."""
    from viscobond.studies.packings import Box, simple_cubic

    for name, value in (("n", n), ("m", m)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"block: {name} must be an integer >= 1, got {value!r}")
    columns = _columns(law, young, viscosity, kelvin_young, kelvin_viscosity)
    r = _finite_positive("radius", geometry.get("radius", GEOMETRY["radius"]))
    position, _ = simple_cubic(r, 2 * r, Box([0.0, 0, 0], [2 * r * (m + 1), 2 * r * n,
                                                             2 * r * n]))
    layer = np.rint((position[:, 0] - position[:, 0].min()) / (2 * r)).astype(int)
    d = np.linalg.norm(position[:, None] - position[None], axis=-1)
    i, j = np.nonzero(np.triu(np.abs(d - 2 * r) < 1e-9 * r, 1))
    return _specimen("block", law, position, list(zip(i.tolist(), j.tolist())),
                     np.flatnonzero(layer == 0), np.flatnonzero(layer == m), m, columns,
                     geometry)


# -- running a test ----------------------------------------------------------------------------
def _fresh(specimen):
    """A copy to run (a test changes the tables it runs on), with its
    positions at the start kept as ``start``, from which strains count."""
    made = specimen() if callable(specimen) else specimen
    if not isinstance(made, Specimen):
        raise ValueError(f"specimen: expected a Specimen (or a callable returning one), got "
                         f"{made!r}")
    fresh = copy.deepcopy(made)
    fresh.start = fresh.particles.position.copy()
    return fresh


def _end_forces(ds, specimen):
    """Axial tension at the driven and the clamped end [N] (time,): the
    bonds' forces on each end's particles along the axis, positive in
    tension."""
    b = specimen.bonds
    total = ds.force_normal.values + ds.force_tangential.values  # on particle i (time, bond, 3)
    along = total @ specimen.axis
    out = []
    for end, sign in ((specimen.driven, -1.0), (specimen.clamped, 1.0)):
        weight = np.isin(b.i, end).astype(float) - np.isin(b.j, end)
        out.append(sign * along @ weight)
    return out


def _strain(ds, specimen):
    """Displacement of the driven end along the axis, relative to the
    clamped end, over the gauge length (time,)."""
    x = ds.position.values @ specimen.axis  # (time, particle)
    x0 = specimen.start @ specimen.axis
    u = (x - x0)[:, specimen.driven].mean(axis=1) - (x - x0)[:, specimen.clamped].mean(axis=1)
    return u / specimen.gauge_length


def _scene(specimen, loads, recorder, motion):
    scene = Scene(specimen.particles, specimen.bonds, seed=0)
    scene.pipeline = default_pipeline(scene, law=specimen.law, breakage=False, loads=loads,
                                      recorders=[recorder])
    if motion is not None:
        assert isinstance(scene.pipeline[-1], Leapfrog)
        scene.pipeline[-1] = motion
    return scene


def _prescribe(specimen):
    """Hold the driven end's particles (their motion is prescribed)."""
    p = specimen.particles
    p.fixed_translation[specimen.driven] = p.fixed_rotation[specimen.driven] = True
    p.velocity[specimen.driven] = p.angular_velocity[specimen.driven] = 0.0


def _dt(scene, specimen, dt, limit):
    """``dt`` as given, else ``limit``, at most half the critical step when
    some particle is free."""
    if dt is not None:
        return _finite_positive("dt", dt)
    if not np.all(specimen.particles.fixed_translation):
        limit = min(limit, 0.5 * float(critical_timestep(scene)))
    return limit


def _steps_samples(duration, dt, samples):
    duration = _finite_positive("duration", duration)
    if not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ValueError(f"samples: expected an integer >= 2, got {samples!r}")
    every_n = max(1, int(math.ceil(duration / dt / (samples - 1))))
    return every_n * (samples - 1), every_n


def _time_dataset(specimen, t, variables, test, dt):
    ds = xr.Dataset({k: ("time", v, attrs) for k, (v, attrs) in variables.items()},
                    coords={"time": ("time", t, {"units": "s", "long_name": "time"})})
    ds.attrs.update(specimen.attrs(), test=test, dt_s=dt)
    return ds


def critical_damping(specimen):
    """2 sqrt(k m) [N s/m]: the dashpot that damps critically the driven
    end's mass m (the driven particles' total) on the specimen's axial
    stiffness k = E area / gauge_length (E the instantaneous modulus,
    ``young``); :func:`creep` shares it among the driven particles."""
    k = specimen.material["young"] * specimen.area / specimen.gauge_length
    return 2.0 * math.sqrt(k * float(np.sum(specimen.particles.mass[specimen.driven])))


def creep(specimen, stress, duration, dt=None, samples=200, damping="critical"):
    """A creep test: the constant ``stress`` [Pa] (tension, the force
    stress * area shared by the driven particles, along the axis, from
    t = 0), the driven end free; the strain recorded ``samples`` times
    over ``duration`` [s].

    Loaded at once, the driven mass m rings on the bonds' springs (w0 =
    sqrt(k / m), barely damped by a Maxwell dashpot when w0 tau >> 1;
    :func:`studies.compare_laws.creep` is that exact solution for one
    bond). ``damping`` (c [N s/m], shared by the driven particles as an
    :class:`systems.motion.EndDamper` each; "critical":
    :func:`critical_damping`; 0: none) takes the ring out: the curve is then the quasi-static P J(t)
    up to the damper's force c v against the creep velocity v and the lag
    c / k it gives the elastic part, a relative error of at most about
    2 c / C for a dashpot C = eta area / gauge_length in the specimen
    (c / C = 2 / (w0 tau) at critical damping: ``damping_bias`` in the
    attrs). With one bond the run is the linear ODE m x'' = P - F - c x'
    that :func:`studies.compare_laws.creep` solves exactly (the damper is
    its ``dashpot``). ``dt`` default: half the critical step. Returns a Dataset
    (time,) with ``strain`` [1] and ``stress`` [Pa] (the load), attrs: the
    specimen's (:meth:`Specimen.attrs`), ``test`` = "creep", ``dt_s``,
    ``damping_N_s_m``, ``damping_bias``.
    """
    stress = float(stress)
    if not (math.isfinite(stress) and stress != 0):
        raise ValueError(f"creep: stress must be a finite non-zero number [Pa], got {stress!r}")
    s = _fresh(specimen)
    if isinstance(damping, str):
        if damping != "critical":
            raise ValueError(f"creep: damping must be 'critical' or a number >= 0 [N s/m], "
                             f"got {damping!r}")
        damping = critical_damping(s)
    elif not (isinstance(damping, (int, float)) and math.isfinite(damping) and damping >= 0):
        raise ValueError(f"creep: damping must be 'critical' or a number >= 0 [N s/m], "
                         f"got {damping!r}")
    force = stress * s.area / len(s.driven) * s.axis
    probe = _scene(s, [], Recorder(every(1), "position"), None)
    dt = _dt(probe, s, dt, math.inf)
    steps, sample = _steps_samples(duration, dt, samples)
    loads = [PointLoad(s.driven.tolist(), force=force)]
    if damping:
        loads.append(EndDamper(s.driven.tolist(), damping / len(s.driven)))
    scene = _scene(s, loads, Recorder(every(sample), "position"), None)
    ds = scene.run(steps=steps + 1, dt=dt, progress=False)
    ds = _time_dataset(s, ds.time.values, {
        "strain": (_strain(ds, s), {"units": "1", "long_name": "axial strain"}),
        "stress": (np.full(ds.time.size, stress), {"units": "Pa", "long_name": "applied stress"}),
    }, "creep", dt)
    dashpot = s.material["viscosity"] * s.area / s.gauge_length
    ds.attrs.update(damping_N_s_m=float(damping), damping_bias=float(damping) / dashpot)
    return ds


def relaxation(specimen, strain, duration, ramp=0.0, dt=None, samples=200):
    """A relaxation test: the driven end moved to ``strain`` (along the axis)
    over ``ramp`` [s] at constant speed (0: over the first step), then held;
    the stress recorded ``samples`` times over ``duration`` [s].

    ``dt`` default: ``duration / (10 (samples - 1))`` and ``ramp / 20``,
    and at most half the critical step where some particle is free.
    Returns a Dataset (time,) with ``stress`` [Pa] (the mean tension of the
    two ends over :attr:`Specimen.area`) and ``strain`` [1]; attrs as
    :func:`creep`'s, ``test`` = "relaxation", ``ramp_s``.
    """
    strain = float(strain)
    if not (math.isfinite(strain) and strain != 0):
        raise ValueError(f"relaxation: strain must be a finite non-zero number, got {strain!r}")
    if not (math.isfinite(float(ramp)) and ramp >= 0):
        raise ValueError(f"relaxation: ramp must be a finite time >= 0 [s], got {ramp!r}")
    s = _fresh(specimen)
    _prescribe(s)
    duration = _finite_positive("duration", duration)
    limit = duration / (10 * max(samples - 1, 1))
    if ramp > 0:
        limit = min(limit, ramp / 20)
    motion = PrescribedMotion(s.driven.tolist(), amplitude=strain * s.gauge_length * s.axis,
                              ramp=float(ramp))
    probe = _scene(s, [], Recorder(every(1), "position"), motion)
    dt = _dt(probe, s, dt, limit)
    steps, sample = _steps_samples(duration, dt, samples)
    scene = _scene(s, [], Recorder(every(sample), "position", "force_normal",
                                   "force_tangential"), motion)
    ds = scene.run(steps=steps + 1, dt=dt, progress=False)
    driven, clamped = _end_forces(ds, s)
    ds = _time_dataset(s, ds.time.values, {
        "stress": (0.5 * (driven + clamped) / s.area, {"units": "Pa", "long_name": "axial stress"}),
        "strain": (_strain(ds, s), {"units": "1", "long_name": "axial strain"}),
    }, "relaxation", dt)
    ds.attrs["ramp_s"] = float(ramp)
    return ds


# -- dynamic mechanical analysis ------------------------------------------------------------
def time_scales(specimen):
    """(fastest, slowest) time scale [s] of the bond material's memory under
    a prescribed strain: Maxwell eta / E (both); Burgers 1 / r2 (and the
    Kelvin arm's eta_K / E_K, if shorter), 1 / r1 with r1 < r2 its
    relaxation rates; a law of a user's with a ``relaxation_modulus``
    (:func:`complex_modulus`): the shortest and longest 1 / rate of its
    Prony series; a law with no relaxing state (Elastic, Kelvin-Voigt):
    (inf, 0)."""
    m = specimen.material
    name = type(specimen.law).__name__
    if hasattr(specimen.law, "relaxation_modulus"):
        rates = _own_model(specimen.law, m).rates
        return (1 / max(rates), 1 / min(rates)) if rates else (math.inf, 0.0)
    if name == "Maxwell" and math.isfinite(m["viscosity"]):
        tau = m["viscosity"] / m["young"]
        return tau, tau
    if name == "Burgers":
        from viscobond.studies.compare_laws import burgers_model

        r1, r2 = burgers_model(m["young"], m["viscosity"], m["kelvin_young"],
                               m["kelvin_viscosity"]).rates
        return min(1 / r2, m["kelvin_viscosity"] / m["kelvin_young"]), 1 / r1
    return math.inf, 0.0


def fit_phasor(t, values, omega):
    """The complex amplitude X of ``values`` ~ Re(X e^{i omega t}) + c, a
    least-squares fit of cos, sin and a constant over the samples t (give
    whole periods, evenly sampled); returns X = a_cos - i a_sin."""
    basis = np.c_[np.cos(omega * t), np.sin(omega * t), np.ones_like(t)]
    (a_cos, a_sin, _), *_ = np.linalg.lstsq(basis, values, rcond=None)
    return complex(a_cos, -a_sin)


def dma(specimen, frequencies, strain=1e-4, periods=4, steps_per_period=256,
        steps_per_tau=16, samples_per_period=64, discard=None, dt=None):
    """Dynamic mechanical analysis: for each frequency f [Hz], the driven end
    moved sinusoidally, eps(t) = ``strain`` sin(2 pi f t), from rest; after
    ``discard`` [s] of transient, the stress and strain over ``periods``
    whole periods fitted with sin and cos (:func:`fit_phasor`); E* =
    sigma_hat / eps_hat.

    ``specimen`` is a :class:`Specimen` or a callable ``specimen(f)``
    returning one for frequency f (to vary the material along the sweep).
    The step: ``dt`` if given (a number, or a callable dt(f)), else a period
    over ``steps_per_period``, at most the material's fastest time scale
    (:func:`time_scales`) over ``steps_per_tau``, at most half the critical
    step where particles are free; then shortened so that a period is a
    whole number of sampling intervals of ``samples_per_period`` each.
    ``discard`` default: one period plus 12 slowest time scales (the
    transient e^{-t / tau} is then below 1e-5 of the signal).

    Returns a Dataset along ``frequency`` [Hz]: ``storage`` E', ``loss``
    E'' [Pa], ``tan_delta``, ``omega`` [rad/s], ``stress_amplitude`` [Pa],
    ``strain_amplitude``, ``inertia_ratio`` (|sum m a| / |end force|, the
    quasi-static check of the module docstring), ``dt`` [s], ``steps``, and
    the material of each frequency's specimen (``young``, ``viscosity``,
    ``kelvin_young``, ``kelvin_viscosity``); attrs: the specimen's and
    law's (:meth:`Specimen.attrs`, of the first frequency's specimen),
    ``test`` = "dma".
    """
    f_values = np.atleast_1d(np.asarray(frequencies, dtype=np.float64))
    if f_values.ndim != 1 or f_values.size == 0 or not np.all(np.isfinite(f_values) &
                                                                 (f_values > 0)):
        raise ValueError(f"dma: frequencies must be finite and > 0 [Hz], got {frequencies!r}")
    strain = float(strain)
    if not (math.isfinite(strain) and strain != 0):
        raise ValueError(f"dma: strain must be a finite non-zero number, got {strain!r}")
    for name, value in (("periods", periods), ("steps_per_period", steps_per_period),
                        ("samples_per_period", samples_per_period)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"dma: {name} must be an integer >= 1, got {value!r}")
    _finite_positive("steps_per_tau", steps_per_tau)
    rows, attrs = [], None
    for f in f_values:
        made = specimen(float(f)) if callable(specimen) else specimen
        s = _fresh(made)
        _prescribe(s)
        attrs = attrs or s.attrs()
        period = 1.0 / f
        fast, slow = time_scales(s)
        motion = PrescribedMotion(s.driven.tolist(), amplitude=strain * s.gauge_length * s.axis,
                                  frequency=float(f))
        probe = _scene(s, [], Recorder(every(1), "position"), motion)
        given = dt(float(f)) if callable(dt) else dt
        step = _dt(probe, s, given, min(period / steps_per_period, fast / steps_per_tau))
        per_sample = int(math.ceil(period / step / samples_per_period))
        per_period = per_sample * samples_per_period
        step = period / per_period
        wait = period + 12 * slow if discard is None else _finite_positive("discard", discard)
        start = int(math.ceil(wait / period)) * per_period
        steps = start + periods * per_period
        record = at_steps(*range(start, steps, per_sample))
        scene = _scene(s, [], Recorder(record, "position", "force_normal", "force_tangential"),
                       motion)
        ds = scene.run(steps=steps, dt=step, progress=False, guard=None)
        t = ds.time.values - ds.time.values[0]
        omega = 2 * math.pi * f
        driven, clamped = _end_forces(ds, s)
        eps = fit_phasor(t, _strain(ds, s), omega)
        end = {k: fit_phasor(t, v / s.area, omega) for k, v in
               (("driven", driven), ("clamped", clamped))}
        sigma = 0.5 * (end["driven"] + end["clamped"])
        modulus = sigma / eps
        rows.append((modulus.real, modulus.imag, omega, abs(sigma), abs(eps),
                     abs(end["clamped"] - end["driven"]) / abs(sigma), step, steps,
                     *(s.material[k] for k in LAW_COLUMNS)))
    (storage, loss, omega, s_amp, e_amp, inertia, steps_dt, steps,
     *material) = map(np.array, zip(*rows))
    dims = "frequency"
    ds = xr.Dataset({
        "storage": (dims, storage, {"units": "Pa", "long_name": "storage modulus E'"}),
        "loss": (dims, loss, {"units": "Pa", "long_name": "loss modulus E''"}),
        "tan_delta": (dims, loss / storage, {"units": "1", "long_name": "loss factor E''/E'"}),
        "omega": (dims, omega, {"units": "rad s-1", "long_name": "angular frequency"}),
        "stress_amplitude": (dims, s_amp, {"units": "Pa"}),
        "strain_amplitude": (dims, e_amp, {"units": "1"}),
        "inertia_ratio": (dims, inertia, {"units": "1", "long_name":
                                          "|sum of m a| / |end force| (quasi-static check)"}),
        "dt": (dims, steps_dt, {"units": "s"}),
        "steps": (dims, steps.astype(np.int64)),
        **{k: (dims, v, {"units": "Pa" if k.endswith("young") else "Pa s"})
           for k, v in zip(LAW_COLUMNS, material)},
    }, coords={"frequency": (dims, f_values, {"units": "Hz"})})
    ds.attrs.update(attrs, test="dma")
    return ds


# -- closed forms ------------------------------------------------------------------------------
def complex_modulus(law, omega, young, viscosity=math.inf, kelvin_young=math.inf,
                    kelvin_viscosity=math.inf):
    """E*(omega) = E' + i E'' [Pa] of the one-dimensional law named ``law``
    ("Maxwell", "KelvinVoigt", "Burgers", "Elastic"; or a law object) at
    angular frequencies ``omega`` [rad/s]::

        Maxwell       E* = E i w tau / (1 + i w tau),  tau = eta / E
                      (E' = E (w tau)^2 / (1 + (w tau)^2), E'' = E w tau / (1 + (w tau)^2))
        Kelvin-Voigt  E* = E + i w eta
        Burgers       E* = 1 / J*,  J* = 1 / E + 1 / (i w eta) + 1 / (E_K + i w eta_K)
        Elastic       E* = E

    A law object of a user's with a ``relaxation_modulus(k, c, k_K, c_K)``
    (the compare-laws study's: G(t) = stiffness + sum_i g_i e^{-r_i t} +
    dashpot delta(t), per elongation) gives, called with the moduli and
    viscosities in place of k, c, k_K, c_K (G is linear in them: the
    factor A / L_init drops out, the rates are unchanged), its Fourier
    transform E* = i w int_0^inf G(t) e^{-i w t} dt::

        E* = stiffness + i w dashpot + sum_i g_i i w / (r_i + i w)

    The guide's Zener (docs/examples/zener.py: stiffness ``relaxed`` E,
    one arm g = E, r = E / eta), the standard linear solid:
    E* = r_x E + E i w tau / (1 + i w tau) with r_x = ``relaxed``, so
    E' = E (r_x + (w tau)^2 / (1 + (w tau)^2)), E'' = E w tau / (1 + (w tau)^2).

    >>> complex(complex_modulus("Maxwell", 1.0, 2.0, 2.0))  # w tau = 1
    (1+1j)
    """
    name = law if isinstance(law, str) else type(law).__name__
    w = np.asarray(omega, dtype=np.float64)
    iw = 1j * w
    if not isinstance(law, str) and hasattr(law, "relaxation_modulus"):
        iw, *columns = np.broadcast_arrays(iw, young, viscosity, kelvin_young, kelvin_viscosity)
        out = np.empty(iw.shape, dtype=np.complex128)
        for index in np.ndindex(iw.shape):
            model = _own_model(law, dict(zip(LAW_COLUMNS, (c[index] for c in columns))))
            x = iw[index]
            out[index] = (model.stiffness + x * model.dashpot
                          + sum(g * x / (r + x) for g, r in zip(model.weights, model.rates)))
        return out
    if name == "Maxwell":
        return young * iw * viscosity / (young + iw * viscosity)
    if name == "KelvinVoigt":
        return young + iw * viscosity
    if name == "Burgers":
        return 1.0 / (1.0 / young + 1.0 / (iw * viscosity)
                      + 1.0 / (kelvin_young + iw * kelvin_viscosity))
    if name == "Elastic":
        return young + 0.0 * iw
    raise ValueError(f"complex_modulus: no closed form for law {name!r}; choose Maxwell, "
                     f"KelvinVoigt, Burgers or Elastic")


def column_modulus(modulus, omega, mass, bonds, area, length):
    """The steady-state modulus of the mean end force of a column of
    ``bonds`` bonds with ``bonds`` - 1 free masses ``mass`` [kg] between
    prescribed ends (module docstring), and the ratio of the masses'
    inertial force to the mean end force; ``modulus`` the bond's E* [Pa]
    at ``omega`` [rad/s], ``area`` A [m2], ``length`` L_init [m]. Returns
    (E*_col, inertia ratio)."""
    k = complex(modulus) * area / length
    n = int(bonds)
    u = np.zeros(n + 1, dtype=complex)
    u[n] = 1.0
    if n > 1:
        a = (np.diag(np.full(n - 1, 2 * k - omega**2 * mass)) - k * np.eye(n - 1, k=1)
             - k * np.eye(n - 1, k=-1))
        rhs = np.zeros(n - 1, dtype=complex)
        rhs[-1] = k
        u[1:n] = np.linalg.solve(a, rhs)
    driven, clamped = k * (u[n] - u[n - 1]), k * u[1]
    mean = 0.5 * (driven + clamped)
    return mean * n * length / area, abs(driven - clamped) / abs(mean)


def maxwell_discrete_modulus(relaxation, omega, dt, young, viscosity):
    """E* of the Maxwell bond's update itself, stepping dt under the strain
    eps_k = Re(eps e^{i w k dt}) sampled at the steps (piecewise linear in
    between), from the steady state of F_{k+1} = a F_k + b (eps_{k+1} -
    eps_k)::

        E*_dt = b (e^{i w dt} - 1) / (e^{i w dt} - a)
        explicit:     a = 1 - z,   b = E                 (z = dt E / eta)
        exponential:  a = e^{-z},  b = E (1 - e^{-z}) / z

    The exponential's differs from E* by the factor 1 - i w dt z / 12 +
    O(dt^3) (second order); the explicit one's by 1 + O(z) (first order)."""
    z = dt * young / viscosity
    if relaxation == "explicit":
        a, b = 1.0 - z, young
    elif relaxation == "exponential":
        a, b = math.exp(-z), young * -math.expm1(-z) / z
    else:
        raise ValueError(f"maxwell_discrete_modulus: relaxation must be 'explicit' or "
                         f"'exponential', got {relaxation!r}")
    e = np.exp(1j * np.asarray(omega, dtype=np.float64) * dt)
    return b * (e - 1.0) / (e - a)


def closed_form(ds, law=None):
    """The closed-form E* of a :func:`dma` Dataset's law at its frequencies,
    from its material variables; ``law`` the law object, for a law of a
    user's (:func:`complex_modulus`), else its class name in the attrs."""
    return complex_modulus(ds.attrs["law_class"] if law is None else law, ds.omega.values,
                           *(ds[k].values for k in LAW_COLUMNS))


def _own_model(law, material):
    """The :class:`studies.compare_laws.Model` of a user's law from the
    material columns (moduli, viscosities) in place of k, c, k_K, c_K."""
    from viscobond.studies.compare_laws import _own_model as own

    return own(law, tuple(material[k] for k in LAW_COLUMNS))
