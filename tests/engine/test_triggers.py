import pytest

from viscobond.engine import at_steps, every, every_time


def fired(trigger, n=20, dt=1.0):
    return [k for k in range(n) if trigger(k, k * dt, dt)]


def test_every():
    assert fired(every(5)) == [0, 5, 10, 15]


def test_every_time_with_awkward_dt():
    dt = 0.1
    assert fired(every_time(0.3), n=10, dt=dt) == [0, 3, 6, 9]


def test_combinations():
    assert fired(every(5) & every(2)) == [0, 10]
    assert fired(every(5) | at_steps(3, 7)) == [0, 3, 5, 7, 10, 15]


@pytest.mark.parametrize("bad", [0, -1, 1.5])
def test_every_rejects_bad_n(bad):
    with pytest.raises(ValueError, match="every: n"):
        every(bad)
