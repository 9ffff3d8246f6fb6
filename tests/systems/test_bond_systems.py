"""Pipeline-level behaviour of the bond systems: ordering, skipping, damping, blow-ups."""

import numpy as np
import pytest

from viscobond.components import Bonds, Particles
from viscobond.engine import NonFiniteError, PipelineError, Scene, default_pipeline, every
from viscobond.systems import (BondBreakage, BondForce, BondKinematics, Gravity, Leapfrog,
                               LocalDamping, PointLoad, Recorder)
from viscobond.systems.bond_laws import Maxwell


def anchored_pair(viscosity=np.inf, sigma_max=np.inf):
    """Particle 0 clamped, particle 1 free on an oblique bond; unequal radii."""
    p = Particles()
    n = np.array([0.6, 0.0, 0.8])
    p.add(position=[[0, 0, 0], 2.2e-3 * n], radius=[1e-3, 1.2e-3], density=2500.0)
    p.fixed_translation[0] = p.fixed_rotation[0] = True
    b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3,
                         viscosity=viscosity, sigma_max=sigma_max)
    return Scene(p, b), n


def test_force_law_without_kinematics_is_refused():
    scene, _ = anchored_pair()
    scene.pipeline = [BondForce(Maxwell()), Leapfrog()]
    with pytest.raises(PipelineError, match="reads bonds.frame_rotation, which holds no value"):
        scene.run(steps=1, dt=1e-7)


def test_breakage_off_is_not_in_the_plan_and_strengthless_bonds_skip_it():
    scene, _ = anchored_pair()
    assert not any(isinstance(s, BondBreakage)
                   for s in default_pipeline(scene, breakage=False))
    scene.pipeline = default_pipeline(scene)
    assert "skipped: no bond has a finite strength" in str(scene.plan(show=False))
    scene.pipeline = [BondKinematics(), BondForce(Maxwell()),
                      BondBreakage(consider_breakage=False), Leapfrog()]
    assert "skipped: consider_breakage=False" in str(scene.plan(show=False))
    strong, _ = anchored_pair(sigma_max=1e9)
    strong.pipeline = default_pipeline(strong)
    assert any(isinstance(r.system, BondBreakage) and r.runs
               for r in strong.plan(show=False).rows)


def test_damping_must_follow_every_force():
    scene, _ = anchored_pair()
    scene.pipeline = [BondKinematics(), BondForce(Maxwell()), LocalDamping(0.5), Gravity(),
                      Leapfrog()]
    with pytest.raises(PipelineError, match=r"LocalDamping\(0.5\) reads particles.force before "
                                            r"Gravity"):
        scene.plan(show=False)


def test_local_damping_brings_a_loaded_bond_to_its_static_stretch():
    scene, n = anchored_pair()
    P = 1e-2
    scene.pipeline = default_pipeline(scene, damping=0.4,
                                      loads=[PointLoad([1], force=tuple(P * n))])
    b = scene.bonds
    k_a = 1e8 * np.pi * b.radius[0] ** 2 / b.length_init[0]
    scene.run(steps=20_000, dt=2e-7)  # ~85 periods of the axial mode
    stretch = b.length[0] - b.length_init[0]
    assert stretch == pytest.approx(P / k_a, rel=1e-6)
    assert np.abs(scene.particles.velocity[1]).max() < 1e-9 * P / k_a / 2e-7


def test_explicit_relaxation_beyond_two_tau_stops_naming_the_bond(tmp_path):
    scene, n = anchored_pair(viscosity=1e8 * 1e-9)  # tau_n = 1e-9 s, dt = 3 tau
    # a prescribed particle cannot fly off: the bond state itself overflows
    scene.particles.velocity[1] = 0.01 * n
    scene.particles.fixed_translation[1] = True
    scene.pipeline = default_pipeline(scene, recorders=[
        Recorder(every(10), "force_normal", path=tmp_path / "blowup.nc")])
    with pytest.raises(NonFiniteError, match=r"Bond(Force|Step): bond 0 went non-finite "
                                             r"\(particles 0-1, Maxwell.*at step \d+, t = ") as err:
        scene.run(steps=100_000, dt=3e-9)
    assert err.value.dataset.sizes["time"] > 1
