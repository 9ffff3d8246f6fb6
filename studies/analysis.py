"""Post-analysis of recorded runs: momentum, kinetic and stored energy, dissipation,
bond strain and stresses, broken fraction, fragments, reaction forces.

Every function takes the ``xarray.Dataset`` a :class:`systems.Recorder` returned
(its time-varying state: ``position``, ``velocity``, ``angular_velocity``,
``force_normal``, ...) and the component table that holds the constants
(:class:`components.Particles` for ``mass`` and ``inertia``,
:class:`components.Bonds` for ``radius``, ``young``, ``poisson``, ``viscosity``,
``length_init`` and ``broken_time``). The split is deliberate: material data
never change during a run, so recording them every sample would only bloat
the Dataset and its NetCDF file, while the tables are what the scene was built
from and carry the schema's units. Any object with those attributes (a table,
a ``types.SimpleNamespace`` of arrays, a Dataset of ``(particle,)`` or
``(bond,)`` variables) will do.

The samples must come from a Recorder placed after the forces and before the
integrator (where :func:`engine.default_pipeline` puts it): sample ``k`` then
holds the positions x_k and the bond state of state k (time t_k = k dt) with the
leapfrog half-step velocities v_{k-1/2} that carried the particles from x_{k-1}
to x_k. At step 0 the recorded velocity is the initial one, v(0): the first
kick is a half kick, so the initial velocity is the synchronised one there.

Results are ``xarray.DataArray`` objects on the sample times (coordinates
``time`` and ``step``), so sums of them align on the samples they share.
:func:`table_energies` gives the energies of the tables' current state
instead, for checks inside a run loop. :func:`with_geometry` adds the
constants a picture needs (radii, bond ends) to a Dataset, so that its
NetCDF file renders on its own (:mod:`studies.visual`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

_STATE = ("force_normal", "force_tangential", "moment_normal", "moment_tangential")


def linear_momentum(ds, particles):
    """Total linear momentum sum_p m_p v_p of every sample.

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``velocity`` (time, particle, xyz) [m s-1].
    particles : Particles
        ``mass`` (particle,) [kg].

    Returns
    -------
    xarray.DataArray
        (time, xyz) [kg m s-1], from the half-step velocities v_{k-1/2}.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> ds = xr.Dataset({"velocity": (("time", "particle", "xyz"),
    ...                               [[[1.0, 0, 0], [0, 2.0, 0]]])}, coords={"time": [0.0]})
    >>> linear_momentum(ds, SimpleNamespace(mass=np.array([2.0, 3.0]))).values.tolist()
    [[2.0, 6.0, 0.0]]
    """
    v = _values(ds, "velocity")
    return _along_time(ds, np.einsum("p,tpx->tx", _column(particles, "mass"), v),
                       "kg m s-1", "total linear momentum", ("xyz",))


def angular_momentum(ds, particles, origin=(0.0, 0.0, 0.0)):
    """Total angular momentum about ``origin``, sum_p m_p (x_p - o) x v_p + I_p w_p.

    Pairs the positions x_k of a sample with the half-step velocities
    v_{k-1/2}, w_{k-1/2} recorded with them. That is the pairing leapfrog
    conserves exactly: since x_{k+1} - x_k is parallel to v_{k+1/2},
    L_{k+1} = L_k + h sum_p (x_k x F_k + M_k) with the kick span h, so L
    changes only by the net torque of state k (zero for balanced bond loads).

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``position``, ``velocity`` and ``angular_velocity``
        (time, particle, xyz) [m, m s-1, rad s-1].
    particles : Particles
        ``mass`` [kg] and ``inertia`` [kg m2], (particle,).
    origin : 3-vector [m]

    Returns
    -------
    xarray.DataArray
        (time, xyz) [kg m2 s-1].
    """
    x = _values(ds, "position") - np.asarray(origin, dtype=np.float64)
    v, w = _values(ds, "velocity"), _values(ds, "angular_velocity")
    m, inertia = _column(particles, "mass"), _column(particles, "inertia")
    value = (np.einsum("p,tpx->tx", m, np.cross(x, v))
             + np.einsum("p,tpx->tx", inertia, w))
    return _along_time(ds, value, "kg m2 s-1", "total angular momentum", ("xyz",))


def kinetic_energy(ds, particles, at="synchronised"):
    """Total kinetic energy, translational plus rotational, of the samples.

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``velocity`` and ``angular_velocity`` (time, particle, xyz)
        [m s-1, rad s-1] and the ``step`` coordinate.
    particles : Particles
        ``mass`` [kg] and ``inertia`` [kg m2], (particle,).
    at : {"synchronised", "mean", "half_step"}
        ``"synchronised"``: from v_k = (v_{k-1/2} + v_{k+1/2}) / 2 (velocity
        Verlet's, LAMMPS's convention); ``"mean"``: the mean of the kinetic
        energies at the two half steps around state k. Both are at t_k, like
        the positions and the bond state; they need the sample of step k + 1,
        so only samples followed by the next step are returned (all but the
        last one when the Recorder samples every step). ``"half_step"``: from
        the recorded v_{k-1/2} as they are (YADE's convention, half a step
        behind the positions), every sample.

    Returns
    -------
    xarray.DataArray
        (time,) [J].

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> p = SimpleNamespace(mass=np.array([2.0]), inertia=np.array([0.5]))
    >>> v = [[[1.0, 0, 0]], [[3.0, 0, 0]], [[5.0, 0, 0]]]
    >>> ds = xr.Dataset({"velocity": (("time", "particle", "xyz"), v),
    ...                  "angular_velocity": (("time", "particle", "xyz"), np.zeros((3, 1, 3)))},
    ...                 coords={"time": [0.0, 1.0, 2.0], "step": ("time", [3, 4, 5])})
    >>> kinetic_energy(ds, p).values.tolist()   # v_4 = (3 + 5) / 2, v_3 = (1 + 3) / 2
    [4.0, 16.0]
    >>> kinetic_energy(ds, p, at="mean").values.tolist()
    [5.0, 17.0]
    """
    v, w = _values(ds, "velocity"), _values(ds, "angular_velocity")
    energy = lambda v, w: _kinetic(particles, v, w)
    if at == "half_step":
        return _along_time(ds, energy(v, w), "J", "kinetic energy at the half step before")
    if at not in ("synchronised", "mean"):
        raise ValueError(f"kinetic_energy: at must be 'synchronised', 'mean' or 'half_step', "
                         f"got {at!r}")
    steps = np.asarray(ds.step.values)
    k = np.flatnonzero(np.diff(steps) == 1)
    if k.size == 0:
        raise ValueError("kinetic_energy: at='synchronised' or 'mean' needs samples of "
                         "consecutive steps (record every step, e.g. with every(1))")
    # at step 0 the recorded velocity is v(0) itself (the first kick is a half kick)
    start = (steps[k] == 0)[:, None, None]
    if at == "synchronised":
        value = energy(np.where(start, v[k], 0.5 * (v[k] + v[k + 1])),
                       np.where(start, w[k], 0.5 * (w[k] + w[k + 1])))
    else:
        value = np.where(start[:, 0, 0], energy(v[k], w[k]),
                         0.5 * (energy(v[k], w[k]) + energy(v[k + 1], w[k + 1])))
    return _along_time(ds.isel(time=k), value, "J", f"kinetic energy ({at})")


def bond_stiffness(bonds):
    """The four springs of every bond (REFERENCE.md notation).

    With A = pi R_b^2, I = pi R_b^4 / 4, J = 2 I and G = E / (2 (1 + nu)):
    ``k_a`` = E A / L_init and ``k_s`` = G A / L_init [N m-1] (axial, shear),
    ``k_b`` = E I / L_init and ``k_tor`` = G J / L_init [N m rad-1] (bending,
    torsion).

    Parameters
    ----------
    bonds : Bonds
        ``radius`` [m], ``young`` [Pa], ``poisson`` [1], ``length_init`` [m],
        (bond,).

    Returns
    -------
    dict of str to ndarray
        ``k_a``, ``k_s``, ``k_b``, ``k_tor``, each (bond,).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(radius=np.array([1.0]), young=np.array([4.0 / np.pi]),
    ...                     poisson=np.array([0.0]), length_init=np.array([2.0]))
    >>> {k: float(v[0]) for k, v in bond_stiffness(b).items()}
    {'k_a': 2.0, 'k_s': 1.0, 'k_b': 0.5, 'k_tor': 0.5}
    """
    rb, young = _column(bonds, "radius"), _column(bonds, "young")
    shear = young / (2.0 * (1.0 + _column(bonds, "poisson")))
    length = _column(bonds, "length_init")
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4.0
    return {"k_a": young * area / length, "k_s": shear * area / length,
            "k_b": young * bend / length, "k_tor": shear * 2.0 * bend / length}


def stored_energy(ds, bonds):
    """Elastic energy stored in the intact bonds:
    sum_b |F_n|^2 / (2 k_a) + |F_t|^2 / (2 k_s) + |M_t|^2 / (2 k_b) + |M_n|^2 / (2 k_tor).

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``force_normal``, ``force_tangential`` (time, bond, xyz) [N],
        ``moment_normal``, ``moment_tangential`` (time, bond, xyz) [N m], and
        ``intact`` (time, bond) if recorded (see :func:`intact`).
    bonds : Bonds
        The columns of :func:`bond_stiffness` and ``broken_time`` [s].

    Returns
    -------
    xarray.DataArray
        (time,) [J].
    """
    stored = _stored(bonds, *(_values(ds, name) for name in _STATE), intact(ds, bonds))
    return _along_time(ds, stored, "J", "elastic energy stored in the bonds")


def table_energies(particles, bonds=None):
    """Kinetic and stored energy [J] of the tables' current state, without a
    Recorder: what :func:`kinetic_energy` (``at="half_step"``) and
    :func:`stored_energy` give for a sample of the velocities and bond
    states the tables hold (a bond is intact while its ``broken_time`` is
    unset).

    Parameters
    ----------
    particles : Particles
        ``mass`` [kg], ``inertia`` [kg m2], ``velocity`` [m s-1],
        ``angular_velocity`` [rad s-1].
    bonds : Bonds, optional
        The state vectors [N, N m], the columns of :func:`bond_stiffness`
        and ``broken_time`` [s]; None: no stored energy.

    Returns
    -------
    (float, float)
        Kinetic, stored.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> p = SimpleNamespace(mass=np.array([2.0]), inertia=np.array([0.5]),
    ...                     velocity=np.array([[3.0, 0, 0]]),
    ...                     angular_velocity=np.array([[0, 0, 2.0]]))
    >>> table_energies(p)
    (10.0, 0.0)
    """
    kinetic = _kinetic(particles, np.asarray(particles.velocity, dtype=np.float64),
                       np.asarray(particles.angular_velocity, dtype=np.float64))
    if bonds is None:
        return float(kinetic), 0.0
    state = (np.asarray(getattr(bonds, name), dtype=np.float64)[None] for name in _STATE)
    carrying = np.isnan(_column(bonds, "broken_time"))[None]
    return float(kinetic), float(_stored(bonds, *state, carrying)[0])


def dissipated_power(ds, bonds, relax_moments=False):
    """Power dissipated by the dashpots of the intact bonds.

    A Maxwell branch F' = k u' - F / tau dissipates F^2 / c with the dashpot
    constant c = k tau. Normal: c = (E A / L_init)(eta / E) = eta A / L_init;
    shear: c = (G A / L_init)(eta / G) = eta A / L_init as well, so per bond
    (|F_n|^2 + |F_t|^2) L_init / (eta A). With ``relax_moments`` (M_t relaxing
    with tau_n, M_n with tau_t) add |M_t|^2 L_init / (eta I) and
    |M_n|^2 L_init / (eta J). Elastic bonds (eta = inf) dissipate nothing.

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``force_normal``, ``force_tangential`` (time, bond, xyz) [N]
        (and ``moment_normal``, ``moment_tangential`` [N m] with
        ``relax_moments``), ``intact`` (time, bond) if recorded.
    bonds : Bonds
        ``radius`` [m], ``viscosity`` [Pa s], ``length_init`` [m] (bond,),
        ``broken_time`` [s].
    relax_moments : bool
        The ``relax_moments`` option of the :class:`~systems.bond_laws.Maxwell`
        law that ran.

    Returns
    -------
    xarray.DataArray
        (time,) [W].
    """
    rb, eta = _column(bonds, "radius"), _column(bonds, "viscosity")
    length = _column(bonds, "length_init")
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4.0
    per_bond = ((_square(_values(ds, "force_normal")) + _square(_values(ds, "force_tangential")))
                * length / (eta * area))
    if relax_moments:
        per_bond = per_bond + (_square(_values(ds, "moment_tangential")) * length / (eta * bend)
                               + _square(_values(ds, "moment_normal")) * length
                               / (eta * 2.0 * bend))
    return _along_time(ds, np.sum(per_bond * intact(ds, bonds), axis=1), "W",
                       "power dissipated in the bonds")


def dissipated_energy(ds, bonds, relax_moments=False):
    """Energy dissipated since the first sample: the trapezoidal integral over
    the sample times of :func:`dissipated_power` (second order in the sample
    interval; record every step for the integrator's accuracy).

    Parameters and the data needed as for :func:`dissipated_power`.

    Returns
    -------
    xarray.DataArray
        (time,) [J], 0 at the first sample.
    """
    power = dissipated_power(ds, bonds, relax_moments).values
    t = np.asarray(ds.time.values, dtype=np.float64)
    value = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    return _along_time(ds, value, "J", "energy dissipated in the bonds since the first sample")


def energies(ds, particles, bonds, kinetic="synchronised", relax_moments=False):
    """Kinetic, stored and dissipated energy and their sum, on the samples
    they share (see :func:`kinetic_energy` for ``kinetic``).

    Returns
    -------
    xarray.Dataset
        ``kinetic``, ``stored``, ``dissipated`` and ``total`` (time,) [J].
    """
    kin, stored, lost = xr.align(kinetic_energy(ds, particles, kinetic),
                                 stored_energy(ds, bonds),
                                 dissipated_energy(ds, bonds, relax_moments), join="inner")
    parts = xr.Dataset({"kinetic": kin, "stored": stored, "dissipated": lost})
    parts["total"] = parts.kinetic + parts.stored + parts.dissipated
    parts.total.attrs = {"units": "J", "long_name": "kinetic + stored + dissipated energy"}
    return parts


def bond_strain(ds, bonds):
    """Axial strain of every bond, (|x_j - x_i| - d_init) / L_init.

    The bond length L_b is the centre distance less two constants of the
    radii (SPEC.md), so this is (L_b - L_init) / L_init, positive in tension.
    It is the strain of the pair's centre distance and stays defined after a
    bond breaks (then it measures how far the two ends have separated).

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``position`` (time, particle, xyz) [m].
    bonds : Bonds
        ``i``, ``j`` (bond,) and ``distance_init``, ``length_init`` (bond,) [m].

    Returns
    -------
    xarray.DataArray
        (time, bond) [1].

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(i=[0], j=[1], distance_init=[2.0], length_init=[1.0])
    >>> ds = xr.Dataset({"position": (("time", "particle", "xyz"),
    ...                               [[[0, 0, 0], [2.0, 0, 0]], [[0, 0, 0], [0, 2.5, 0]]])},
    ...                 coords={"time": [0.0, 1.0]})
    >>> bond_strain(ds, b).values.tolist()
    [[0.0], [0.5]]
    """
    distance = np.linalg.norm(_axis(ds, bonds), axis=-1)
    value = (distance - _column(bonds, "distance_init")) / _column(bonds, "length_init")
    return _along_time(ds, value, "1", "bond axial strain", ("bond",))


def bond_stress(ds, bonds):
    """Stresses in every bond (SPEC.md, "Breakage"), zero in broken bonds.

    With A = pi R_b^2, I = pi R_b^4 / 4, J = 2 I and n = (x_j - x_i) / |x_j - x_i|:
    ``normal`` = F_n . n / A (tension positive), ``bending`` = |M_t| R_b / I,
    ``sigma`` = normal + bending (what BondBreakage compares with sigma_max),
    ``shear`` = |F_t| / A, ``torsion`` = |M_n| R_b / J and ``tau`` = shear +
    torsion (compared with tau_max).

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``position`` (time, particle, xyz) [m], ``force_normal``,
        ``force_tangential`` (time, bond, xyz) [N], ``moment_normal``,
        ``moment_tangential`` (time, bond, xyz) [N m]; ``intact`` or
        ``broken_time`` if recorded (see :func:`intact`).
    bonds : Bonds
        ``i``, ``j`` and ``radius`` [m] (bond,), ``broken_time`` [s] where
        the Dataset has neither ``intact`` nor ``broken_time``.

    Returns
    -------
    xarray.Dataset
        ``normal``, ``bending``, ``sigma``, ``shear``, ``torsion``, ``tau``,
        each (time, bond) [Pa].

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(i=[0], j=[1], radius=[1.0], broken_time=[np.nan])
    >>> zero = np.zeros((1, 1, 3))
    >>> ds = xr.Dataset({"position": (("time", "particle", "xyz"), [[[0, 0, 0], [0, 0, 3.0]]]),
    ...                  "force_normal": (("time", "bond", "xyz"), [[[0, 0, -np.pi]]]),
    ...                  "force_tangential": (("time", "bond", "xyz"), zero),
    ...                  "moment_normal": (("time", "bond", "xyz"), zero),
    ...                  "moment_tangential": (("time", "bond", "xyz"), [[[np.pi, 0, 0]]])},
    ...                 coords={"time": [0.0]})
    >>> s = bond_stress(ds, b)
    >>> [round(float(s[k][0, 0]), 12) for k in ("normal", "bending", "sigma")]
    [-1.0, 4.0, 3.0]
    """
    axis = _axis(ds, bonds)
    n = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    rb = _column(bonds, "radius")
    area, bend = np.pi * rb**2, np.pi * rb**4 / 4.0
    carrying = intact(ds, bonds)
    parts = {
        "normal": (np.einsum("tbx,tbx->tb", _values(ds, "force_normal"), n) / area,
                   "normal stress F_n . n / A (tension positive)"),
        "bending": (np.sqrt(_square(_values(ds, "moment_tangential"))) * rb / bend,
                    "bending stress |M_t| R_b / I"),
        "shear": (np.sqrt(_square(_values(ds, "force_tangential"))) / area,
                  "shear stress |F_t| / A"),
        "torsion": (np.sqrt(_square(_values(ds, "moment_normal"))) * rb / (2.0 * bend),
                    "torsional stress |M_n| R_b / J"),
    }
    out = xr.Dataset({name: _along_time(ds, np.where(carrying, value, 0.0), "Pa", long_name,
                                        ("bond",))
                      for name, (value, long_name) in parts.items()})
    out["sigma"] = out.normal + out.bending
    out.sigma.attrs = {"units": "Pa", "long_name": "normal + bending stress (against sigma_max)"}
    out["tau"] = out.shear + out.torsion
    out.tau.attrs = {"units": "Pa", "long_name": "shear + torsional stress (against tau_max)"}
    return out


def broken_fraction(ds, bonds=None):
    """Fraction of the bonds broken at each sample (see :func:`intact` for
    what it reads).

    Returns
    -------
    xarray.DataArray
        (time,) [1].

    Examples
    --------
    >>> ds = xr.Dataset({"broken_time": ("bond", [np.nan, 1.0, 2.0, np.nan])},
    ...                 coords={"time": [0.0, 1.0, 2.0]})
    >>> broken_fraction(ds).values.tolist()
    [0.0, 0.25, 0.5]
    """
    carrying = intact(ds, bonds)
    return _along_time(ds, 1.0 - carrying.mean(axis=1), "1", "fraction of bonds broken")


def fragment_labels(ds, bonds, n_particles=None):
    """Fragments: the connected components of the particles over the intact
    bonds, at every sample.

    Parameters
    ----------
    ds : xarray.Dataset
        ``intact`` (time, bond) or ``broken_time`` (bond,), or neither when
        ``bonds`` has ``broken_time`` (see :func:`intact`); its ``particle``
        dimension gives the particle count unless ``n_particles`` does.
    bonds : Bonds
        ``i``, ``j`` (bond,).
    n_particles : int, optional

    Returns
    -------
    xarray.DataArray
        (time, particle) int: fragment 0 is the largest, then by decreasing
        size (ties by lowest particle index); a particle with no intact bond
        is a fragment of its own.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(i=[0, 1, 3], j=[1, 2, 4], broken_time=[np.nan, 1.0, np.nan])
    >>> ds = xr.Dataset(coords={"time": [0.0, 1.0]})
    >>> fragment_labels(ds, b, n_particles=5).values.tolist()
    [[0, 0, 0, 1, 1], [0, 0, 2, 1, 1]]
    """
    if n_particles is None:
        if "particle" not in ds.sizes:
            raise ValueError("fragment_labels: the Dataset has no particle dimension; "
                             "pass n_particles")
        n_particles = ds.sizes["particle"]
    i, j = _index(bonds, "i"), _index(bonds, "j")
    carrying = intact(ds, bonds)
    labels = np.stack([_components(n_particles, i[c], j[c]) for c in carrying])
    return _along_time(ds, labels, "1", "fragment index (0 the largest)", ("particle",))


def fragment_sizes(ds, bonds, n_particles=None):
    """Particle count of every fragment (see :func:`fragment_labels`), largest
    first, at every sample.

    Returns
    -------
    xarray.DataArray
        (time, fragment) int, zero past the last fragment of a sample.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(i=[0, 1, 3], j=[1, 2, 4], broken_time=[np.nan, 1.0, np.nan])
    >>> ds = xr.Dataset(coords={"time": [0.0, 1.0]})
    >>> fragment_sizes(ds, b, n_particles=5).values.tolist()
    [[3, 2, 0], [2, 2, 1]]
    """
    labels = fragment_labels(ds, bonds, n_particles).values
    counts = [np.bincount(row) for row in labels]
    sizes = np.zeros((len(counts), max(len(c) for c in counts)), dtype=np.int64)
    for row, c in zip(sizes, counts):
        row[:len(c)] = c
    return _along_time(ds, sizes, "1", "particles in the fragment", ("fragment",))


def reaction_force(ds, bonds, particles):
    """Force the supports exert on a set of particles (the clamped ones, say)
    to hold them against their bonds: minus the sum of the intact bonds'
    forces on them. Bonds inside the set cancel. Contact forces are not
    recorded per particle and are not included (wall forces are recorded as
    ``wall_force``).

    Parameters
    ----------
    ds : xarray.Dataset
        Recorded ``force_normal``, ``force_tangential`` (time, bond, xyz) [N],
        the forces on particle i (particle j gets the opposite).
    bonds : Bonds
        ``i``, ``j`` (bond,) and what :func:`intact` needs.
    particles : array_like of int or bool
        The particle indices, or a (particle,) mask such as
        ``Particles.fixed_translation``.

    Returns
    -------
    xarray.DataArray
        (time, xyz) [N].

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> b = SimpleNamespace(i=[0, 1], j=[1, 2], broken_time=[np.nan, np.nan])
    >>> f = [[[1.0, 0, 0], [0, 2.0, 0]]]
    >>> ds = xr.Dataset({"force_normal": (("time", "bond", "xyz"), f),
    ...                  "force_tangential": (("time", "bond", "xyz"), np.zeros((1, 2, 3)))},
    ...                 coords={"time": [0.0]})
    >>> reaction_force(ds, b, [0]).values.tolist()   # bond 0 pulls particle 0 by +x
    [[-1.0, -0.0, -0.0]]
    """
    i, j = _index(bonds, "i"), _index(bonds, "j")
    chosen = np.asarray(particles)
    if chosen.dtype == np.bool_:
        chosen = np.flatnonzero(chosen)
    on_i = np.isin(i, chosen).astype(np.float64) - np.isin(j, chosen).astype(np.float64)
    force = _values(ds, "force_normal") + _values(ds, "force_tangential")
    weight = on_i[None, :] * intact(ds, bonds)
    return _along_time(ds, -np.einsum("tb,tbx->tx", weight, force), "N",
                       "reaction force of the supports", ("xyz",))


def with_geometry(ds, particles, bonds=None, walls=None):
    """``ds`` with the scene's constants added as untimed variables:
    ``radius`` (particle,) [m], and with ``bonds`` ``i``, ``j``,
    ``bond_radius``, ``distance_init`` and ``length_init`` (bond,) [m], so
    that the Dataset (and a NetCDF file written from it) can be rendered and
    exported on its own.

    With ``walls`` (the scene's :class:`components.Walls`) it adds
    ``wall_normal`` (wall, xyz) and, unless the run recorded the wall
    positions (``Recorder(..., "walls.point")``: ``wall_point`` (time, wall,
    xyz), what :mod:`studies.visual` draws the walls at, sample by sample),
    ``wall_point`` (wall, xyz). The table holds the walls where they are
    now, so walls that move (any ``velocity``) need their points recorded:
    ValueError otherwise. Recorded ``wall_normal`` values are kept.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> ds = xr.Dataset(coords={"time": [0.0]})
    >>> p = SimpleNamespace(radius=np.array([1.0, 2.0]))
    >>> b = SimpleNamespace(i=np.array([0]), j=np.array([1]), radius=np.array([0.5]))
    >>> sorted(with_geometry(ds, p, b).data_vars)
    ['bond_radius', 'i', 'j', 'radius']
    >>> w = SimpleNamespace(point=np.zeros((1, 3)), normal=np.array([[0.0, 0, 1]]),
    ...                     velocity=np.zeros((1, 3)))
    >>> sorted(with_geometry(ds, p, walls=w).data_vars)
    ['radius', 'wall_normal', 'wall_point']
    """
    out = ds.copy()
    out["radius"] = ("particle", np.asarray(particles.radius, dtype=np.float64),
                     {"units": "m", "long_name": "sphere radius"})
    if bonds is not None:
        out["i"] = ("bond", np.asarray(bonds.i, dtype=np.int64), {"long_name": "first particle"})
        out["j"] = ("bond", np.asarray(bonds.j, dtype=np.int64),
                    {"long_name": "second particle"})
        out["bond_radius"] = ("bond", np.asarray(bonds.radius, dtype=np.float64),
                              {"units": "m", "long_name": "bond radius"})
        for name, doc in (("distance_init", "centre distance at creation"),
                          ("length_init", "bond length at creation")):
            if hasattr(bonds, name):
                out[name] = ("bond", np.asarray(getattr(bonds, name), dtype=np.float64),
                             {"units": "m", "long_name": doc})
    if walls is not None:
        normal = np.asarray(walls.normal, dtype=np.float64).reshape(-1, 3)
        if "wall_normal" not in out:
            out["wall_normal"] = (("wall", "xyz"), normal,
                                  {"units": "1", "long_name": "unit normal towards the particles"})
        if "wall_point" not in out:
            if np.any(np.asarray(walls.velocity)):
                raise ValueError("with_geometry: the walls move (a non-zero velocity) and the "
                                 "run did not record where: add 'walls.point' to the "
                                 "Recorder's columns (Recorder(..., 'walls.point'))")
            out["wall_point"] = (("wall", "xyz"),
                                 np.asarray(walls.point, dtype=np.float64).reshape(-1, 3),
                                 {"units": "m", "long_name": "a point of the wall's plane"})
    return out


def _components(n, i, j):
    """Connected-component labels of n nodes over the edges (i, j): minimum
    label propagation with pointer jumping, then renumbered by decreasing
    component size."""
    labels = np.arange(n)
    while True:
        low = np.minimum(labels[i], labels[j])
        new = labels.copy()
        np.minimum.at(new, i, low)
        np.minimum.at(new, j, low)
        new = new[new]
        if np.array_equal(new, labels):
            break
        labels = new
    roots, inverse, counts = np.unique(labels, return_inverse=True, return_counts=True)
    order = np.lexsort((roots, -counts))
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[inverse.reshape(-1)]


def _axis(ds, bonds):
    """x_j - x_i of every bond, (time, bond, xyz) [m]."""
    x = _values(ds, "position")
    return x[:, _index(bonds, "j")] - x[:, _index(bonds, "i")]


def intact(ds, bonds=None):
    """Whether each bond transmitted load at each sample, (time, bond) bool:
    the recorded ``intact`` if there is one, else from ``broken_time``, the
    recorded one or else the table's (a bond is broken from the state it broke
    on: the Recorder runs after BondBreakage in the default pipeline)."""
    if "intact" in ds:
        return np.asarray(ds.intact.values, dtype=bool)
    if "broken_time" in ds:
        bonds = ds
    elif bonds is None or not hasattr(bonds, "broken_time"):
        raise KeyError("studies.analysis: record 'intact' or 'broken_time', or pass the "
                       "Bonds table")
    broken = _column(bonds, "broken_time")
    t = np.asarray(ds.time.values, dtype=np.float64)
    return ~(t[:, None] >= broken[None, :])


def _column(table, name):
    try:
        return np.asarray(getattr(table, name), dtype=np.float64)
    except AttributeError:
        raise AttributeError(f"studies.analysis: the table has no column {name!r}") from None


def _index(table, name):
    try:
        return np.asarray(getattr(table, name), dtype=np.int64)
    except AttributeError:
        raise AttributeError(f"studies.analysis: the table has no column {name!r}") from None


def _values(ds, name):
    if name not in ds:
        raise KeyError(f"studies.analysis: the Dataset has no {name!r}; record it "
                       f"(Recorder(..., {name!r}, ...))")
    return np.asarray(ds[name].values, dtype=np.float64)


def _kinetic(particles, v, w):
    """sum_p (m_p |v_p|^2 + I_p |w_p|^2) / 2 over the particle axis of
    (..., particle, xyz) velocities [J]."""
    m, inertia = _column(particles, "mass"), _column(particles, "inertia")
    return 0.5 * (np.einsum("p,...px,...px->...", m, v, v)
                  + np.einsum("p,...px,...px->...", inertia, w, w))


def _stored(bonds, fn, ft, mn, mt, carrying):
    """The stored energy of :func:`stored_energy` from (time, bond, xyz)
    forces and moments and the (time, bond) intact mask [J], (time,)."""
    k = bond_stiffness(bonds)
    per_bond = (_square(fn) / (2 * k["k_a"]) + _square(ft) / (2 * k["k_s"])
                + _square(mt) / (2 * k["k_b"]) + _square(mn) / (2 * k["k_tor"]))
    return np.sum(per_bond * carrying, axis=1)


def _square(vectors):
    return np.einsum("...x,...x->...", vectors, vectors)


def _along_time(ds, value, units, long_name, dims=()):
    coords = {"time": ds.time.values}
    if "step" in ds.coords:
        coords["step"] = ("time", ds.step.values)
    return xr.DataArray(value, dims=("time", *dims), coords=coords,
                        attrs={"units": units, "long_name": long_name})
