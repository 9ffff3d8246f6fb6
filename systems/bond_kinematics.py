"""BondKinematics: relative motion of bonded particles and the bond-frame rotation."""

from __future__ import annotations

from engine.system import System
from systems.kernels.bond_kinematics import bond_kinematics


class BondKinematics(System):
    """For every intact bond, the kinematics of the step that led to the
    current state (SPEC.md, "Kinematics" and "The rotation T"):

    - normal n = r_c / |r_c| and bond length L_b,
    - increments from the half-step velocities: with
      v_rel = v_j - v_i - ((w_i + w_j) x r_c) / 2 and w_rel = w_i - w_j,
      dd_n = n (n . v_rel) dt, dd_t = v_rel dt - dd_n,
      dphi_n = n (n . w_rel) dt, dphi_t = w_rel dt - dphi_n,
    - T: Rodrigues' rotation taking the previous normal onto n, followed by a
      rotation about n by the mean axial spin n . (w_i + w_j) dt / 2.

    At step 0 no motion has happened yet: the increments are zero and T = I.
    """

    requires = ("particles", "bonds")
    reads = ("particles.position", "particles.velocity", "particles.angular_velocity",
             "particles.radius", "bonds.i", "bonds.j", "bonds.radius", "bonds.intact")
    writes = ("bonds.normal", "bonds.length", "bonds.frame_rotation", "bonds.increment_normal",
              "bonds.increment_tangential", "bonds.increment_twist", "bonds.increment_bend")

    def run(self, view):
        p, b = view.particles, view.bonds
        bond_kinematics(p.position, p.velocity, p.angular_velocity, p.radius, b.i, b.j, b.radius,
                        b.intact, b.normal, b.length, b.frame_rotation, b.increment_normal,
                        b.increment_tangential, b.increment_twist, b.increment_bend,
                        view.last_dt)
