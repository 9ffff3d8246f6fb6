import numpy as np
import pytest

from viscobond.components import Bonds, Particles
from viscobond.engine import PipelineError, Scene, System, every
from viscobond.systems import Gravity, Leapfrog, Recorder


class Writer(System):
    requires = ("bonds",)
    writes = ("bonds.length",)

    def run(self, view):
        view.bonds.length[:] = 1.0


class Reader(System):
    requires = ("bonds",)
    reads = ("bonds.length",)

    def run(self, view):
        pass


def bonded_pair():
    p = Particles()
    p.add(position=[[0, 0, 0], [2.0, 0, 0]], radius=1.0, density=1.0)
    return Scene(p, Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1.0, poisson=0.2))


def test_read_before_write_raises_and_names_the_writer():
    scene = bonded_pair()
    scene.pipeline = [Reader(), Writer()]
    with pytest.raises(PipelineError, match=r"Reader\(\) reads bonds.length.*Writer\(\) writes "
                                            "it later"):
        scene.run(steps=1, dt=1.0)
    scene.pipeline = [Reader()]
    with pytest.raises(PipelineError, match="nothing in the pipeline writes it"):
        scene.plan()
    scene.pipeline = [Writer(), Reader()]
    scene.run(steps=1, dt=1.0)


def test_double_writer_raises():
    scene = bonded_pair()
    scene.pipeline = [Writer(), Writer()]
    with pytest.raises(PipelineError, match="bonds.length has two writers"):
        scene.plan()


def test_reading_an_accumulator_before_a_later_adder_raises():
    scene = bonded_pair()
    scene.pipeline = [Leapfrog(), Gravity()]
    with pytest.raises(PipelineError, match=r"Leapfrog\(\) reads particles.force before Gravity"):
        scene.plan()


def test_system_without_its_table_is_dropped_and_plan_says_so(capsys):
    p = Particles()
    p.add(position=[0, 0, 0], radius=1.0, density=1.0)
    scene = Scene(p)
    scene.pipeline = [Reader(), Gravity(), Leapfrog()]
    plan = scene.plan()
    printed = capsys.readouterr().out
    assert [s.name for s in plan.active] == ["Gravity", "Leapfrog"]
    assert "skipped: no bonds table" in printed
    assert "Reader()" in printed and "reads       particles: mass" in printed
    scene.add(Bonds())
    assert "skipped: bonds table is empty" in str(scene.plan(show=False))
    scene.run(steps=3, dt=0.1)
    assert scene.step == 3


def test_unknown_column_in_contract():
    class Bad(System):
        requires = ("particles",)
        reads = ("particles.colour",)

    scene = bonded_pair()
    scene.pipeline = [Bad()]
    with pytest.raises(ValueError, match="no column 'colour'"):
        scene.plan()


def test_view_enforces_the_contract():
    seen = {}

    class Peek(System):
        requires = ("particles",)
        reads = ("particles.mass",)
        accumulates = ("particles.force",)

        def run(self, view):
            seen["mass_writable"] = view.particles.mass.flags.writeable
            seen["force_writable"] = view.particles.force.flags.writeable
            with pytest.raises(AttributeError, match="did not declare particles.radius"):
                view.particles.radius

    scene = bonded_pair()
    scene.pipeline = [Peek()]
    scene.run(steps=1, dt=1.0)
    assert seen == {"mass_writable": False, "force_writable": True}


def test_scenes_are_independent():
    a, b = bonded_pair(), bonded_pair()
    a.pipeline = [Gravity(), Leapfrog()]
    b.pipeline = [Leapfrog()]
    a.run(steps=5, dt=0.1)
    b.run(steps=2, dt=0.1)
    assert (a.step, b.step) == (5, 2)
    assert np.all(b.particles.position == bonded_pair().particles.position)


@pytest.mark.parametrize("kwargs, match", [
    (dict(steps=1, dt=0.0), "dt must be"),
    (dict(steps=1, dt=np.nan), "dt must be"),
    (dict(steps=-1, dt=1.0), "steps must be"),
    (dict(dt=1.0), "exactly one of steps and until"),
    (dict(until=-1.0, dt=1.0), "until must be"),
])
def test_bad_run_arguments(kwargs, match):
    scene = bonded_pair()
    scene.pipeline = [Leapfrog()]
    with pytest.raises(ValueError, match=match):
        scene.run(**kwargs)
    assert scene.step == 0


def test_until_runs_the_right_number_of_steps():
    scene = bonded_pair()
    scene.pipeline = [Recorder(every(1), "position"), Leapfrog()]
    ds = scene.run(until=1.0, dt=0.1)
    assert scene.step == 10 and scene.time == pytest.approx(1.0, rel=1e-15)
    assert ds.sizes["time"] == 10 and ds.step.values.tolist() == list(range(10))
