"""YADE driver of the impact (see ``studies.peers.impact``).

Run as ``yade -jN -n -x yade_impact.py IN.npz OUT.json steps [samples]``.
IN.npz is ``studies.peers.impact()``; the script only defines functions when
imported and runs under YADE as ``__main__``.

The scene in YADE:

* Spheres of ``CohFrictMat`` (density rho: YADE's m and 2/5 m r^2 are
  viscobond's), all at the scene's velocity; a ``utils.wall`` z = 0 (its
  positive side) of ``FrictMat``; an ``InsertionSortCollider``; no gravity
  or damping. YADE takes the velocities for v(-1/2), viscobond and LAMMPS
  for v(0); with no force at the start (bonds unstressed, no contact) the
  three follow the same positions.
* Bonds: ``utils.createInteraction`` per pair (``Ig2_Sphere_Sphere_ScGeom6D``,
  ``Ip2_CohFrictMat_CohFrictMat_CohFrictPhys``), then per interaction: the
  beam stiffnesses kn, ks, kr, ktw of the bond's radius and surface length
  (viscobond's elastic bond: YADE has no Maxwell bond, so its bonds do not
  relax), ``unp`` = the penetration depth at creation (the normal force
  kn (un - unp) is then zero at the initial distance: the pairs have gaps
  up to 5e-5 m), strengths ``normalAdhesion`` = sigma_max A and
  ``shearAdhesion`` = tau_max A (through the material's cohesions, which
  YADE multiplies by min(r1, r2)^2: the scene's bond radii are 0.6 min(r1,
  r2), so the cohesion sigma_max pi 0.6^2 gives sigma_max A), ``fragile``,
  ``cohesionDisablesFriction`` and a friction coefficient 0.5.
  ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment`` with ``momentRotationLaw``.
* Breakage, YADE's: a bond breaks in tension when its normal force exceeds
  sigma_max A (the interaction is erased), in shear when |F_s| exceeds
  tau_max A (it then stays a frictional contact with the bond's normal
  stiffness, measured from its creation distance, until the spheres
  separate beyond it). The moments are not in YADE's criterion (viscobond's
  adds |M_t| R_b / I to the normal stress and |M_n| R_b / J to the shear
  stress).
* Contacts: once the bonds exist, the InteractionLoop's physics functor is
  ``Ip2_FrictMat_FrictMat_MindlinPhys`` (new contacts, between fragments and
  with the wall, are Hertz-Mindlin; the bonds keep their CohFrictPhys) with
  ``Law2_ScGeom_MindlinPhys_Mindlin``. YADE's E*, R* and Mindlin
  stiffness 4 G* sqrt(R* d) / (2 - nu) are viscobond's; its normal dashpot
  is the closed form alpha sqrt(m* S_n) of the restitution ``en``, given as
  ``yade_restitution`` (the e whose closed form is viscobond's factor c, so
  the dashpot is viscobond's); its tangential dashpot takes the same
  coefficient as the normal one (viscobond's is c sqrt(m* S_t), 0.93 of
  it at nu = 0.25). YADE treats the wall as a sphere of the particle's
  radius (R* = r / 2); the wall material ``yade_wall_young``,
  ``yade_wall_poisson`` makes its normal and shear stiffness those of
  viscobond's rigid wall (R* = r).

The steps run in ``samples`` chunks, each timed; after each (untimed) the
broken bonds and, by ``common.contact_counts``, the contacts are counted.
``bond_constants_error`` is the largest relative difference between the
strengths and stiffnesses the intact bonds hold at the end and the scene's.
"""

import json
import math
import os
import sys


def build(scene):
    """Build the impact in YADE's O from the arrays of ``studies.peers.impact``."""
    import numpy as np
    from yade import O, utils
    from yade.wrapper import (Bo1_Sphere_Aabb, Bo1_Wall_Aabb, CohFrictMat, ForceResetter,
                              FrictMat, Ig2_Sphere_Sphere_ScGeom6D, Ig2_Wall_Sphere_ScGeom,
                              InsertionSortCollider, InteractionLoop,
                              Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
                              Ip2_FrictMat_FrictMat_MindlinPhys,
                              Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
                              Law2_ScGeom_MindlinPhys_Mindlin, NewtonIntegrator)
    from yade.minieigenHP import Vector3

    O.reset()
    friction = float(scene["friction"])
    density = float(scene["density"])
    # YADE sets (and, at the first step, resets) a bond's strengths to the
    # material's cohesions times min(r1, r2)^2: with R_b = ratio min(r1, r2)
    # for every bond, cohesion = strength pi ratio^2 gives strength A
    ratio = scene["bond_radius"] / np.minimum(*(scene["radius"][scene["pairs"][:, k]]
                                                for k in (0, 1)))
    if np.ptp(ratio) > 1e-12 * ratio.max():
        raise ValueError("yade_impact: the bonds' radius ratios differ; YADE's strengths "
                         "are cohesion min(r1, r2)^2")
    ratio = float(ratio[0])
    material = O.materials.append(CohFrictMat(
        young=float(scene["young"]), poisson=float(scene["poisson"]), density=density,
        frictionAngle=math.atan(friction), isCohesive=True,
        normalCohesion=float(scene["sigma_max"]) * math.pi * ratio**2,
        shearCohesion=float(scene["tau_max"]) * math.pi * ratio**2, momentRotationLaw=True,
        fragile=True))
    wall_material = O.materials.append(FrictMat(
        young=float(scene["yade_wall_young"]), poisson=float(scene["yade_wall_poisson"]),
        density=density, frictionAngle=math.atan(friction)))
    velocity = Vector3(*(float(c) for c in scene["velocity"]))
    ids = O.bodies.append([utils.sphere([float(c) for c in x], float(r), material=material)
                           for x, r in zip(scene["positions"], scene["radius"])])
    normal = [float(c) for c in scene["wall_normal"]]
    if normal != [0.0, 0.0, 1.0]:
        raise ValueError(f"yade_impact: the wall must be z = const, normal +z, got {normal}")
    wall = O.bodies.append(utils.wall(float(scene["wall_point"][2]), axis=2, sense=1,
                                      material=wall_material))
    geometry = [Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Wall_Sphere_ScGeom()]
    bodies = [Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]
    integrator = NewtonIntegrator(damping=0.0, gravity=(0, 0, 0))
    O.engines = [ForceResetter(), InsertionSortCollider(bodies),
                 InteractionLoop(geometry, [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(
                     setCohesionNow=True, setCohesionOnNewContacts=False)],
                     [Law2_ScGeom6D_CohFrictPhys_CohesionMoment()]), integrator]
    O.dt = float(scene["dt"])
    for b, (i, j) in enumerate(scene["pairs"]):
        inter = utils.createInteraction(int(i), int(j))
        phys = inter.phys
        phys.kn, phys.ks = float(scene["kn"][b]), float(scene["ks"][b])
        phys.kr, phys.ktw = float(scene["kr"][b]), float(scene["ktw"][b])
        phys.unp = inter.geom.penetrationDepth
        phys.normalAdhesion, phys.shearAdhesion = float(scene["fcr"][b]), float(scene["fcs"][b])
        phys.fragile = phys.cohesionDisablesFriction = phys.momentRotationLaw = True
        phys.cohesionBroken = False
        phys.tangensOfFrictionAngle = friction
    en = float(scene["yade_restitution"])
    O.engines = [ForceResetter(), InsertionSortCollider(bodies),
                 InteractionLoop(geometry, [Ip2_FrictMat_FrictMat_MindlinPhys(en=en, es=en)],
                                 [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(),
                                  Law2_ScGeom_MindlinPhys_Mindlin()]), integrator]
    for i in ids:
        O.bodies[i].state.vel = velocity
    return O, ids, wall


def intact_pairs(O):
    """The pairs whose bond still holds: CohFrictPhys interactions not broken."""
    return [(i.id1, i.id2) for i in O.interactions
            if i.isReal and type(i.phys).__name__ == "CohFrictPhys" and not i.phys.cohesionBroken]


def main(argv):
    import time

    import numpy as np
    import yade.config

    sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
    import common

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    samples = int(argv[3]) if len(argv) > 3 else 1
    scene = dict(np.load(scene_path))
    start = time.perf_counter()
    O, ids, wall = build(scene)
    setup = time.perf_counter() - start
    nbonds = len(scene["pairs"])
    if len(intact_pairs(O)) != nbonds:
        raise RuntimeError(f"{nbonds - len(intact_pairs(O))} YADE bonds are not cohesive")
    radius = np.asarray(scene["radius"], float)
    out = {"broken_samples": [], "contact_samples": [], "wall_contact_samples": []}

    def sample(_):
        pairs = intact_pairs(O)
        x = np.array([O.bodies[i].state.pos for i in ids])
        contacts, walls = common.contact_counts(x, radius, pairs, scene["wall_point"],
                                                scene["wall_normal"])
        out["broken_samples"].append(nbonds - len(pairs))
        out["contact_samples"].append(contacts)
        out["wall_contact_samples"].append(walls)

    sizes = common.chunks(steps, samples)
    walls, cpus = common.timed(lambda n: O.run(n, True), sizes, sample)
    if O.iter != steps:
        raise RuntimeError(f"YADE ran {O.iter} steps, not {steps}")
    wall_s = float(sum(walls))
    # YADE re-derives a bond's strengths from the material at its first step:
    # check that what it holds at the end is the scene's
    index = {tuple(sorted(map(int, p))): b for b, p in enumerate(scene["pairs"])}
    error = 0.0
    for i in O.interactions:
        if type(i.phys).__name__ == "CohFrictPhys" and not i.phys.cohesionBroken:
            b = index[tuple(sorted((i.id1, i.id2)))]
            for held, want in ((i.phys.normalAdhesion, scene["fcr"][b]),
                               (i.phys.shearAdhesion, scene["fcs"][b]),
                               (i.phys.kn, scene["kn"][b]), (i.phys.kr, scene["kr"][b])):
                error = max(error, abs(held / float(want) - 1))
    states = [O.bodies[i].state for i in ids]
    energy = common.kinetic_energy([s.mass for s in states], [s.inertia[0] for s in states],
                                   [s.vel for s in states], [s.angVel for s in states])
    result = dict(peer="yade", version=f"YADE {yade.config.version}", particles=len(ids),
                  bonds=nbonds, steps=steps, threads=int(O.numThreads), wall_s=wall_s,
                  step_s=wall_s / steps if steps else float("nan"), chunk_steps=sizes,
                  chunk_wall_s=walls, chunk_cpu_s=cpus, setup_s=setup,
                  broken=out["broken_samples"][-1], kinetic_energy=energy,
                  bond_constants_error=error, **out)
    with open(out_path, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
