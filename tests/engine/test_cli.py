import re
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

from viscobond.engine.cli import main

ROOT = Path(__file__).resolve().parents[2]


def readme_script():
    text = (ROOT / "README.md").read_text()
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_study_smoke_writes_netcdf_and_png(tmp_path, capsys):
    main(["study", "ballistic", "--smoke", "--out", str(tmp_path)])
    assert "max |x - x_exact|" in capsys.readouterr().out
    assert (tmp_path / "ballistic.png").stat().st_size > 1000
    with xr.open_dataset(tmp_path / "ballistic.nc") as ds:
        assert ds.sizes["particle"] == 5


def test_unknown_study():
    with pytest.raises(SystemExit, match="unknown study 'nope'"):
        main(["study", "nope"])


def test_readme_example_runs_and_plans(tmp_path, capsys, monkeypatch):
    script = tmp_path / "example.py"
    script.write_text(readme_script())
    monkeypatch.chdir(tmp_path)
    main(["plan", str(script)])
    out = capsys.readouterr().out
    assert "Leapfrog()" in out and "BondForce(Maxwell(" in out and "runs" in out
    assert not list(tmp_path.glob("*.nc"))  # planning ran nothing
    main(["run", str(script)])
    assert list(tmp_path.glob("*.nc"))


@pytest.mark.parametrize("args", [["--help"], ["demo", "--help"], ["study", "--help"],
                                  ["run", "--help"], ["plan", "--help"]])
def test_help(args):
    out = subprocess.run([sys.executable, "-m", "viscobond.engine.cli", *args], capture_output=True,
                         text=True, cwd=ROOT)
    assert out.returncode == 0 and "usage: viscobond" in out.stdout


def test_readme_example_swaps_maxwell_for_burgers_with_one_argument(tmp_path, capsys,
                                                                   monkeypatch):
    script = readme_script()
    swapped = script.replace('law=vb.Maxwell(relaxation="exponential")',
                             'law=vb.Burgers(relaxation="exponential")')
    assert swapped.count("Burgers(relaxation") == 2 and swapped != script  # code + comment
    monkeypatch.chdir(tmp_path)
    tips = {}
    for name, text in (("maxwell", script), ("burgers", swapped)):
        path = tmp_path / f"{name}.py"
        path.write_text(text)
        main(["run", str(path)])
        tips[name] = float(capsys.readouterr().out.split()[-1])
    # the Kelvin arm adds compliance: the Burgers chain deflects more
    assert 0 < tips["maxwell"] < tips["burgers"]
