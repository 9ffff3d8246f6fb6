"""Issue 9: a typo in a parameter must not produce a plausible wrong answer.

One test per gap closed: every user-facing input is checked before step 0,
and the error names the parameter, the row and the value. Error types (see
engine/table.py): TableError (a ValueError) for table data, shapes, dtypes
and unknown columns; ValueError for a bad option value; TypeError for an
option of the wrong type. Checks that need the whole scene (a bond to a
particle that no longer exists, a value changed in place) run in the
pipeline check, which ``scene.plan()`` and ``Scene.run`` call before any
step; nothing is half-applied and no state changes when one fails.
"""

import numpy as np
import pytest

from viscobond.components import Bonds, Particles
from conftest import assert_unchanged, snapshot
from viscobond.components.contacts import Contacts, Walls
from viscobond.engine import PipelineError, Scene, TableError, check, default_pipeline, every
from viscobond.systems import (BondBreakage, BondForce, BondKinematics, ContactForce, Gravity,
                               Leapfrog, LocalDamping, NeighbourSearch, PointLoad)
from viscobond.systems.bond_laws import Burgers, Elastic, KelvinVoigt, Maxwell
from viscobond.systems.contact_laws import HertzMindlin, LinearSpringDashpot

BOND = dict(radius_ratio=0.5, young=1e8, poisson=0.3)


def chain(n=4, **bond):
    """n touching spheres of 1 mm on a line, bonded neighbour to neighbour."""
    p = Particles()
    p.add(position=np.arange(n)[:, None] * [2e-3, 0, 0], radius=1e-3, density=2500.0)
    b = Bonds.from_pairs(p, [(k, k + 1) for k in range(n - 1)], **{**BOND, **bond})
    scene = Scene(p, b)
    scene.pipeline = default_pipeline(scene, law=Maxwell("exponential"), breakage=False)
    return scene


def refused_before_step_0(scene, error, *words, insist=False):
    """``scene.plan()`` and ``scene.run`` raise ``error`` naming ``words``,
    and the run changes nothing."""
    before = snapshot(scene)
    with pytest.raises(error) as plan:
        scene.plan(show=False)
    with pytest.raises(error) as run:
        scene.run(steps=3, dt=1e-8, insist=insist)
    for err in (plan, run):
        for w in words:
            assert w in str(err.value), (w, str(err.value))
    assert_unchanged(scene, before)


# -- column values ----------------------------------------------------------------------
def test_misspelt_column_attribute_is_refused_not_stored():
    """``bonds.viscocity = 1e3`` used to create a plain attribute and leave
    the bonds elastic: a plausible wrong answer."""
    scene = chain()
    with pytest.raises(TableError, match=r"Bonds has no column 'viscocity' \(did you mean "
                                         r"'viscosity'\?\)"):
        scene.bonds.viscocity = 1e3
    assert "viscocity" not in vars(scene.bonds)
    with pytest.raises(TableError, match="'fixed_translatoin'.*'fixed_translation'"):
        scene.particles.fixed_translatoin = True
    scene.bonds.viscosity = 1e3  # the column itself is still set as before
    assert np.all(scene.bonds.viscosity == 1e3)


@pytest.mark.parametrize("column, value, words", [
    ("young", True, ["Bonds.young", "expected float64", "True"]),
    ("i", [True, False, True], ["Bonds.i", "expected int64"]),
    ("i", [0, np.inf, 1], ["Bonds.i", "expected int64", "inf"]),
    ("j", [1, np.nan, 2], ["Bonds.j", "expected int64", "nan"]),
    ("j", [1, 2, 3e19], ["Bonds.j", "out of range"]),
    ("normal", np.ones((3, 1)), ["Bonds.normal", "expected shape (3, 3)", "(3, 1)"]),
    ("normal", [1.0], ["Bonds.normal", "shape"]),
    ("radius", [[1e-4, 1e-4, 1e-4]], ["Bonds.radius", "shape"]),
    ("young", ["1e8", "1e8", "1e8"], ["Bonds.young", "expected float64", "1e8"]),
])
def test_wrong_dtype_and_shape_are_refused(column, value, words):
    """A bool is no modulus; a non-finite or huge float is no index (it
    used to be cast to a garbage integer under a RuntimeWarning); a (n, 1)
    array is no 3-vector per row (numpy would broadcast it)."""
    b = chain().bonds
    before = getattr(b, column).copy()
    with pytest.raises(TableError) as err:
        setattr(b, column, value)
    for w in words:
        assert w in str(err.value), (w, str(err.value))
    assert np.array_equal(getattr(b, column), before)


def test_ragged_input_is_a_table_error():
    with pytest.raises(TableError, match="Particles.position: expected an array of rows"):
        Particles().add(position=[[0, 0, 0], [1, 0]], radius=1.0, density=1.0)


def test_density_and_mass_together_are_refused():
    """Both given used to be stored as given, disagreeing with each other."""
    p = Particles()
    with pytest.raises(TableError, match="give density or mass .*got both"):
        p.add(position=[0, 0, 0], radius=1e-3, density=2500.0, mass=1.0)
    with pytest.raises(TableError, match="give density or mass .*got neither"):
        p.add(position=[0, 0, 0], radius=1e-3)
    assert len(p) == 0


def test_prescribed_velocity_and_its_flag_are_refused_together():
    """fixed_translation=False next to prescribed_velocity was overwritten."""
    p = Particles()
    with pytest.raises(TableError, match="give fixed_translation or prescribed_velocity"):
        p.add(position=[0, 0, 0], radius=1.0, density=1.0, prescribed_velocity=[1, 0, 0],
              fixed_translation=False)
    with pytest.raises(TableError, match="give fixed_rotation or prescribed_angular_velocity"):
        p.add(position=[0, 0, 0], radius=1.0, density=1.0, prescribed_angular_velocity=0.0,
              fixed_rotation=False)
    assert len(p) == 0


def test_bad_radius_ratio_is_named_as_such():
    p = chain().particles
    for ratio in (-0.5, 0.0, np.nan):
        with pytest.raises(TableError, match=r"Bonds.radius_ratio: must be finite and > 0; "
                                             r"row 0 has"):
            Bonds.from_pairs(p, [(0, 1)], radius_ratio=ratio, young=1e8, poisson=0.3)
    with pytest.raises(TableError, match="larger than the smaller particle radius"):
        Bonds.from_pairs(p, [(0, 1)], radius_ratio=1.5, young=1e8, poisson=0.3)


@pytest.mark.parametrize("tolerance", ["1e-6", None, np.nan, True])
def test_gap_tolerance_must_be_a_finite_number(tolerance):
    p = chain().particles
    with pytest.raises(TableError, match="tolerance must be a finite number"):
        Bonds.from_gap(p, tolerance, **BOND)


# -- relaxation times ------------------------------------------------------------------------
def test_viscosity_whose_relaxation_time_underflows_is_refused_at_add():
    """eta = 5e-324 Pa s: eta / E underflows to 0 and the explicit and
    exponential updates took 0 / 0 at step 0. Refused, naming the bond."""
    p = chain().particles
    eta = [1e3, 5e-324, 1e3]
    with pytest.raises(TableError, match=r"Bonds.viscosity: bond 1 has viscosity 5e-324 Pa s "
                                         r"and young 100000000.0 Pa: its relaxation time "
                                         r"viscosity / young = 0.0 s is zero or subnormal"):
        Bonds.from_pairs(p, [(0, 1), (1, 2), (2, 3)], viscosity=eta, **BOND)
    b = Bonds.from_pairs(p, [(0, 1)], **BOND)
    with pytest.raises(TableError, match="bond 2 has viscosity 1e-310"):  # row of the table
        b.add_pairs(p, [(1, 2), (2, 3)], viscosity=[1.0, 1e-310], **BOND)
    assert len(b) == 1
    # subnormal but not 0: 1e-300 / 1e8 = 1e-308 < 2.2e-308
    with pytest.raises(TableError, match="relaxation time viscosity / young = 1e-308 s"):
        Bonds.from_pairs(p, [(0, 1)], viscosity=1e-300, **BOND)
    # the shear time eta / G = 2 (1 + nu) eta / E is the shorter one when nu < -1/2:
    # here eta / E = 1e-307 is normal, eta / G = 1e-308 is not
    with pytest.raises(TableError, match=r"viscosity / G = 1\.0\d*e-308 s"):
        Bonds.from_pairs(p, [(0, 1)], viscosity=1e-299, radius_ratio=0.5, young=1e8,
                         poisson=-0.95)
    # the smallest normal time is fine, and so is inf (elastic)
    tiny = np.finfo(float).tiny
    Bonds.from_pairs(p, [(0, 1), (1, 2)], viscosity=[4 * tiny * 1e8, np.inf], **BOND)


@pytest.mark.parametrize("change", ["viscosity", "young", "in place"])
def test_relaxation_time_underflow_made_later_is_refused_before_a_run(change):
    """A relaxation time comes from two columns (and poisson): set one at a
    time, in any order, or changed in place, it is checked before the run
    (the check sees the columns as they are then)."""
    scene = chain(viscosity=1e-5)  # tau = 1e-13 s
    b = scene.bonds
    if change == "viscosity":
        b.viscosity = [1e-5, 5e-324, 1e-5]
        words = ["bond 1 has viscosity 5e-324 Pa s", "viscosity / young = 0.0 s"]
    elif change == "young":
        b.young = [1e8, 1e8, 1e303]
        words = ["bond 2 has viscosity 1e-05 Pa s and young 1e+303 Pa",
                 "viscosity / young = 1e-308 s"]
    else:
        b.viscosity[1] = 5e-324
        words = ["bond 1 has viscosity 5e-324"]
    # (E = 1e303 Pa makes Scene.run's dt refusal check, which comes first,
    # refuse dt: insist=True skips it)
    refused_before_step_0(scene, TableError, "Bonds.viscosity", *words,
                          insist=change == "young")
    b.viscosity = 1e-5  # and then the scene runs
    b.young = 1e8
    scene.run(steps=2, dt=1e-8)


# -- bonds and the particles they join ------------------------------------------------------
def test_self_bond_made_through_the_table_is_refused_before_a_run():
    """add_pairs refuses a pair (k, k); setting bonds.j, or adding rows
    through Table.add, is checked before the run."""
    scene = chain()
    b = scene.bonds
    b.j = [1, 1, 3]
    # (Scene.run's dt refusal check, which comes first, divides by the bond's
    # zero length: insist=True skips it)
    refused_before_step_0(scene, TableError, "Bonds.j: bond 1 bonds particle 1 to itself",
                          insist=True)
    b.j = [1, 2, 3]
    row = {c: getattr(b, c)[:1] for c in ("radius", "young", "poisson", "length_init",
                                           "distance_init", "normal")}
    b.add(i=[2], j=[2], **row)
    refused_before_step_0(scene, TableError, "Bonds.j: bond 3 bonds particle 2 to itself",
                          insist=True)


def test_duplicate_bond_made_in_place_is_refused_before_a_run():
    scene = chain()
    scene.bonds.j[2] = 2
    scene.bonds.i[2] = 1  # now bonds 1 and 2 both join particles 1 and 2
    refused_before_step_0(scene, TableError, "bonds 1 and 2", "(1, 2)", "bonded twice",
                          insist=True)


def test_duplicate_reversed_bond_added_through_the_table_is_refused_before_a_run():
    scene = chain()
    b = scene.bonds
    row = {c: getattr(b, c)[:1] for c in ("radius", "young", "poisson", "length_init",
                                           "distance_init", "normal")}
    b.add(i=[1], j=[0], **row)  # Table.add: no pair checks of its own
    refused_before_step_0(scene, TableError, "bonds 0 and 3", "(0, 1)", insist=True)


@pytest.mark.parametrize("change", ["replace", "new table", "in place"])
def test_bond_to_a_particle_that_no_longer_exists_is_refused_before_a_run(change):
    """The particles table changed after the bonds were made: the kernels
    would read past the end of the particle arrays."""
    scene = chain(4)
    p = scene.particles
    if change == "replace":
        p.replace(position=p.position[:3], radius=p.radius[:3], density=p.density[:3],
                  mass=p.mass[:3], inertia=p.inertia[:3])
    elif change == "new table":
        q = Particles()
        q.add(position=p.position[:2], radius=1e-3, density=2500.0)
        scene.add(q)
    else:
        scene.bonds.j[0] = 7
    # the first bad index, and the particles there are now
    column, row, value, n = {"replace": ("j", 2, 3, 3), "new table": ("i", 2, 2, 2),
                             "in place": ("j", 0, 7, 4)}[change]
    refused_before_step_0(scene, TableError, f"Bonds.{column}: row {row} has {value}",
                          f"rows 0..{n - 1}", "changed after")


def test_run_validates_the_tables_before_its_dt_refusal_check():
    """The dt refusal check reads the bonds: the pipeline check comes first."""
    scene = chain(4)
    scene.bonds.j[0] = 7
    with pytest.raises(TableError, match="Bonds.j: row 0 has 7"):
        scene.run(steps=3, dt=1e-8)


def test_negative_index_made_in_place_is_refused():
    """numpy and numba would wrap bonds.i = -1 round to the last particle."""
    scene = chain()
    scene.bonds.i[1] = -1
    refused_before_step_0(scene, TableError, "Bonds.i: must be finite and >= 0; row 1 has -1")


def test_particle_shrunk_under_its_bond_is_refused_before_a_run():
    scene = chain()
    scene.particles.radius = [1e-3, 1e-3, 4e-4, 1e-3]  # bonds have radius 5e-4
    refused_before_step_0(scene, TableError, "Bonds.radius: bond 1 has radius 0.0005",
                          "smaller radius 0.0004", "(1, 2)")


def test_values_changed_in_place_are_refused_before_a_run():
    """Past Table.set (``p.radius[0] = -1``): the check before every run
    sees them."""
    for table, column, row, value, words in [
        ("particles", "radius", 2, -1e-3, ["Particles.radius", "row 2", "-0.001"]),
        ("particles", "mass", 0, 0.0, ["Particles.mass", "row 0", "0.0"]),
        ("particles", "position", 3, np.nan, ["Particles.position", "row 3", "nan"]),
        ("particles", "velocity", 1, np.inf, ["Particles.velocity", "row 1", "inf"]),
        ("bonds", "young", 1, np.nan, ["Bonds.young", "row 1", "nan"]),
        ("bonds", "poisson", 2, 0.5, ["Bonds.poisson", "row 2", "0.5"]),
        ("bonds", "viscosity", 0, -1.0, ["Bonds.viscosity", "row 0", "-1.0"]),
        ("bonds", "length_init", 0, 0.0, ["Bonds.length_init", "row 0"]),
        ("bonds", "force_normal", 1, np.nan, ["Bonds.force_normal", "row 1", "nan"]),
    ]:
        scene = chain()
        getattr(scene.tables[table], column)[row] = value
        refused_before_step_0(scene, TableError, *words, insist=True)


def test_burgers_kelvin_rotations_are_checked_before_a_run():
    """Burgers(relax_moments=True) carries the Kelvin arm's rotations: a
    non-finite one, or one where the Kelvin spring is rigid (kelvin_young
    inf: it cannot deform), is refused before step 0 naming the column and
    the bond; without relax_moments the law does not read them."""
    scene = chain(kelvin_young=2e8, kelvin_viscosity=1e3)
    scene.pipeline = default_pipeline(scene, law=Burgers("exponential", relax_moments=True),
                                      breakage=False)
    scene.bonds.kelvin_bend = np.zeros((3, 3))
    scene.bonds.kelvin_bend[1] = [0.0, np.nan, 0.0]
    refused_before_step_0(scene, TableError, "Bonds.kelvin_bend", "row 1", "nan", insist=True)
    scene = chain()  # a rigid Kelvin spring
    scene.pipeline = default_pipeline(scene, law=Burgers(relax_moments=True), breakage=False)
    scene.bonds.kelvin_twist = [[0, 0, 0], [0, 0, 0], [1e-4, 0, 0]]
    refused_before_step_0(scene, ValueError, "Burgers: bonds.kelvin_twist", "bond 2")
    scene.pipeline = default_pipeline(scene, law=Burgers(), breakage=False)
    scene.run(steps=2, dt=1e-8)
    assert scene.step == 2 and scene.bonds.kelvin_twist[2, 0] == 1e-4  # not used: kept


def test_tables_no_running_system_uses_are_not_checked():
    """Only what the run uses must be valid: the bonds of a scene whose
    pipeline has no bond system may hold anything."""
    scene = chain()
    scene.bonds.young[0] = -1.0
    scene.pipeline = [Gravity(), Leapfrog()]
    scene.run(steps=2, dt=1e-6)
    assert scene.step == 2


def test_wall_normal_set_is_normalised_and_one_changed_in_place_is_refused():
    w = Walls()
    w.add(point=[0, 0, 0], normal=[0, 0, 2])
    w.normal = [[0, 3, 0]]
    assert w.normal.tolist() == [[0, 1, 0]]
    with pytest.raises(TableError, match="Walls.normal: must be a finite non-zero vector"):
        w.normal = [[0, 0, 0]]
    scene = chain()
    scene.add(w)
    scene.pipeline = default_pipeline(scene, contact=HertzMindlin(young=1e8, poisson=0.3),
                                      breakage=False)
    scene.plan(show=False)
    w.normal[0] = [0, 0, 2]  # in place: a wall gap twice too large
    refused_before_step_0(scene, TableError, "Walls.normal: must be a finite unit vector",
                          "row 0", "[0.0, 0.0, 2.0]", insist=True)


def test_stale_contacts_are_refused_where_no_search_rebuilds_them():
    """A contact list left from an earlier scene refers to particles that
    are gone; without a NeighbourSearch in the pipeline nothing rebuilds it
    (with one, it is rebuilt before use and not checked)."""
    scene = chain(3)
    contacts = Contacts()
    contacts.add(i=[0, 1], j=[2, 5])
    scene.add(contacts)
    law = HertzMindlin(young=1e8, poisson=0.3)
    scene.pipeline = [ContactForce(law), Leapfrog()]
    refused_before_step_0(scene, TableError, "Contacts.j: row 1 has 5", "rows 0..2")
    scene.pipeline = [NeighbourSearch(skin=1e-4), ContactForce(law), Leapfrog()]
    scene.plan(show=False)


# -- options of systems and laws ------------------------------------------------------------
@pytest.mark.parametrize("make, words", [
    (lambda: Maxwell(relaxation="exponentail"),
     ["Maxwell.relaxation", "'exponentail'", "'explicit'"]),
    (lambda: Maxwell(relaxation=["explicit"]), ["Maxwell.relaxation", "['explicit']"]),
    (lambda: Maxwell(relaxation=None), ["Maxwell.relaxation", "None"]),
    (lambda: Burgers(relaxation="trapezoidal"), ["Burgers.relaxation", "'trapezoidal'"]),
    (lambda: NeighbourSearch(skin=-1e-4), ["NeighbourSearch.skin", "-0.0001"]),
    (lambda: LocalDamping(1.0), ["LocalDamping.coefficient", "1.0"]),
    (lambda: LocalDamping(np.nan), ["LocalDamping.coefficient", "nan"]),
    (lambda: HertzMindlin(young=0.0, poisson=0.3), ["HertzMindlin.young"]),
    (lambda: HertzMindlin(young=1e8, poisson=0.5), ["HertzMindlin.poisson"]),
    (lambda: HertzMindlin(young=1e8, poisson=0.3, friction=np.inf), ["HertzMindlin.friction"]),
    (lambda: LinearSpringDashpot(1e4, -1.0), ["LinearSpringDashpot.tangential_stiffness"]),
    (lambda: Gravity((0, -9.81)), ["Gravity.g"]),
    (lambda: Gravity("down"), ["Gravity.g", "'down'"]),
    (lambda: Gravity([0, 0, [9.81]]), ["Gravity.g"]),
    (lambda: PointLoad([0], force=(0, np.nan, 0)), ["PointLoad.force"]),
    (lambda: every(0), ["every", "0"]),
])
def test_bad_option_values_raise_value_error(make, words):
    with pytest.raises(ValueError) as err:
        make()
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize("make, words", [
    (lambda: Maxwell(relax_moments="no"), ["Maxwell.relax_moments", "True or False", "'no'"]),
    (lambda: Maxwell(relax_moments=0.5), ["Maxwell.relax_moments", "0.5"]),
    (lambda: Burgers(relax_moments="no"), ["Burgers.relax_moments", "True or False", "'no'"]),
    (lambda: Burgers("exponential", relax_moments=1), ["Burgers.relax_moments", "1"]),
    (lambda: BondBreakage(consider_breakage="off"), ["BondBreakage.consider_breakage"]),
    (lambda: NeighbourSearch(skin=1e-4, include_bonded=1), ["NeighbourSearch.include_bonded"]),
    (lambda: NeighbourSearch(skin=True), ["NeighbourSearch.skin", "a number"]),
    (lambda: NeighbourSearch(skin="1e-4"), ["NeighbourSearch.skin", "'1e-4'"]),
    (lambda: LocalDamping("0.3"), ["LocalDamping.coefficient", "'0.3'"]),
    (lambda: HertzMindlin(young="1e8", poisson=0.3), ["HertzMindlin.young", "'1e8'"]),
    (lambda: HertzMindlin(young=1e8, poisson=0.3, restitution="0.5"),
     ["HertzMindlin.restitution"]),
    (lambda: HertzMindlin(young=True, poisson=0.3), ["HertzMindlin.young"]),
    (lambda: LinearSpringDashpot("1e4", 1e4), ["LinearSpringDashpot.normal_stiffness"]),
    (lambda: BondForce("maxwell"), ["BondForce.law", "'maxwell'"]),
    (lambda: BondForce(Maxwell), ["BondForce.law", "did you mean Maxwell()"]),
    (lambda: ContactForce(HertzMindlin), ["ContactForce.law", "did you mean HertzMindlin"]),
    (lambda: ContactForce(Maxwell()), ["ContactForce.law", "Maxwell("]),
    (lambda: PointLoad([4.5]), ["PointLoad.particles", "4.5"]),
    (lambda: PointLoad([[0, 1]]), ["PointLoad.particles"]),
    (lambda: PointLoad([True]), ["PointLoad.particles"]),
])
def test_options_of_the_wrong_type_raise_type_error(make, words):
    """``bool("no")`` is True, ``int(4.5)`` is 4, ``BondForce(Maxwell)``
    failed only inside the run: each is refused where it is written."""
    with pytest.raises(TypeError) as err:
        make()
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize("make", [
    lambda: Maxwell(relaxaton="exponential"),
    lambda: Maxwell(relax_moment=True),
    lambda: Burgers(relaxtion="explicit"),
    lambda: Burgers(relax_moment=True),
    lambda: Elastic(relaxation="explicit"),
    lambda: KelvinVoigt(viscosity=1.0),
    lambda: BondBreakage(consider_breakge=False),
    lambda: NeighbourSearch(skin=1e-4, include_bonde=True),
    lambda: LocalDamping(coeficient=0.3),
    lambda: HertzMindlin(young=1e8, poisson=0.3, restituton=0.5),
    lambda: Gravity(gravity=(0, 0, -1)),
    lambda: PointLoad([0], forces=(0, 1, 0)),
    lambda: Bonds.from_pairs(chain().particles, [(0, 1)], viscocity=1e3, **BOND),
    lambda: Bonds.from_gap(chain().particles, 1e-6, radius_ration=0.5, young=1e8, poisson=0.3),
    lambda: default_pipeline(Scene(), lwa=Maxwell()),
])
def test_misspelt_keywords_are_never_swallowed(make):
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        make()


def test_misspelt_column_keywords_of_add_name_the_closest_column():
    with pytest.raises(TableError, match=r"no column 'veloctiy' \(did you mean 'velocity'\?\)"):
        Particles().add(position=[0, 0, 0], radius=1.0, density=1.0, veloctiy=[1, 0, 0])


@pytest.mark.parametrize("kwargs", [dict(progres=False), dict(stpes=3), dict(time_step=1e-8),
                                    dict(profiling=True)])
def test_run_refuses_unknown_keywords(kwargs):
    scene = chain()
    before = snapshot(scene)
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        scene.run(**{"steps": 3, "dt": 1e-8, **kwargs})
    assert_unchanged(scene, before)


@pytest.mark.parametrize("dt", [0.0, -1e-8, np.nan, np.inf, "1e-8", None])
def test_run_refuses_a_bad_dt(dt):
    scene = chain()
    before = snapshot(scene)
    with pytest.raises(ValueError, match="dt must be"):
        scene.run(steps=3, dt=dt)
    assert_unchanged(scene, before)


def test_pipeline_entries_must_be_systems_with_triggers():
    scene = chain()
    scene.pipeline = [BondKinematics, BondForce(Maxwell()), Leapfrog()]
    with pytest.raises(TypeError, match=r"pipeline\[0\]: expected a System.*did you mean "
                                        r"BondKinematics\(...\)"):
        scene.plan(show=False)
    scene.pipeline = [BondKinematics(), BondForce(Maxwell(), trigger=5), Leapfrog()]
    with pytest.raises(TypeError, match=r"pipeline\[1\] BondForce.*trigger must be a Trigger.*"
                                        r"got 5"):
        scene.run(steps=2, dt=1e-8)
    # (Scene.plan reads each entry's ``provides`` before the check: a string
    # fails there with an AttributeError; the check itself names it)
    with pytest.raises(TypeError, match=r"pipeline\[1\]: expected a System, got 'BondForce'"):
        check([BondKinematics(), "BondForce", Leapfrog()], scene.tables)
    assert scene.step == 0


def test_pipeline_errors_come_before_data_errors():
    """The contract is checked first (its errors are structural), then the data."""
    scene = chain()
    scene.bonds.young[0] = -1.0
    scene.pipeline = [Leapfrog(), Gravity()]
    with pytest.raises(PipelineError, match="reads particles.force before Gravity"):
        scene.plan(show=False)


def test_default_pipeline_breakage_must_be_a_bool():
    from viscobond.engine import Scene, default_pipeline

    with pytest.raises(TypeError, match="default_pipeline.breakage: expected True or False"):
        default_pipeline(Scene(), breakage="no")


@pytest.mark.parametrize("kwargs", [dict(steps=True, dt=1e-8), dict(steps=3, dt=True)])
def test_run_refuses_bools_for_steps_and_dt(kwargs):
    with pytest.raises(ValueError, match="Scene.run: (steps|dt) must be"):
        chain(4).run(**kwargs)


def test_the_engines_unvalidated_refill_equals_replace_for_valid_rows():
    """Table.refill (the NeighbourSearch's path for its rebuilt lists)
    stores what replace stores for valid values: the same columns, the
    defaults, a lazy column taken in, the version bumped."""
    rows = dict(i=np.array([0, 2]), j=np.array([1, 3]), bond=np.array([-1, 4]))
    replaced, refilled = Contacts(), Contacts()
    for table in (replaced, refilled):
        table.add(i=[4], j=[5])
    replaced.replace(**rows, image=np.array([[1, 0, 0], [0, 0, 0]]))
    version = refilled.version
    assert refilled.refill(**rows, image=np.array([[1, 0, 0], [0, 0, 0]])) == range(0, 2)
    assert refilled.version > version
    assert replaced._data.keys() == refilled._data.keys()
    for name, a in replaced._data.items():
        np.testing.assert_array_equal(a, refilled._data[name], err_msg=name)
        assert a.dtype == refilled._data[name].dtype
