"""The user guide's scripts (docs/examples/*.py) run as a user would run them,
each in a subprocess in a fresh folder, and print physically sensible results:
the chain creeps at its closed-form rate, the crushed agglomerate breaks
bonds, the impact leaves several fragments and conserves momentum once off
the wall, every law meets its closed form as its update promises, and the
sweep shows the relaxation updates' orders. Every script must have a check
here and be included in a page of the guide."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"
NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"


def run_example(name, tmp_path, *args):
    """Run docs/examples/NAME.py with this interpreter in ``tmp_path``;
    return what it printed (stdout)."""
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{name}.py failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def numbers(pattern, text):
    """The numbers of the first match of ``pattern`` ({} stands for a number)."""
    match = re.search(pattern.replace("{}", f"({NUMBER})"), text)
    assert match, f"no line matching {pattern!r} in:\n{text}"
    return [float(g) for g in match.groups()]


def check_chain(out, tmp_path):
    """Creep rate within 1 % of N_b P L_init / (eta A); the fitted line's
    value at t = 0 within 1 % of the static deflection; the bond pass fused."""
    (error,) = numbers(r"relative error {}", out)
    assert abs(error) < 1e-2
    static, intercept = numbers(r"closed form {} m, fitted line at t = 0 {} m", out)
    assert abs(intercept / static - 1) < 1e-2
    assert "fused: BondKinematics() + BondForce(Maxwell(" in out


def check_compression(out, tmp_path):
    """The wall force rises from zero while the skeleton holds, bonds break
    (never heal), and a good share is broken at the end."""
    row = re.compile(rf"\s*{NUMBER}(\s+{NUMBER}){{2}}\s*")
    rows = [tuple(map(float, line.split())) for line in out.splitlines() if row.fullmatch(line)]
    assert len(rows) >= 5
    strain, force, broken = zip(*rows)
    assert strain[0] == 0 and broken[0] == 0 and force[0] == 0
    assert all(b >= a for a, b in zip(broken, broken[1:]))          # bonds never heal
    peak, at, final = numbers(r"peak force {} N at strain {}; broken fraction at the end {}",
                              out)
    assert peak > 0.1 and 0 < at < strain[-1]
    assert 0.1 < final <= 1 and final == broken[-1]


def check_impact(out, tmp_path):
    """Several fragments whose sizes add up to the particles; the momentum
    along the wall normal is turned round by the wall and constant once
    every fragment has left it."""
    (particles,) = numbers(r"{} particles", out)
    broken, count = numbers(r"broken fraction {}; {} fragments", out)
    sizes = [int(s) for s in re.search(r"sizes \[([\d, ]+)\]", out).group(1).split(",")]
    assert count > 1 and len(sizes) == count and sum(sizes) == particles
    assert 0 < broken < 1
    before, last2, last = numbers(r"before {}, at the last two samples {} and {}", out)
    assert before < 0 and last > before
    assert abs(last - last2) <= 1e-9 * abs(before)


def check_compare_laws(out, tmp_path):
    """Exact updates at round-off, explicit ones first order (1e-3 at
    dt = tau / 200), trapezoidal second order."""
    errors = {}
    for line in out.splitlines():
        match = re.match(rf"(\w+\(.*?\))\s+{NUMBER}\s+{NUMBER}\s+({NUMBER})\s*$", line)
        if match:
            errors[match.group(1)] = float(match.group(2))
    assert len(errors) == 7, out
    for law, error in errors.items():
        if "explicit" in law:
            assert 1e-4 < error < 1e-2, law
        elif "trapezoidal" in law:
            assert error < 1e-5, law
        else:                     # Elastic, KelvinVoigt, exponential Maxwell and Burgers
            assert error < 1e-8, law


def check_sweep(out, tmp_path):
    """Six cases done on Dask, their files written; explicit halves its error
    with dt, trapezoidal quarters it, exponential stays at round-off."""
    assert "6 cases: 6 done, 0 skipped, 0 error" in out
    assert (tmp_path / "sweep-out" / "sweep.nc").is_file()
    assert len(list((tmp_path / "sweep-out").glob("case-*.nc"))) == 6
    errors = {}
    for line in out.splitlines():
        match = re.match(rf"(explicit|exponential|trapezoidal)\s+(\d+)\s+({NUMBER})\s*$", line)
        if match:
            errors[match.group(1), int(match.group(2))] = float(match.group(3))
    assert len(errors) == 6, out
    assert 1.8 < errors["explicit", 20] / errors["explicit", 40] < 2.2
    assert 3.5 < errors["trapezoidal", 20] / errors["trapezoidal", 40] < 4.5
    assert max(errors["exponential", 20], errors["exponential", 40]) < 1e-12


def check_drag(out, tmp_path):
    """One compiled call for the whole run, the reference path's bits, and
    the drag's closed-form velocity to leapfrog's lag (the drag acts on the
    half-step velocity, an O(dt / tau) = 1e-4 relative lag here; measured
    7.5e-6)."""
    stretches, compiled, python = numbers(
        r"compiled calls {}, steps compiled {}, steps from Python {}", out)
    assert (stretches, compiled, python) == (1, 20_000, 0)
    assert "same bits as the reference path: True" in out
    v, exact = numbers(r"velocity {} m/s, closed form {} m/s", out)
    assert exact < 0 and abs(v / exact - 1) < 1e-4


def check_zener(out, tmp_path):
    """The user's Zener law passes the law contract (fused bit for bit) and
    meets its closed-form relaxation (exponential update: exact for the
    ramp's constant velocity, so round-off) and creep (leapfrog's O(dt^2)
    with the sphere's inertia, 5e-7 measured at dt = tau / 8000) within 1e-6."""
    assert "fused: strong bit for bit" in out
    creep, relax = numbers(r"Zener-exponential: creep error {}, relaxation error {}", out)
    assert creep < 1e-6 and relax < 1e-12


CHECKS = {"chain": check_chain, "drag": check_drag, "compression": check_compression,
          "impact": check_impact,
          "compare_laws": check_compare_laws, "sweep": check_sweep, "zener": check_zener}


def test_every_example_has_a_check_and_a_page():
    names = sorted(p.stem for p in EXAMPLES.glob("*.py"))
    assert names == sorted(CHECKS)
    pages = "".join(p.read_text() for p in (ROOT / "docs").rglob("*.rst"))
    for name in names:
        assert f"literalinclude:: ../examples/{name}.py" in pages, name


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_example_runs_and_is_sensible(name, tmp_path):
    CHECKS[name](run_example(name, tmp_path), tmp_path)
