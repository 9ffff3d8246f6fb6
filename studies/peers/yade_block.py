"""YADE driver of the bonded-block benchmark (issue 7; see ``studies/peers``).

Run as ``yade -jN -n -x yade_block.py IN.npz OUT.json steps [repeats [rest|native]]``
(``-j`` OpenMP threads, ``-n`` no GUI, ``-x`` exit when done). IN.npz is
``studies.peers.block(n)``; the script only defines functions when imported
(as pytest's doctest collection does) and runs under YADE as ``__main__``.

The scene in YADE:

* Spheres of ``CohFrictMat`` with density rho, so that YADE's masses are
  m = rho 4/3 pi R^3 and its inertia 2/5 m R^2, as in viscobond.
* Bonds: ``Ig2_Sphere_Sphere_ScGeom6D``, ``Ip2_CohFrictMat_CohFrictMat_CohFrictPhys``
  (``setCohesionNow``, ``setCohesionOnNewContacts``) and
  ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment`` with the material's
  ``momentRotationLaw=True``. That law's own stiffnesses (kn = E R for equal
  spheres, ks = poisson kn, kr, ktw from alphaKr, alphaKtw) are not the
  beam's, so each interaction's ``phys.kn``, ``ks``, ``kr``, ``ktw`` are set
  to the beam values kn = E A / l, ks = G A / l, kr = E I / l,
  ktw = G J / l after it is created. Its normal force is kn times the
  overlap (0 at creation: the spheres touch), its shear force incremental
  with ks, and its moments, in YADE's default total form, kr and ktw times
  the bending and twist angles from the orientations at creation.
* The bonds are cohesive and never break: normalCohesion and shearCohesion
  are 1e30 Pa (YADE's strengths are these times R^2), friction angle 0.
* No collider: the engines are ForceResetter, InteractionLoop and
  NewtonIntegrator, and the bonds are made with ``utils.createInteraction``
  (an InsertionSortCollider's enlarged bounding boxes would add thousands of
  non-bond interactions). ``interactions`` in the output counts what YADE
  holds after the run: equal to the bond count.
* NewtonIntegrator with damping 0 and gravity 0; ``O.dt = 1e-7``. YADE's
  leapfrog keeps half-step velocities, as viscobond's does.
* The start ("rest", the default). YADE takes the velocities it is given
  for v(-1/2) and makes the shear increment of a step from the relative
  velocity, (v2 - v1)_t dt, not from positions; from the initial velocities
  the first step would thus stress every bond in shear by ks (v2 - v1)_t dt
  before anything has moved (viscobond's and LAMMPS's bonds are unstressed
  at the initial positions and, with F(0) = 0, all three follow the same
  positions). So the driver runs one step at rest (the interactions stop
  being fresh, which would reset their shear force), then sets the
  velocities and preloads each bond's shear force with ks (v2 - v1)_t dt,
  which the first timed step's increment cancels exactly. "native" skips
  this (0.5 % off in the kinetic energy of a 5^3 block after 50 steps).

The steps run in ``repeats`` chunks of ``O.run(chunk, True)``, each timed;
building the scene is timed apart (``setup_s``).
"""

import json
import sys
import time

#: Bond strengths [Pa]: far above any stress of the benchmark.
STRENGTH = 1e30


def build(scene, native=False):
    """Build the block in YADE's O from the arrays of ``studies.peers.block``.

    ``native`` gives the spheres their velocities at once. Otherwise (the
    default) one step runs at rest first, and the velocities are set after
    it, each bond's shear force preloaded with ks (v2 - v1)_t dt, so that
    the first step's shear increment leaves it zero (see the module
    docstring).
    """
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
    O.engines = [
        ForceResetter(),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D()],
                        [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True,
                                                                  setCohesionOnNewContacts=True)],
                        [Law2_ScGeom6D_CohFrictPhys_CohesionMoment()]),
        NewtonIntegrator(damping=0.0, gravity=(0, 0, 0)),
    ]
    O.dt = float(scene["dt"])
    kn, ks, kr, ktw = (float(scene[k]) for k in ("kn", "ks", "kr", "ktw"))
    for i, j in scene["pairs"]:
        inter = utils.createInteraction(int(i), int(j))
        phys = inter.phys
        phys.kn, phys.ks, phys.kr, phys.ktw = kn, ks, kr, ktw
    weak = sum(1 for inter in O.interactions if inter.phys.cohesionBroken
               or min(inter.phys.normalAdhesion, inter.phys.shearAdhesion) < 1e3)
    if weak:
        raise RuntimeError(f"{weak} YADE bonds are not cohesive (or not strong) after creation")
    velocities = [Vector3(*[float(c) for c in v]) for v in scene["velocities"]]
    if native:
        for i, v in zip(ids, velocities):
            O.bodies[i].state.vel = v
        return O
    # the start viscobond and LAMMPS make: bonds unstressed at the initial positions
    O.run(1, True)  # at rest: fresh interactions (their shear force reset) go stale
    for i, v in zip(ids, velocities):
        O.bodies[i].state.vel = v
    dt = O.dt
    for inter in O.interactions:
        n = inter.geom.normal
        rel = velocities[inter.id2] - velocities[inter.id1]
        # cancel the shear increment (v2 - v1)_t dt of the first step
        inter.phys.shearForce = (rel - n.dot(rel) * n) * (ks * dt)
    return O


def kinetic_energy(O):
    """sum 1/2 m v^2 + 1/2 I w^2 over YADE's bodies, with YADE's m and I [J]."""
    total = 0.0
    for b in O.bodies:
        s = b.state
        total += 0.5 * s.mass * s.vel.squaredNorm() + 0.5 * s.inertia[0] * s.angVel.squaredNorm()
    return total


def main(argv):
    import numpy as np
    import yade.config

    scene_path, out_path, steps = argv[0], argv[1], int(argv[2])
    repeats = int(argv[3]) if len(argv) > 3 else 1
    native = len(argv) > 4 and argv[4] == "native"
    scene = dict(np.load(scene_path))
    start = time.perf_counter()
    O = build(scene, native)
    first = O.iter
    setup = time.perf_counter() - start
    mass = O.bodies[0].state.mass
    if abs(mass / float(scene["mass"]) - 1) > 1e-12:
        raise RuntimeError(f"YADE's sphere mass {mass} is not the scene's {scene['mass']}")
    chunks = [steps // repeats + (k < steps % repeats) for k in range(repeats)]
    walls, cpus = [], []
    for chunk in chunks:
        start, cpu = time.perf_counter(), time.process_time()
        O.run(chunk, True)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    if O.iter - first != steps:
        raise RuntimeError(f"YADE ran {O.iter - first} steps, not {steps}")
    per_step = [w / c for w, c in zip(walls, chunks) if c]
    wall = float(np.median(per_step) * steps) if per_step else 0.0
    nbonds = len(scene["pairs"])
    interactions = len([i for i in O.interactions if i.isReal])
    broken = sum(1 for i in O.interactions if i.phys.cohesionBroken)
    result = dict(peer="yade", version=f"YADE {yade.config.version}", particles=len(O.bodies),
                  bonds=nbonds, interactions=interactions, broken=broken, steps=steps,
                  start="native" if native else "rest",
                  threads=int(O.numThreads), wall_s=wall, chunk_wall_s=walls,
                  chunk_cpu_s=cpus, setup_s=setup,
                  bond_updates_per_s=nbonds * steps / wall if wall > 0 else float("nan"),
                  kinetic_energy=kinetic_energy(O))
    with open(out_path, "w") as out:
        json.dump(result, out, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
