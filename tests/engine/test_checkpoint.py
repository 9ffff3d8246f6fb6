"""Checkpoints and restarts (engine/checkpoint.py, Scene.save / Scene.load,
Scene.run(checkpoint=..., checkpoint_every=...)): a saved scene loads back with
every stored column, bit for bit; a restart continues an uninterrupted run bit
for bit, bonds breaking after it; a run killed with SIGKILL leaves a readable
record and a checkpoint to restart from; a checkpoint write that fails half way
leaves the previous checkpoint intact."""

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import viscobond.engine.checkpoint  # noqa: F401  (engine.checkpoint below)
from viscobond import engine
from viscobond.components import Bonds, Particles
from viscobond.engine import CheckpointError, Scene, default_pipeline, every
from viscobond.systems import PointLoad, Recorder
from viscobond.systems.bond_laws import Burgers, Maxwell
from viscobond.systems.contact_laws import HertzMindlin

DT = 2e-7
ROOT = Path(__file__).resolve().parents[2]


def block(law=None, n=4, contact=False, path=None, seed=1):
    """A jittered n^3 block of bonded spheres, clamped at the bottom, its top
    layer pulled up at a prescribed speed, with gravity and a side load:
    bonds of random strength break one after another (1 by step 200, 3 by
    300, 8 by 800, ...)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3) * 2e-3
    p = Particles()
    p.add(position=g + rng.uniform(-2e-5, 2e-5, g.shape), radius=1e-3, density=2500.0,
          velocity=rng.normal(0, 0.01, g.shape), angular_velocity=rng.normal(0, 10.0, g.shape))
    bottom, top = g[:, 2] == 0, g[:, 2] == g[:, 2].max()
    p.velocity[bottom] = 0.0
    p.velocity[top] = (0.0, 0.0, 0.05)
    p.fixed_translation[bottom | top] = True
    kelvin = dict(kelvin_young=5e7, kelvin_viscosity=5e3) if isinstance(law, Burgers) else {}
    b = Bonds.from_gap(p, 1e-4, radius_ratio=0.5, young=1e8, poisson=0.3, viscosity=1e4,
                       **kelvin)
    b.sigma_max = rng.uniform(2e5, 2e6, len(b))
    scene = Scene(p, b, seed=seed)
    scene.pipeline = default_pipeline(
        scene, law=Maxwell("exponential") if law is None else law, gravity=(0, 0, -9.81),
        loads=[PointLoad(np.flatnonzero(g[:, 0] == g[:, 0].max()), force=(0, 1e-2, 0))],
        recorders=[Recorder(every(25), "position", "velocity", "intact", "broken_time",
                            "force_normal", path=path)],
        contact=HertzMindlin(young=1e8, poisson=0.3) if contact else None)
    return scene


def recorder(scene):
    return next(s for s in scene.pipeline if isinstance(s, Recorder))


def assert_same_state(a, b, lengths="all"):
    """Every table (its class, stored columns with dtype and bits, initialised
    set, version and other attributes), the clock and the seed are the same
    (``lengths="intact"``: bonds.length only where the bond is intact)."""
    assert list(a.tables) == list(b.tables)
    for name, ta in a.tables.items():
        tb = b.tables[name]
        assert type(ta) is type(tb) and len(ta) == len(tb)
        assert ta.stored == tb.stored, name
        for c in ta.stored:
            x, y = ta._data[c], tb._data[c]
            assert x.dtype == y.dtype and x.shape == y.shape, f"{name}.{c}"
            if (name, c, lengths) == ("bonds", "length", "intact"):
                x, y = x[ta.intact], y[tb.intact]
            np.testing.assert_array_equal(x, y, err_msg=f"{name}.{c}")
        assert ta.initialised == tb.initialised and ta.version == tb.version, name
        extra_a = {k: v for k, v in vars(ta).items() if k not in engine.checkpoint._TABLE_ATTRS}
        extra_b = {k: v for k, v in vars(tb).items() if k not in engine.checkpoint._TABLE_ATTRS}
        assert extra_a.keys() == extra_b.keys()
        for k in extra_a:  # a Verlet list's last build: a dict of arrays and numbers
            assert extra_a[k].keys() == extra_b[k].keys()
            for key in extra_a[k]:
                np.testing.assert_array_equal(extra_a[k][key], extra_b[k][key])
    assert a.clock.state() == b.clock.state()
    assert a.seed == b.seed


@pytest.mark.parametrize("law, contact", [(Maxwell("exponential"), True),
                                          (Burgers("explicit"), False)],
                         ids=["maxwell-fused-contacts", "burgers-fused"])
def test_round_trip_keeps_every_stored_column_and_the_run_state(tmp_path, law, contact):
    scene = block(law, contact=contact)
    scene.run(steps=400, dt=DT, progress=False)
    bonds = scene.bonds
    assert 0 < np.count_nonzero(~bonds.intact) < len(bonds)
    assert np.isnan(bonds.broken_time[bonds.intact]).all()
    if contact:
        assert len(scene.contacts) and scene.contacts.build is not None
    scene.save(tmp_path / "state.nc")
    loaded = Scene.load(tmp_path / "state.nc")
    assert_same_state(scene, loaded)
    assert [repr(s) for s in loaded.pipeline] == [repr(s) for s in scene.pipeline]
    xr.testing.assert_identical(recorder(loaded).dataset, recorder(scene).dataset)
    assert str(loaded.plan(show=False)) == str(scene.plan(show=False))  # fuses as before

    # lazy columns: those in memory come back, the others stay out of memory
    # and read as their defaults
    lazy = [c.name for c in Bonds.schema if c.lazy]
    kept = [c for c in lazy if c in bonds.stored]
    if isinstance(law, Burgers):
        # the Kelvin arm's columns; no work column: Burgers runs fused
        assert {"kelvin_young", "kelvin_normal"} <= set(kept) and "frame_rotation" not in kept
    else:
        assert kept == []
        assert loaded.bonds.nbytes == bonds.nbytes
        np.testing.assert_array_equal(loaded.bonds.peek("kelvin_young"), np.inf)
        assert "kelvin_young" not in loaded.bonds.stored
        default = bonds.column("frame_rotation").empty(len(bonds))  # nan: a work column
        np.testing.assert_array_equal(loaded.bonds.frame_rotation, default)
        assert "frame_rotation" in loaded.bonds.stored

    # the file is NetCDF that xarray reads, one group per table
    with xr.open_dataset(tmp_path / "state.nc", group="bonds") as ds:
        np.testing.assert_array_equal(ds.force_normal, bonds.force_normal)
        assert ds.intact.dtype == bool and ds.force_normal.attrs["units"] == "N"


@pytest.mark.parametrize("relaxation", ["exponential", "explicit"])
def test_restart_from_a_checkpoint_continues_the_run_bit_for_bit(tmp_path, monkeypatch,
                                                                 relaxation):
    """One run of 800 steps writing a checkpoint every 200, and a restart from
    its step-400 checkpoint run to step 800: the same state, the same record,
    with bonds breaking after the restart."""
    kept = []
    save = Scene.save

    def keep(self, path):  # a copy of every checkpoint written, by step
        save(self, path)
        kept.append(self.step)
        shutil.copy(path, tmp_path / f"at-{self.step}.nc")

    monkeypatch.setattr(Scene, "save", keep)
    whole = block(Maxwell(relaxation))
    whole.run(steps=800, dt=DT, progress=False, checkpoint=tmp_path / "run.nc",
              checkpoint_every=200)
    assert kept == [200, 400, 600, 800]  # the last at the end of the run
    monkeypatch.undo()

    restarted = Scene.load(tmp_path / "at-400.nc")
    assert restarted.step == 400 and restarted.clock.dt == DT
    broken = np.count_nonzero(~restarted.bonds.intact)
    restarted.run(steps=400, progress=False)  # dt: the checkpoint's
    assert np.count_nonzero(~restarted.bonds.intact) > broken > 0
    assert_same_state(whole, restarted)
    xr.testing.assert_identical(recorder(restarted).dataset, recorder(whole).dataset)
    assert_same_state(whole, Scene.load(tmp_path / "run.nc"))


def test_save_and_load_between_two_runs_change_nothing(tmp_path):
    record = tmp_path / "record.nc"
    split = block(contact=True, path=record)
    split.run(steps=300, dt=DT, progress=False)
    split.save(tmp_path / "half.nc")
    split.run(steps=300, dt=DT, progress=False)
    resumed = Scene.load(tmp_path / "half.nc")
    resumed.run(steps=300, dt=DT, progress=False)  # rewrites the record from step 300 on
    assert_same_state(split, resumed)
    ds = recorder(resumed).dataset
    xr.testing.assert_identical(ds, recorder(split).dataset)
    with xr.open_dataset(record) as disk:
        xr.testing.assert_identical(disk.load(), ds)

    # and a run in two calls is one run (the same times: the clock's origin),
    # but for the length of the bonds that broke in the second call: the fused
    # pass refreshes bonds.length of the intact bonds when a run stops
    whole = block(contact=True, path=tmp_path / "whole.nc")
    whole.run(steps=600, dt=DT, progress=False)
    assert_same_state(whole, split, lengths="intact")
    np.testing.assert_array_equal(recorder(whole).dataset.time, ds.time)
    xr.testing.assert_identical(recorder(whole).dataset.drop_attrs(), ds.drop_attrs())


KILLED = textwrap.dedent("""
    import importlib.util, sys
    spec = importlib.util.spec_from_file_location("scenes", sys.argv[1])
    scenes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scenes)
    scene = scenes.block(path=sys.argv[2])
    print("running", flush=True)
    scene.run(steps=10**7, dt=scenes.DT, checkpoint=sys.argv[3],
              checkpoint_every=int(sys.argv[4]), progress=False)
""")


def test_killed_run_leaves_a_readable_record_and_a_checkpoint_that_restarts_it(tmp_path):
    record, checkpoint, every_ = tmp_path / "run.nc", tmp_path / "run-checkpoint.nc", 100
    script = tmp_path / "killed.py"
    script.write_text(KILLED)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get(
        "PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, str(script), __file__, str(record),
                             str(checkpoint), str(every_)], stdout=subprocess.PIPE, text=True,
                            env=env)
    try:
        assert proc.stdout.readline() == "running\n"
        written, inode = 0, None
        deadline = time.time() + 120
        while written < 3 and time.time() < deadline:  # three checkpoints on disk
            try:
                now = os.stat(checkpoint).st_ino  # each write renames a new file over it
            except FileNotFoundError:
                now = None
            if now is not None and now != inode:
                written, inode = written + 1, now
            time.sleep(0.005)
        assert written == 3, "the run wrote no checkpoints"
        time.sleep(0.05)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL

    with xr.open_dataset(record) as disk:
        killed = disk.load()
    steps = killed.step.values
    assert steps[0] == 0 and np.all(np.diff(steps) == 25)
    restarted = Scene.load(checkpoint)
    assert restarted.step % every_ == 0 and restarted.step >= 3 * every_
    assert restarted.step <= steps[-1] + 25  # the record holds what the checkpoint does
    target = restarted.step + 300
    restarted.run(steps=300, dt=DT, progress=False)

    whole = block(path=tmp_path / "ref.nc")  # a name as long: the same plan table
    whole.run(steps=target, dt=DT, progress=False)
    assert_same_state(whole, restarted)
    ds = recorder(whole).dataset
    ds.attrs["plan"] = ds.attrs["plan"].replace(str(tmp_path / "ref.nc"), str(record))
    xr.testing.assert_identical(recorder(restarted).dataset, ds)
    with xr.open_dataset(record) as disk:  # rewritten from the checkpoint, then appended
        xr.testing.assert_identical(disk.load(), ds)
    # what the killed run left is what an uninterrupted one records, up to its last
    # sample (broken_time, the one untimed variable, as it stood then)
    xr.testing.assert_identical(killed.drop_vars("broken_time"),
                                ds.isel(time=slice(len(steps))).drop_vars("broken_time"))
    broke = np.isfinite(killed.broken_time.values)
    np.testing.assert_array_equal(killed.broken_time[broke], ds.broken_time[broke])
    assert np.all(~(ds.broken_time.values[~broke] <= killed.time.values[-1]))


def test_a_checkpoint_write_that_fails_half_way_keeps_the_previous_one(tmp_path, monkeypatch):
    path = tmp_path / "state.nc"
    scene = block()
    scene.run(steps=100, dt=DT, progress=False)
    scene.save(path)
    before = Scene.load(path)
    write = engine.checkpoint._write_table

    def fail_at_bonds(group, table):
        if table.name == "bonds":
            raise OSError("disk full (simulated)")
        write(group, table)

    monkeypatch.setattr(engine.checkpoint, "_write_table", fail_at_bonds)
    scene.run(steps=100, dt=DT, progress=False)
    with pytest.raises(OSError, match="simulated"):
        scene.save(path)
    # and a run whose periodic checkpoint fails stops with the error
    with pytest.raises(OSError, match="simulated"):
        scene.run(steps=200, dt=DT, progress=False, checkpoint=path, checkpoint_every=100)
    assert sorted(os.listdir(tmp_path)) == ["state.nc"]  # no half-written file left
    assert_same_state(before, Scene.load(path))
    assert Scene.load(path).step == 100


def test_bad_checkpoint_arguments_and_files(tmp_path):
    scene = block()
    with pytest.raises(ValueError, match="checkpoint_every needs a checkpoint path"):
        scene.run(steps=10, dt=DT, checkpoint_every=5)
    with pytest.raises(ValueError, match="checkpoint_every must be an integer >= 1"):
        scene.run(steps=10, dt=DT, checkpoint=tmp_path / "c.nc", checkpoint_every=0)
    rec = block(path=tmp_path / "rec.nc")
    rec.run(steps=10, dt=DT, progress=False)
    with pytest.raises(CheckpointError, match="not a viscobond checkpoint"):
        Scene.load(tmp_path / "rec.nc")


def test_files_that_are_not_checkpoints_are_named_with_what_is_wrong(tmp_path):
    """A text file, a Recorder's NetCDF output, another NetCDF file, a
    folder, a checkpoint of another format or a damaged one: CheckpointError
    naming the file; a missing file: FileNotFoundError naming it."""
    import netCDF4

    text = tmp_path / "notes.txt"
    text.write_text("step 100\n")
    with pytest.raises(CheckpointError, match=r"notes\.txt: not a viscobond checkpoint: not a "
                                              r"readable NetCDF4 file"):
        Scene.load(text)
    with pytest.raises(FileNotFoundError, match=r"no such checkpoint file: '.*missing\.nc'"):
        Scene.load(tmp_path / "missing.nc")
    with pytest.raises(CheckpointError, match="a folder, not a checkpoint file"):
        Scene.load(tmp_path)
    rec = block(path=tmp_path / "rec.nc")
    rec.run(steps=10, dt=DT, progress=False)
    with pytest.raises(CheckpointError, match=r"rec\.nc: not a viscobond checkpoint: a "
                                              r"viscobond Recorder's output"):
        Scene.load(tmp_path / "rec.nc")
    xr.Dataset({"x": ("n", [1.0, 2.0])}).to_netcdf(tmp_path / "other.nc")
    with pytest.raises(CheckpointError, match=r"other\.nc: not a viscobond checkpoint: a NetCDF "
                                              r"file without the viscobond_checkpoint"):
        Scene.load(tmp_path / "other.nc")
    # a truncated checkpoint (a copy cut short) is not readable NetCDF
    path = tmp_path / "state.nc"
    block().save(path)
    (tmp_path / "cut.nc").write_bytes(path.read_bytes()[:2000])
    with pytest.raises(CheckpointError, match=r"cut\.nc: not a viscobond checkpoint"):
        Scene.load(tmp_path / "cut.nc")
    with netCDF4.Dataset(path, "a") as nc:
        nc.setncattr("viscobond_checkpoint", 2)
    with pytest.raises(CheckpointError, match=r"state\.nc: a viscobond checkpoint of format 2 "
                                              r"\(attribute viscobond_checkpoint\); this "
                                              r"version loads format 1"):
        Scene.load(path)
    # damaged: an attribute or a table group missing
    for damage, missing in (("seed", "'seed'"), ("tables", "'ghosts'")):
        block().save(path)
        with netCDF4.Dataset(path, "a") as nc:
            if damage == "seed":
                nc.delncattr("seed")
            else:
                nc.setncattr("tables", nc.getncattr("tables") + " ghosts")
        with pytest.raises(CheckpointError, match=rf"state\.nc: a damaged or incomplete "
                                                  rf"viscobond checkpoint: {missing} is missing"):
            Scene.load(path)
    block().save(path)
    assert Scene.load(path).step == 0  # and a whole one loads
