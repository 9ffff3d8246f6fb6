"""Property-based tests (hypothesis): a valid scene with one value corrupted
is always refused, with the documented error and the parameter named.

A valid scene (4-7 spheres of random radii on a jittered line, a bond
between neighbours and a few more, random material per bond) has one value
corrupted: negative, zero, nan, inf where not allowed, an index out of range
or of a bond to itself or bonded twice, a wrong shape, a wrong dtype, a
relaxation time that underflows. The corruption enters at one of four
stages: in the arguments of ``Particles.add`` / ``Bonds.add_pairs``, through
``table.column = values`` (what involves other columns or tables, a bond
radius above its particle's, a relaxation time, then at the pipeline check),
in place in the table (``bonds.young[2] = nan``: only the pipeline check
before the run can see it), or by replacing the particles under the bonds.
Misspelt options (keywords or values) of the laws, systems and
``Scene.run`` make a fifth kind.

Every case raises TableError (table data) or TypeError / ValueError
(options), never anything else (no IndexError, no numba crash); the message
names the parameter, and for a value its row and the value; and nothing
changed: no row half-added, no column half-set, no step taken, no nan in
the state.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from viscobond.components import Bonds, Particles
from conftest import assert_unchanged, snapshot
from viscobond.engine import Scene, TableError, default_pipeline
from viscobond.systems import BondBreakage, LocalDamping, NeighbourSearch
from viscobond.systems.bond_laws import Burgers, Maxwell

SETTINGS = settings(max_examples=50, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

#: corruptions of a value: (name, value or function of the valid value)
BAD = {
    "negative": lambda v: -abs(v) if np.ndim(v) == 0 else -np.abs(v),
    "zero": lambda v: 0.0 * v,
    "nan": lambda v: np.nan + 0 * v,
    "inf": lambda v: np.inf + 0 * v,
    "minus_inf": lambda v: -np.inf + 0 * v,
}
#: what each column allows (the others of BAD are refused)
ALLOWED = {
    "position": {"negative", "zero"}, "velocity": {"negative", "zero"},
    "angular_velocity": {"negative", "zero"}, "radius": set(), "density": set(),
    "young": set(), "viscosity": {"inf"}, "sigma_max": {"inf"}, "tau_max": {"inf"},
    "radius_ratio": set(),
}
PARTICLE_COLUMNS = ("position", "velocity", "angular_velocity", "radius", "density")
BOND_COLUMNS = ("young", "viscosity", "sigma_max", "tau_max", "radius_ratio", "poisson")
POISSON_BAD = {"minus_one": -1.0, "half": 0.5, "two": 2.0, "nan": np.nan, "inf": np.inf}


def inputs(seed):
    """The arguments of a valid scene: (particle columns, bond pairs and columns)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 8))
    r = 10.0 ** rng.uniform(-5, -1) * rng.uniform(0.8, 1.0, n)
    x = np.zeros((n, 3))
    x[1:, 0] = np.cumsum(r[1:] + r[:-1])
    x += rng.normal(0, 1e-3, (n, 3)) * r[:, None]
    particles = dict(position=x, radius=r, density=10.0 ** rng.uniform(2, 4, n),
                     velocity=rng.normal(0, 1, (n, 3)), angular_velocity=rng.normal(0, 1, (n, 3)))
    pairs = [(k, k + 1) for k in range(n - 1)] + [(0, n - 1)] * bool(rng.integers(2))
    nb = len(pairs)
    young = 10.0 ** rng.uniform(3, 12, nb)
    bonds = dict(radius_ratio=rng.uniform(0.1, 1.0, nb), young=young,
                 poisson=rng.uniform(-0.9, 0.49, nb),
                 viscosity=young * 10.0 ** rng.uniform(-6, 3, nb),
                 sigma_max=10.0 ** rng.uniform(3, 9, nb), tau_max=10.0 ** rng.uniform(3, 9, nb))
    return particles, np.array(pairs), bonds


def scene_of(particles, pairs, bonds):
    p = Particles()
    p.add(**particles)
    b = Bonds()
    b.add_pairs(p, pairs, length="centre", **bonds)
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"))
    return scene


def refused_when_added(particles, pairs, bonds, table, column, bad):
    """The TableError of building the scene's ``table`` with ``column = bad``;
    nothing is added."""
    p = Particles()
    if table == "particles":
        with pytest.raises(TableError) as err:
            p.add(**{**particles, column: bad})
        assert len(p) == 0
        return err
    p.add(**particles)
    b = Bonds()
    with pytest.raises(TableError) as err:
        b.add_pairs(p, pairs, length="centre", **{**bonds, column: bad})
    assert len(b) == 0
    return err


def named(err, *words):
    message = str(err.value)
    for w in words:
        assert w in message, (w, message)


def value_text(v):
    """How a refused value shows in a message."""
    return repr(float(v))


def corrupt(values, row, kind, rng):
    """``values`` with the entry of row ``row`` corrupted by ``kind`` (the
    whole row of a vector column gets it in one random component)."""
    a = np.array(values, dtype=float)
    if a.ndim == 1:
        bad = BAD[kind](a[row]) if kind in BAD else POISSON_BAD[kind]
        a[row] = bad
        return a, bad
    k = int(rng.integers(3))
    bad = BAD[kind](a[row, k])
    a[row, k] = bad
    return a, bad


value_cases = (
    [("particles", c, kind) for c in PARTICLE_COLUMNS for kind in BAD
     if kind not in ALLOWED[c]]
    + [("bonds", c, kind) for c in BOND_COLUMNS if c != "poisson" for kind in BAD
       if kind not in ALLOWED[c]]
    + [("bonds", "poisson", kind) for kind in POISSON_BAD]
    + [("bonds", "viscosity", "underflow"), ("bonds", "radius_ratio", "above_one")]
)


def bad_value(column, kind, values, row, rng):
    """(the corrupted column, the bad value)."""
    if kind in ("underflow", "above_one"):
        a = np.array(values, dtype=float)
        # eta / E below the smallest normal float; a bond thicker than its spheres
        a[row] = 5e-324 if kind == "underflow" else 1.5
        return a, a[row]
    return corrupt(values, row, kind, rng)


def names_row(err, row):
    message = str(err.value)
    assert f"row {row} " in message or f"bond {row} " in message, (row, message)


# -- values ------------------------------------------------------------------------
# 48 corruptions: 100 examples (a few seconds) draw nearly all of them
@settings(SETTINGS, max_examples=100)
@given(case=st.sampled_from(value_cases), seed=st.integers(0, 2**32 - 1),
       pick=st.integers(0, 2**16))
def test_a_corrupted_value_is_refused_with_its_name_row_and_value(case, seed, pick):
    """Each drawn corruption at each of the three stages."""
    for stage in ("add", "set", "in place"):
        refused(case, stage, seed, pick)


def refused(case, stage, seed, pick):
    table, column, kind = case
    particles, pairs, bonds = inputs(seed)
    rng = np.random.default_rng(seed)
    given_ = particles if table == "particles" else bonds
    row = pick % len(given_[column])
    bad, value = bad_value(column, kind, given_[column], row, rng)
    # how the error names it: the column, and the bond radius for a ratio > 1
    name = f"{'Particles' if table == 'particles' else 'Bonds'}.{column}"
    if kind == "above_one" or stage != "add" and column == "radius_ratio":
        name = "Bonds.radius"
    if column == "radius_ratio":
        r = particles["radius"]
        thickest = np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])
    if stage == "add":
        err = refused_when_added(particles, pairs, bonds, table, column, bad)
        if kind == "above_one":  # named by its pair and its radius
            named(err, name, f"pair ({pairs[row, 0]}, {pairs[row, 1]})",
                  value_text(value * thickest[row]))
        else:
            named(err, name, value_text(value))
            names_row(err, row)
        return
    scene = scene_of(particles, pairs, bonds)
    target = scene.tables[table]
    if column == "radius_ratio":  # a table has the bond radius itself
        column = "radius"
        bad = bad * thickest
        value = bad[row]
    before = snapshot(scene)
    if stage == "set" and kind in ("above_one", "underflow"):
        # what involves other columns or tables is the pipeline check's to see
        setattr(target, column, bad)
    elif stage == "set":
        with pytest.raises(TableError) as err:
            setattr(target, column, bad)
        named(err, name, value_text(value))
        names_row(err, row)
        assert_unchanged(scene, before)
        return
    else:
        getattr(target, column)[row] = bad[row]
    before = snapshot(scene)
    for call in (lambda: scene.plan(show=False),
                 lambda: scene.run(steps=2, dt=1e-12, insist=True)):
        with pytest.raises(TableError) as err:
            call()
        named(err, name, value_text(value))
        names_row(err, row)
    assert_unchanged(scene, before)


# -- indices --------------------------------------------------------------------------
index_cases = ([(kind, stage) for kind in ("past the end", "negative", "itself", "twice")
                for stage in ("add", "in place")]
               + [("float", "add"), ("shape", "add"), ("fewer particles", "shrink")])


@SETTINGS
@given(case=st.sampled_from(index_cases), seed=st.integers(0, 2**32 - 1),
       pick=st.integers(0, 2**16))
def test_a_corrupted_bond_index_is_refused(case, seed, pick):
    kind, stage = case
    particles, pairs, bonds = inputs(seed)
    n, nb = len(particles["radius"]), len(pairs)
    row = pick % nb
    end = pick % 2  # which end of the bond
    bad = pairs.copy()
    if kind == "past the end":
        bad[row, end] = n + pick % 3
    elif kind == "negative":
        bad[row, end] = -1 - pick % 3
    elif kind == "itself":
        bad[row, end] = bad[row, 1 - end]
    elif kind == "twice":
        other = (row + 1) % nb
        bad[row] = pairs[other][::-1] if end else pairs[other]
    if stage == "add":
        if kind == "float":
            bad = bad + 0.5
        elif kind == "shape":
            bad = np.c_[bad, bad[:, :1]]
        p = Particles()
        p.add(**particles)
        b = Bonds()
        with pytest.raises(TableError) as err:
            b.add_pairs(p, bad, length="centre", **bonds)
        named(err, "Bonds.pairs")
        assert len(b) == 0
        return
    scene = scene_of(particles, pairs, bonds)
    b = scene.bonds
    if stage == "shrink":  # the particles table replaced by one without the last ones
        keep = int(pairs.max())  # particle `keep` (and those after it) go
        p = Particles()
        p.add(**{k: v[:keep] for k, v in particles.items()})
        scene.add(p)
        # the first bad index: of column i, else of column j
        column = "i" if np.any(b.i >= keep) else "j"
        first = int(np.flatnonzero(getattr(b, column) >= keep)[0])
        words = [f"Bonds.{column}: row {first} has", f"rows 0..{keep - 1}"]
    else:
        b.i[row], b.j[row] = bad[row]
        words = {"past the end": [f"row {row} has {bad[row, end]}"],
                 "negative": [f"row {row} has {bad[row, end]}"],
                 "itself": [f"bond {row} bonds particle {bad[row, 0]} to itself"],
                 "twice": [f"bonds {min(row, (row + 1) % nb)} and {max(row, (row + 1) % nb)}",
                           "bonded twice"]}[kind]
    before = snapshot(scene)
    for call in (lambda: scene.plan(show=False),
                 lambda: scene.run(steps=2, dt=1e-12, insist=True)):
        with pytest.raises(TableError) as err:
            call()
        message = str(err.value)
        assert "Bonds.i" in message or "Bonds.j" in message, message
        named(err, *words)
    assert_unchanged(scene, before)


# -- shapes and dtypes -------------------------------------------------------------------
@SETTINGS
@given(column=st.sampled_from(PARTICLE_COLUMNS + BOND_COLUMNS),
       kind=st.sampled_from(["shape", "strings", "bools", "ragged"]),
       stage=st.sampled_from(["add", "set"]), seed=st.integers(0, 2**32 - 1))
def test_a_wrong_shape_or_dtype_is_refused(column, kind, stage, seed):
    particles, pairs, bonds = inputs(seed)
    table = "particles" if column in PARTICLE_COLUMNS else "bonds"
    good = np.asarray((particles if table == "particles" else bonds)[column])
    if kind == "shape":  # a column too many (vectors) or a scalar column given per component
        bad = good[:, :2] if good.ndim == 2 else np.c_[good, good, good]
    elif kind == "strings":
        bad = good.astype(str)
    elif kind == "bools":
        bad = good != 0
    else:
        bad = [list(np.atleast_1d(v)) for v in good]
        bad[-1] = bad[-1] + [1.0]
    name = f"{'Particles' if table == 'particles' else 'Bonds'}.{column}"
    if stage == "add":
        err = refused_when_added(particles, pairs, bonds, table, column, bad)
        named(err, name)
        return
    scene = scene_of(particles, pairs, bonds)
    if column == "radius_ratio":
        column, name = "radius", "Bonds.radius"
    before = snapshot(scene)
    with pytest.raises(TableError) as err:
        setattr(scene.tables[table], column, bad)
    named(err, name)
    assert_unchanged(scene, before)


# -- options -------------------------------------------------------------------------------
OPTIONS = [
    # (what, the call, its error, words of the message)
    ("a misspelt law keyword", lambda: Maxwell(relaxaton="exponential"), TypeError,
     ["relaxaton"]),
    ("a misspelt law value", lambda: Maxwell(relaxation="exponentail"), ValueError,
     ["Maxwell.relaxation", "exponentail"]),
    ("a misspelt Burgers value", lambda: Burgers(relaxation="Explicit"), ValueError,
     ["Burgers.relaxation", "Explicit"]),
    ("a law flag that is no bool", lambda: Maxwell(relax_moments="False"), TypeError,
     ["Maxwell.relax_moments", "'False'"]),
    ("a Burgers flag that is no bool", lambda: Burgers(relax_moments="False"), TypeError,
     ["Burgers.relax_moments", "'False'"]),
    ("a misspelt system keyword", lambda: BondBreakage(consider_breakge=False), TypeError,
     ["consider_breakge"]),
    ("a system flag that is no bool", lambda: BondBreakage(consider_breakage="False"),
     TypeError, ["BondBreakage.consider_breakage"]),
    ("a skin that is a string", lambda: NeighbourSearch(skin="1e-4"), TypeError,
     ["NeighbourSearch.skin"]),
    ("damping out of range", lambda: LocalDamping(1.5), ValueError,
     ["LocalDamping.coefficient", "1.5"]),
]


@SETTINGS
@given(option=st.sampled_from(OPTIONS))
def test_a_bad_option_is_refused_with_its_name(option):
    _, make, error, words = option
    with pytest.raises(error) as err:
        make()
    named(err, *words)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1),
       keyword=st.sampled_from(["stpes", "step", "d_t", "progres", "insits", "profil",
                                "safty", "untill", "relaxation"]))
def test_run_never_swallows_a_misspelt_keyword(seed, keyword):
    scene = scene_of(*inputs(seed))
    before = snapshot(scene)
    with pytest.raises(TypeError) as err:
        scene.run(steps=2, dt=1e-12, insist=True, **{keyword: 1})
    named(err, keyword)
    assert_unchanged(scene, before)
