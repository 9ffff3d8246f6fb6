"""default_pipeline: the usual order of systems for a scene."""

from __future__ import annotations


def default_pipeline(scene, law=None, breakage=True, damping=0.0, gravity=None, loads=(),
                     recorders=(), contact=None, skin=None, servos=()):
    """The standard pipeline, as a list to edit or use::

        [NeighbourSearch, ContactForce(contact)], BondKinematics, BondForce(law),
        [BondBreakage], [Gravity], *loads, [CellStress], *servos, [LocalDamping],
        *recorders, Leapfrog or PeriodicLeapfrog, [WallMotion], [MeshMotion]

    A scene with a periodic cell (a ``cell`` table,
    :class:`components.cell.Cell`) gets PeriodicLeapfrog, which advances
    the cell, in Leapfrog's place, and CellStress (its Love-Weber stress,
    run only when a servo or a recorder reads it).

    Parameters
    ----------
    scene : Scene
        The scene the pipeline is for. Systems it has no use for are dropped
        by the pipeline check (and shown so in ``scene.plan()``).
    law : bond law, default ``Maxwell()``
    breakage : bool
        False leaves BondBreakage out of the pipeline altogether.
    damping : float
        Cundall's local damping coefficient; 0 (default) leaves it out.
    gravity : 3-vector, optional
    loads : systems adding external forces (e.g. PointLoad)
    recorders : Recorder systems; they sit after the forces and before the
        integrator, so a sample holds positions and forces of one instant.
    contact : contact law, optional
        HertzMindlin or LinearSpringDashpot for unbonded contacts (particles,
        walls and meshes); None leaves the neighbour search and contacts out.
    skin : float, optional
        Verlet skin [m] of the neighbour search (default: a fifth of the
        smallest particle radius).
    servos : :class:`systems.servo.Servo` systems; the WallMotion or
        MeshMotion of the walls or meshes they drive is kept in the plan
        (``driven=True``) even when nothing moves at the start.

    Examples
    --------
    >>> from viscobond.engine import Scene
    >>> default_pipeline(Scene(), breakage=False)
    [BondKinematics(), BondForce(Maxwell(relaxation='explicit', relax_moments=False)), Leapfrog()]
    """
    from viscobond.engine.pipeline import flag
    from viscobond.systems import (BondBreakage, BondForce, BondKinematics, ContactForce, Gravity,
                                   Leapfrog, LocalDamping, NeighbourSearch, WallMotion)
    from viscobond.systems.contact_force import MeshMotion
    from viscobond.systems.periodic import CellStress, PeriodicLeapfrog

    pipeline = []
    if contact is not None:
        if skin is None:
            radii = scene.tables["particles"].radius if "particles" in scene.tables else []
            skin = 0.2 * min(radii) if len(radii) else 1e-3
        pipeline += [NeighbourSearch(skin), ContactForce(contact)]
    pipeline += [BondKinematics(), BondForce(law)]  # law None: BondForce's default
    if flag("default_pipeline.breakage", breakage):
        pipeline.append(BondBreakage())
    if gravity is not None:
        pipeline.append(Gravity(gravity))
    pipeline += list(loads)
    periodic = "cell" in scene.tables
    if periodic:
        pipeline.append(CellStress())
    servos = list(servos)
    pipeline += servos
    if damping:
        pipeline.append(LocalDamping(damping))
    pipeline += list(recorders)
    pipeline.append(PeriodicLeapfrog() if periodic else Leapfrog())
    driven = {getattr(s, "table", None) for s in servos}
    if "walls" in scene.tables:
        pipeline.append(WallMotion(driven="walls" in driven))
    if "meshes" in scene.tables:
        pipeline.append(MeshMotion(driven="meshes" in driven))
    return pipeline
