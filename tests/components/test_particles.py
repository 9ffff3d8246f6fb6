import numpy as np
import pytest

from viscobond.components import Particles
from viscobond.engine import TableError


def test_mass_and_inertia_derived_from_density():
    p = Particles()
    p.add(position=[[0, 0, 0], [1, 1, 1]], radius=[1.0, 2.0], density=3.0)
    np.testing.assert_allclose(p.mass, 3.0 * 4 / 3 * np.pi * np.array([1.0, 8.0]), rtol=1e-15)
    np.testing.assert_allclose(p.inertia, 0.4 * p.mass * np.array([1.0, 4.0]), rtol=1e-15)


def test_density_derived_from_mass():
    p = Particles()
    p.add(position=[0, 0, 0], radius=0.5, mass=2.0)
    assert p.density[0] == pytest.approx(2.0 / (4 / 3 * np.pi * 0.125), rel=1e-15)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(radius=-1.0), ["Particles.radius", "-1.0", "row 0"]),
        (dict(position=[[0, 0, 0], [np.nan, 0, 0]]), ["Particles.position", "nan", "row 1"]),
        (dict(position=[[0, 0]]), ["Particles.position", "shape"]),
        (dict(density=0.0), ["Particles.density", "0.0"]),
        (dict(colour=[1]), ["colour"]),
        (dict(velocity=[0, 0, np.inf]), ["Particles.velocity", "inf"]),
        (dict(fixed_translation=[2, 0]), ["Particles.fixed_translation", "bool"]),
    ],
)
def test_bad_input_names_column_and_value(kwargs, words):
    args = dict(position=[[0, 0, 0], [1, 0, 0]], radius=1.0, density=1.0)
    args.update(kwargs)
    p = Particles()
    with pytest.raises(TableError) as err:
        p.add(**args)
    for w in words:
        assert w in str(err.value)
    assert len(p) == 0  # nothing half-added


def test_mismatched_row_counts():
    with pytest.raises(TableError, match="different row counts"):
        Particles().add(position=np.zeros((3, 3)), radius=[1.0, 2.0], density=1.0)


def test_prescribed_velocity_sets_flag():
    p = Particles()
    p.add(position=[0, 0, 0], radius=1.0, density=1.0, prescribed_velocity=[1, 2, 3])
    assert p.fixed_translation[0] and not p.fixed_rotation[0]
    assert p.velocity[0].tolist() == [1, 2, 3]


def test_set_whole_column_is_validated():
    p = Particles()
    p.add(position=np.zeros((2, 3)), radius=1.0, density=1.0)
    p.velocity = [[1, 0, 0], [0, 1, 0]]
    assert p.velocity[1, 1] == 1
    with pytest.raises(TableError, match="Particles.radius"):
        p.radius = [1.0, np.nan]
