"""default_pipeline: the usual order of systems for a bonded scene."""

from __future__ import annotations


def default_pipeline(scene, law=None, breakage=True, damping=0.0, gravity=None, loads=(),
                     recorders=()):
    """The standard pipeline for a bonded scene, as a list to edit or use::

        BondKinematics, BondForce(law), [BondBreakage], [Gravity], *loads,
        [LocalDamping], *recorders, Leapfrog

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

    Examples
    --------
    >>> from engine import Scene
    >>> default_pipeline(Scene(), breakage=False)
    [BondKinematics(), BondForce(Maxwell(relaxation='explicit', relax_moments=False)), Leapfrog()]
    """
    from systems import (BondBreakage, BondForce, BondKinematics, Gravity, Leapfrog,
                         LocalDamping)
    from systems.bond_laws import Maxwell

    pipeline = [BondKinematics(), BondForce(Maxwell() if law is None else law)]
    if breakage:
        pipeline.append(BondBreakage())
    if gravity is not None:
        pipeline.append(Gravity(gravity))
    pipeline += list(loads)
    if damping:
        pipeline.append(LocalDamping(damping))
    pipeline += list(recorders)
    pipeline.append(Leapfrog())
    return pipeline
