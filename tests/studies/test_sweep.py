"""Sweeps on Dask distributed (studies/sweep.py): a sweep of bonded-pair
creep runs on a 2-worker LocalCluster equals the cases run one by one; a
killed worker's case is recomputed; a rerun computes only the missing cases;
a raising case is reported with its parameters while the others complete;
``viscobond sweep`` on a script.

The cluster-behaviour tests use a cheap pure-xarray case (no numba) on one
module-wide 2-worker LocalCluster, so that worker start-up dominates nothing.
"""

import os
import sys

import cloudpickle
import distributed
import numpy as np
import pytest
import xarray as xr

from viscobond.components import Bonds, Particles
from viscobond.engine import Scene, default_pipeline, every
from viscobond.studies import sweep
from viscobond.studies.sweep import case_key, open_cases, parse_grid, points
from viscobond.systems import PointLoad, Recorder
from viscobond.systems.bond_laws import Maxwell

# pytest imports this file under a name the workers cannot import: send its
# functions by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])




def creep(viscosity, relaxation, steps=200):
    """A two-sphere Maxwell bond under a constant pull (sphere 0 clamped)."""
    p = Particles()
    p.add(position=[[0.0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    bonds = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3,
                             viscosity=viscosity)
    scene = Scene(p, bonds, seed=0)
    scene.pipeline = default_pipeline(
        scene, law=Maxwell(relaxation=relaxation), breakage=False,
        loads=[PointLoad([1], force=(1e-2, 0.0, 0.0))],
        recorders=[Recorder(every(20), "position", "force_normal")])
    return scene.run(steps=steps, dt=1e-7, progress=False)


def cheap(a, b, log, crash=False, fail=False):
    """A case in microseconds: y = a t + b. Leaves one file per call in
    ``log``; ``crash``: kills its own worker process on the first call;
    ``fail``: raises."""
    calls = os.path.join(log, f"call-{a}-{b}-{len(os.listdir(log))}-{os.getpid()}")
    open(calls, "w").close()
    if fail:
        raise ValueError(f"no case at a = {a}")
    if crash and not os.path.exists(os.path.join(log, "crashed")):
        open(os.path.join(log, "crashed"), "w").close()
        os._exit(1)
    t = np.arange(4.0)
    return xr.Dataset({"y": ("time", a * t + b)}, coords={"time": t})


def calls(log):
    return sum(name.startswith("call-") for name in os.listdir(log))


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def test_two_workers_equal_one_by_one(tmp_path):
    """6 creep cases (viscosity x relaxation) on the embedded 2-worker
    LocalCluster: the combined Dataset (returned, in sweep.nc and read
    lazily from the case files) is the cases run here one by one, stacked
    along ``case`` with the parameters as coordinates; workers ran with one
    numba thread."""
    grid = {"viscosity": [1e2, 1e3, 1e4], "relaxation": ["explicit", "exponential"]}
    cases = points(grid)
    expected = xr.concat([creep(**c).expand_dims(case=[case_key(c)]) for c in cases],
                         dim="case", combine_attrs="drop_conflicts")
    expected = expected.assign_coords(viscosity=("case", [c["viscosity"] for c in cases]),
                                      relaxation=("case", [c["relaxation"] for c in cases]))
    result = sweep(creep, grid, out=str(tmp_path), workers=2, progress=False, echo=False)
    assert [c.status for c in result.cases] == ["done"] * 6
    assert {c.threads for c in result.cases} == {1}
    assert len({c.worker for c in result.cases}) >= 1
    xr.testing.assert_identical(result.dataset, expected)
    with xr.open_dataset(tmp_path / "sweep.nc") as written:
        xr.testing.assert_identical(written.load(), expected)
    with open_cases(str(tmp_path)) as lazy:
        lazy = lazy.sortby(xr.DataArray(
            [list(expected.case.values).index(k) for k in lazy.case.values], dims="case"))
        xr.testing.assert_allclose(lazy.load(), expected)


def test_killed_worker_still_completes(tmp_path, client):
    """A case kills its worker process on its first attempt: the scheduler
    reruns it (and whatever else that worker held) and every case ends
    done."""
    log = tmp_path / "log"
    log.mkdir()
    grid = [{"a": a, "b": 0.0, "log": str(log), "crash": a == 2} for a in range(6)]
    result = sweep(cheap, grid, out=str(tmp_path / "out"), scheduler=client, progress=False,
                   echo=False)
    assert (log / "crashed").exists()
    assert [c.status for c in result.cases] == ["done"] * 6
    assert result.dataset.sizes["case"] == 6
    np.testing.assert_array_equal(result.dataset.y.sel(time=1.0).values, np.arange(6.0))


def test_rerun_computes_only_missing_cases(tmp_path, client):
    """An interrupted sweep (half the grid done), a deleted case file, a
    corrupt case file and a half-written ``.part`` file: the rerun computes
    exactly the cases without a complete file and skips the others."""
    log, out = tmp_path / "log", tmp_path / "out"
    log.mkdir()
    grid = {"a": [1.0, 2.0, 3.0], "b": [0.0, 1.0], "log": str(log)}
    cases = points(grid)
    first = sweep(cheap, cases[:3], out=str(out), scheduler=client, progress=False,
                  echo=False)
    assert first.count("done") == 3 and calls(log) == 3
    os.remove(out / f"case-{case_key(cases[0])}.nc")
    (out / f"case-{case_key(cases[1])}.nc").write_bytes(b"not a netcdf file")
    (out / f"case-{case_key(cases[4])}.nc.part").write_bytes(b"half")
    result = sweep(cheap, grid, out=str(out), scheduler=client, progress=False, echo=False)
    assert [c.status for c in result.cases] == ["done", "done", "skipped", "done", "done",
                                                "done"]
    assert calls(log) == 3 + 5
    again = sweep(cheap, grid, out=str(out), scheduler=client, progress=False, echo=False)
    assert again.count("skipped") == 6 and calls(log) == 8
    xr.testing.assert_identical(again.dataset, result.dataset)
    np.testing.assert_array_equal(result.dataset.a.values, [c["a"] for c in cases])


def test_raising_case_reported_with_parameters(tmp_path, client, capsys):
    """A case that raises is an error row of the summary (its parameters
    and message); the other cases complete and make the Dataset."""
    log = tmp_path / "log"
    log.mkdir()
    grid = [{"a": a, "b": 0.5, "log": str(log), "fail": a == 3} for a in range(5)]
    result = sweep(cheap, grid, out=str(tmp_path / "out"), scheduler=client, progress=False)
    table = capsys.readouterr().out
    assert [c.status for c in result.cases] == ["done"] * 3 + ["error", "done"]
    (bad,) = result.errors
    assert bad.params["a"] == 3 and bad.error == "ValueError: no case at a = 3"
    assert "ValueError" in bad.traceback
    row = next(line for line in table.splitlines() if line.startswith(bad.key))
    assert "error" in row and "ValueError: no case at a = 3" in row and "True" in row
    assert "5 cases: 4 done, 0 skipped, 1 error" in table
    assert list(result.dataset.a.values) == [0, 1, 2, 4]
    assert "ValueError: no case at a = 3" in (tmp_path / "out" / "summary.txt").read_text()


def test_law_objects_as_values(tmp_path, client):
    """Laws as grid values: the case names are stable, the coordinate is
    the laws' repr."""
    laws = [Maxwell(relaxation="explicit"), Maxwell(relaxation="exponential")]
    assert case_key({"law": laws[0]}) == case_key({"law": Maxwell(relaxation="explicit")})
    assert case_key({"law": laws[0]}) != case_key({"law": laws[1]})
    log = tmp_path / "log"
    log.mkdir()

    def law_case(law, log):
        return cheap(a=len(law.relaxation), b=0.0, log=log)

    result = sweep(law_case, {"law": laws, "log": str(log)}, out=str(tmp_path / "out"),
                   scheduler=client, progress=False, echo=False)
    assert list(result.dataset.law.values) == [repr(law) for law in laws]


def test_parse_grid():
    assert parse_grid(["v=1e3,2e3", "mode=explicit,exponential", "n=3"], {"n": [1], "k": 2}) \
        == {"n": [3], "k": 2, "v": [1e3, 2e3], "mode": ["explicit", "exponential"]}
    with pytest.raises(SystemExit):
        parse_grid(["v"])


def test_cli(tmp_path, client, capsys):
    """``viscobond sweep STUDY.py --grid ... --scheduler ADDR --out DIR``:
    the script's build over its GRID with the --grid values."""
    from viscobond.engine.cli import main

    log = tmp_path / "log"
    log.mkdir()
    study = tmp_path / "study.py"
    study.write_text(
        "import numpy as np\nimport xarray as xr\n\n"
        "GRID = {'a': [1, 2], 'b': [0.0]}\n\n\n"
        "def build(a, b):\n"
        "    t = np.arange(3.0)\n"
        "    return xr.Dataset({'y': ('time', a * t + b)}, coords={'time': t})\n")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--grid", "b=0.5,1.5", "--scheduler",
                 client.scheduler.address, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 cases: 4 done, 0 skipped, 0 error" in printed
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert list(ds.a.values) == [1, 1, 2, 2] and list(ds.b.values) == [0.5, 1.5] * 2
        np.testing.assert_array_equal(ds.y.values[:, 2], [2.5, 3.5, 4.5, 5.5])
    assert main(["sweep", str(study), "--grid", "b=0.5,1.5", "--scheduler",
                 client.scheduler.address, "--out", str(out)]) == 0
    assert "4 cases: 0 done, 4 skipped, 0 error" in capsys.readouterr().out
