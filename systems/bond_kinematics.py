"""BondKinematics: relative motion of bonded particles and the bond-frame rotation."""

from __future__ import annotations

from viscobond.engine.system import System
from viscobond.systems.kernels.bond_kinematics import bond_kinematics, periodic_bond_kinematics


class BondKinematics(System):
    """For every intact bond, the kinematics of the step that led to the
    current state (SPEC.md, "Kinematics" and "The rotation T"):

    - normal n = r_c / |r_c| and bond length L_b,
    - increments from the half-step velocities, SPEC's
      v_rel = v_j - v_i - ((w_i + w_j) x r_c) / 2 and w_rel = w_i - w_j times
      dt, split into normal and tangential parts,
    - T: the exact rotation that carries the stored vectors with the bond.

    SPEC asks that the increments equal the motion that actually happened
    over the step. The kernel therefore evaluates them where the half-step
    velocities act, in the mid-step geometry, and with the mean rotation of
    the spheres taken as a finite rotation (Cayley form), then turns them
    onto the current n; T is the spheres' mean rotation corrected onto n.
    Rigid motions then give increments of round-off and carry the stored
    vectors exactly, for any step; to first order in dt this is SPEC's
    formula. (The literal formula, split about the end-of-step normal, lets a
    spinning bond creep in tension by |r_c| (w dt)^2 / 2 per step, a
    first-order drift that shows as an energy gain.) The kernel's docstring
    has the formulas.

    At step 0 no motion has happened yet: the increments are zero and T = I.

    In a scene with a periodic cell (:class:`components.cell.Cell`) particle
    j of a bond is taken at its image x_j + H k, moving at v_j + Hdot k
    (k = ``bonds.image``); the fused BondStep does the same.
    """

    requires = ("particles", "bonds")
    reads = ("particles.position", "particles.velocity", "particles.angular_velocity",
             "particles.radius", "bonds.i", "bonds.j", "bonds.radius", "bonds.intact")
    writes = ("bonds.normal", "bonds.length", "bonds.frame_rotation", "bonds.increment_normal",
              "bonds.increment_tangential", "bonds.increment_twist", "bonds.increment_bend")

    periodic = False  # (instances pickled before the option existed)

    def skip_reason(self, tables):
        self.periodic = "cell" in tables
        self.reads = type(self).reads + (("cell.matrix", "cell.velocity", "bonds.image")
                                         if self.periodic else ())
        return super().skip_reason(tables)

    def fuse(self, following):
        from viscobond.systems.bond_force import BondForce
        from viscobond.systems.bond_step import BondStep

        if isinstance(following, BondForce) and BondStep.fusable(self, following):
            return BondStep(self, following)
        return None

    def run(self, view):
        p, b = view.particles, view.bonds
        if self.periodic:
            c = view.cell
            periodic_bond_kinematics(
                p.position, p.velocity, p.angular_velocity, p.radius, b.i, b.j, b.radius,
                b.intact, c.matrix[0], c.velocity[0], b.image, b.normal, b.length,
                b.frame_rotation, b.increment_normal, b.increment_tangential,
                b.increment_twist, b.increment_bend, view.last_dt)
            return
        bond_kinematics(p.position, p.velocity, p.angular_velocity, p.radius, b.i, b.j, b.radius,
                        b.intact, b.normal, b.length, b.frame_rotation, b.increment_normal,
                        b.increment_tangential, b.increment_twist, b.increment_bend,
                        view.last_dt)
