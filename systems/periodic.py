"""PeriodicLeapfrog: the integrator of a periodic cell and its motion;
CellStress: the cell's Love-Weber stress."""

from __future__ import annotations

import numpy as np

from viscobond.engine.system import System
from viscobond.systems.kernels.bond_kinematics import NO_CELL
from viscobond.systems.kernels.periodic import love_weber, periodic_leapfrog_step
from viscobond.systems.leapfrog import Leapfrog

_NO_IMAGE = NO_CELL[1]
_NO_INDEX = np.zeros(0, dtype=np.int64)


def widths(matrix) -> np.ndarray:
    """The cell's thickness across each pair of faces [m] (3,): the
    distance between the faces s_d = 0 and s_d = 1, 1 / |row d of H^-1|."""
    return 1.0 / np.linalg.norm(np.linalg.inv(matrix), axis=1)


def check_width(cell, reach, where) -> None:
    """ValueError unless the cell is more than twice ``reach`` [m] thick
    across every periodic axis: the minimum image then holds at most one
    image of a pair within reach."""
    w = widths(cell.matrix[0])
    for d in np.flatnonzero(cell.periodic[0]):
        if not w[d] > 2 * reach:
            raise ValueError(f"{where}: the periodic cell is {w[d]!r} m thick across axis "
                             f"{'xyz'[d]}, not more than twice the interaction range "
                             f"{reach!r} m (2 max radius + skin); make the cell larger")


def images(table):
    """The ``image`` column of a bonds or contacts table (or view) that has
    rows, allocated at 0 if unused (an (0, 3) array for an empty table)."""
    return table.image if len(table) else _NO_IMAGE


class PeriodicLeapfrog(Leapfrog):
    """The leapfrog integrator in a periodic cell (:class:`components.cell.Cell`):
    it takes Leapfrog's place (:func:`engine.default_pipeline` puts it there
    when the scene has a cell), carries the homogeneous deformation in the
    particles' velocities (YADE's ``homoDeform``, velocity mode, second
    order) and advances the cell::

        v += kick L_a v + (L - L_a) x        (each free particle, before its kick)
        leapfrog: v += F / m kick, x += v dt (and the rotations)
        Hdot = L H,   H <- H + dt Hdot,   L_a <- L

    L is ``cell.velocity_gradient`` (prescribed, or a Servo's), L_a
    (``cell.applied_gradient``) the gradient the velocities already carry
    and kick = (last_dt + dt) / 2. The first term is the acceleration of
    the affine field, d(L x)/dt = L v, the second the jump of the field
    where L changed (when it is first set, or by a servo), so a lattice
    moving affinely keeps x_{n+1} = (I + dt L) x_n, the rule of H: bonds and
    contacts across the boundary (x_j + H k - x_i) stretch exactly as those
    inside, to round-off. ``cell.velocity`` (Hdot of the step) is what the
    kinematics of the next step add to the velocity of an image, v_j + Hdot k.

    The velocities are the particles' full velocities, the affine part
    included (LocalDamping damps it too: leave damping out of a deforming
    cell, or expect it to resist the deformation). Fixed particles
    (``fixed_translation``) keep their velocities. The affine motion is
    exact for a constant dt, to first order when dt varies.

    >>> PeriodicLeapfrog()
    PeriodicLeapfrog()
    """

    requires = ("particles", "cell")
    reads = (*Leapfrog.reads, "cell.velocity_gradient")
    writes = (*Leapfrog.writes, "cell.matrix", "cell.applied_gradient", "cell.velocity")

    def start(self, scene, plan):
        for s in plan.active:
            law = getattr(s, "law", None)
            if law is not None and "bonds.distance_init" in getattr(law, "reads", ()):
                raise ValueError(f"PeriodicLeapfrog: {law!r} measures the bonds' stretch from "
                                 f"the particles' positions, not across the periodic "
                                 f"boundary; use Maxwell or Burgers in a periodic scene "
                                 f"(Maxwell with viscosity inf bonds is elastic)")

    def step_kernel(self, view):
        _, args = super().step_kernel(view)
        c = view.cell
        return periodic_leapfrog_step, (*args, c.matrix, c.velocity_gradient,
                                        c.applied_gradient, c.velocity)


class CellStress(System):
    """The Love-Weber mean stress of the periodic cell into ``cell.stress``
    [Pa], tension positive:

        sigma = (1 / V) sum_c f_c (x) l_c,      V = det H,

    over the intact bonds (f_c = F_n + F_t, the bond's action on its
    particle i) and the particle contacts (f_c = ``contacts.force``, on
    particle i), l_c = x_j + H k - x_i their branch vector at the minimum
    image. It runs only when something reads the stress (a Servo with
    ``cell=``, a Recorder of ``cell.stress``); place it after the forces.

    >>> CellStress()
    CellStress()
    """

    requires = ("particles", "cell")
    writes = ("cell.stress",)
    on_demand = True

    def skip_reason(self, tables):
        reads = ["particles.position", "cell.matrix"]
        if "bonds" in tables and len(tables["bonds"]):
            reads += ["bonds.i", "bonds.j", "bonds.image", "bonds.intact", "bonds.force_normal",
                      "bonds.force_tangential"]
        if "contacts" in tables:
            reads += ["contacts.i", "contacts.j", "contacts.image", "contacts.force"]
        self.reads = tuple(reads)
        return super().skip_reason(tables)

    def run(self, view):
        p, c = view.particles, view.cell
        if "bonds.i" in self.reads:
            b = view.bonds
            bonds = (b.i, b.j, images(b), b.intact, b.force_normal, b.force_tangential)
        else:
            bonds = (_NO_INDEX, _NO_INDEX, _NO_IMAGE, np.zeros(0, np.bool_), np.zeros((0, 3)),
                     np.zeros((0, 3)))
        if "contacts.i" in self.reads and len(view.contacts):
            k = view.contacts
            contacts = (k.i, k.j, k.image, k.force)
        else:
            contacts = (_NO_INDEX, _NO_INDEX, _NO_IMAGE, np.zeros((0, 3)))
        love_weber(p.position, c.matrix[0], *bonds, *contacts, c.stress[0])
