"""A bonded agglomerate crushed between two walls.

A random dense packing of polydisperse spheres inside a sphere is bonded
wherever two surfaces are closer than a small gap (Maxwell bonds with finite
strengths). It rests on a fixed bottom wall while the top wall moves down at
constant speed; unbonded contacts (between fragments, and with the walls)
follow Hertz-Mindlin. The script prints the force on the top wall and the
fraction of broken bonds against the nominal strain.
"""

import numpy as np

import viscobond as vb

RADIUS = 1e-3                 # mean sphere radius [m]
SIZE = 4.0                    # agglomerate radius / RADIUS
SPEED = 0.05                  # top wall speed [m/s]
STRAIN = 0.05                 # final nominal strain (wall travel / height)
MATERIAL = dict(young=1e8, poisson=0.3, viscosity=1e6, sigma_max=2e6, tau_max=2e6)


def build(seed=1):
    region = vb.packings.Sphere([0.0, 0.0, 0.0], SIZE * RADIUS)
    sizes = (np.array([0.8, 1.0, 1.2]) * RADIUS, [1, 2, 1])      # radii and their weights
    position, radius = vb.packings.random_dense(region, sizes, seed, fraction=0.5)
    particles = vb.Particles()
    particles.add(position=position, radius=radius, density=2500.0)
    bonds = vb.Bonds.from_gap(particles, 0.05 * RADIUS, radius_ratio=0.5, **MATERIAL)
    bottom = float(np.min(position[:, 2] - radius))
    top = float(np.max(position[:, 2] + radius))
    walls = vb.Walls()
    walls.add(point=[[0, 0, bottom], [0, 0, top]], normal=[[0, 0, 1], [0, 0, -1]],
              velocity=[[0, 0, 0], [0, 0, -SPEED]])
    scene = vb.Scene(particles, bonds, walls=walls, seed=seed)
    contact = vb.HertzMindlin(young=1e8, poisson=0.3, restitution=0.5, friction=0.5)
    scene.pipeline = vb.default_pipeline(
        scene, law=vb.Maxwell(relaxation="exponential"), contact=contact, damping=0.2,
        recorders=[vb.Recorder(vb.every(200), "walls.force", "walls.point", "intact")])
    return scene, top - bottom


def main():
    scene, height = build()
    # contacts are not part of the estimate: take a quarter of it
    dt = 0.25 * vb.critical_timestep(scene)
    print(f"{len(scene.particles)} particles, {len(scene.bonds)} bonds, dt = {dt:.3g} s")
    ds = scene.run(until=STRAIN * height / SPEED, dt=dt)
    gap = ds.wall_point.isel(wall=1, xyz=2) - ds.wall_point.isel(wall=0, xyz=2)
    strain = (gap[0] - gap).values / height
    force = ds.wall_force.isel(wall=1, xyz=2).values          # on the top wall [N]
    broken = vb.analysis.broken_fraction(ds).values
    print(f"{'strain':>8} {'top force [N]':>14} {'broken':>8}")
    for k in np.linspace(0, len(strain) - 1, 7).astype(int):
        print(f"{strain[k]:8.4f} {force[k]:14.4g} {broken[k]:8.3f}")
    peak = int(np.argmax(force))
    print(f"peak force {force[peak]:.4g} N at strain {strain[peak]:.4f}; "
          f"broken fraction at the end {broken[-1]:.3f}")
    return force, broken


if __name__ == "__main__":
    main()
