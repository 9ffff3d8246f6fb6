"""YADE driver of the cantilever chain (see ``studies.peers.chain``).

Run as ``yade -j1 -n -x yade_chain.py IN.npz OUT.json steps [repeats]``. IN.npz
is ``studies.peers.chain()``; the script only defines functions when imported
and runs under YADE as ``__main__``.

The scene in YADE, built as the block's (yade_block.py):

* Spheres of ``CohFrictMat`` with density rho (YADE's m and 2/5 m R^2 are
  viscobond's); sphere ``clamped`` has ``blockedDOFs = "xyzXYZ"``.
* Bonds made with ``utils.createInteraction`` (no collider), the law
  ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment`` with ``momentRotationLaw``,
  each interaction's ``kn``, ``ks``, ``kr``, ``ktw`` set to the scene's
  beam values of the bond's surface length (E A / L_init, ...: viscobond's
  elastic bond), strengths 1e30 Pa (no breakage), friction angle 0. The
  spheres touch, so the bonds start unstressed and at rest.
* The end load as a permanent force (``O.forces.setPermF``), which YADE adds
  to the force its NewtonIntegrator damps.
* ``NewtonIntegrator(damping=...)``: Cundall's local damping, the definition
  viscobond's LocalDamping copies (per component, F (1 - c sign(F (v + F dt /
  (2 m))))); gravity 0. dt = 1e-7 s.
* The start. viscobond's leapfrog begins with a half kick, v(1/2) = F(0) dt
  / (2 m), as velocity Verlet does; YADE takes the velocities it holds for
  v(-1/2) and kicks by F(0) dt / m (an undamped chain then ends 3e-4 off in
  the tip deflection). So, as in yade_block.py, one step runs at rest and
  without the load (the interactions go stale, so YADE no longer resets
  their shear force), the tip gets v(-1/2) = -P dt / (2 m), each bond's
  shear force is preloaded with ks (v2 - v1)_t dt, which the first timed
  step's velocity-based shear increment cancels, and the load is put on.

The steps run in ``repeats`` timed chunks of ``O.run(chunk, True)``; the
result holds the tip's position and its displacement along the load after
them.
"""

import json
import os
import sys

#: Bond strengths [Pa]: far above any stress of the chain.
STRENGTH = 1e30


def build(scene):
    """Build the chain in YADE's O from the arrays of ``studies.peers.chain``."""
    from yade import O, utils
    from yade.wrapper import (CohFrictMat, ForceResetter, Ig2_Sphere_Sphere_ScGeom6D,
                              Ip2_CohFrictMat_CohFrictMat_CohFrictPhys, InteractionLoop,
                              Law2_ScGeom6D_CohFrictPhys_CohesionMoment, NewtonIntegrator)
    from yade.minieigenHP import Vector3

    O.reset()
    material = O.materials.append(CohFrictMat(
        young=float(scene["young"]), poisson=float(scene["poisson"]),
        density=float(scene["density"]), frictionAngle=0.0, isCohesive=True,
        normalCohesion=STRENGTH, shearCohesion=STRENGTH, momentRotationLaw=True))
    radius = float(scene["radius"])
    ids = O.bodies.append([utils.sphere([float(c) for c in x], radius, material=material)
                           for x in scene["positions"]])
    O.bodies[ids[int(scene["clamped"])]].state.blockedDOFs = "xyzXYZ"
    O.engines = [
        ForceResetter(),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D()],
                        [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True,
                                                                  setCohesionOnNewContacts=True)],
                        [Law2_ScGeom6D_CohFrictPhys_CohesionMoment()]),
        NewtonIntegrator(damping=float(scene["damping"]), gravity=(0, 0, 0)),
    ]
    O.dt = float(scene["dt"])
    kn, ks, kr, ktw = (float(scene[k]) for k in ("kn", "ks", "kr", "ktw"))
    for i, j in scene["pairs"]:
        inter = utils.createInteraction(int(i), int(j))
        phys = inter.phys
        phys.kn, phys.ks, phys.kr, phys.ktw = kn, ks, kr, ktw
        phys.unp = inter.geom.penetrationDepth  # the normal force's zero: the distance now
    # the start viscobond and LAMMPS make (see the module docstring)
    O.run(1, True)  # at rest: fresh interactions (their shear force reset) go stale
    tip = O.bodies[ids[int(scene["tip"])]].state
    load = Vector3(*(float(c) for c in scene["load"]))
    tip.vel = -load * (0.5 * O.dt / tip.mass)
    for inter in O.interactions:
        n = inter.geom.normal
        rel = O.bodies[inter.id2].state.vel - O.bodies[inter.id1].state.vel
        # cancel the shear increment (v2 - v1)_t dt of the first step
        inter.phys.shearForce = (rel - n.dot(rel) * n) * (ks * O.dt)
    O.forces.setPermF(ids[int(scene["tip"])], load)
    return O


def main(argv):
    import time

    import numpy as np
    import yade.config

    sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
    import common

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    repeats = int(argv[3]) if len(argv) > 3 else 1
    scene = dict(np.load(scene_path))
    start = time.perf_counter()
    O = build(scene)
    first = O.iter
    setup = time.perf_counter() - start
    tip = int(scene["tip"])
    sizes = common.chunks(steps, repeats)
    walls, cpus = common.timed(lambda n: O.run(n, True), sizes)
    if O.iter - first != steps:
        raise RuntimeError(f"YADE ran {O.iter - first} steps, not {steps}")
    wall = common.median_wall(walls, sizes, steps)
    x = np.array(O.bodies[tip].state.pos)
    load = scene["load"] / np.linalg.norm(scene["load"])
    result = dict(peer="yade", version=f"YADE {yade.config.version}", particles=len(O.bodies),
                  bonds=len(scene["pairs"]), interactions=len([i for i in O.interactions
                                                               if i.isReal]),
                  steps=steps, threads=int(O.numThreads), damping=float(scene["damping"]),
                  wall_s=wall, step_s=wall / steps if steps else float("nan"),
                  chunk_steps=sizes, chunk_wall_s=walls, chunk_cpu_s=cpus, setup_s=setup,
                  tip_position=x.tolist(),
                  tip_deflection=float((x - scene["positions"][tip]) @ load))
    with open(out_path, "w") as out:
        json.dump(result, out, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
