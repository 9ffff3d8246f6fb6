"""A bonded agglomerate shot at a wall, and the fragments it breaks into.

A random dense packing of spheres inside a sphere, bonded wherever two
surfaces are closer than a small gap (Maxwell bonds with finite strengths),
flies at SPEED towards a fixed wall. Hertz-Mindlin contacts act between
unbonded spheres (fragments) and with the wall. The script reports the
broken-bond fraction and the fragment sizes (connected components over the
intact bonds) after the impact, and the linear momentum along the wall
normal before and after: it changes only through the wall, so it is constant
once every fragment has left it.
"""

import numpy as np

import viscobond as vb

RADIUS = 1e-3                 # sphere radius [m]
SIZE = 4.0                    # agglomerate radius / RADIUS
SPEED = 2.0                   # impact speed [m/s]
DURATION = 1.5e-3             # simulated time [s]
MATERIAL = dict(young=1e8, poisson=0.3, viscosity=1e6, sigma_max=2e6, tau_max=2e6)


def build(seed=1):
    region = vb.packings.Sphere([0.0, 0.0, 0.0], SIZE * RADIUS)
    sizes = (np.array([0.8, 1.0, 1.2]) * RADIUS, [1, 2, 1])      # radii and their weights
    position, radius = vb.packings.random_dense(region, sizes, seed, fraction=0.5)
    particles = vb.Particles()
    particles.add(position=position, radius=radius, density=2500.0,
                  velocity=np.tile([0.0, 0.0, -SPEED], (len(radius), 1)))
    bonds = vb.Bonds.from_gap(particles, 0.05 * RADIUS, radius_ratio=0.5, **MATERIAL)
    walls = vb.Walls()                 # the wall just below the lowest sphere
    walls.add(point=[0.0, 0.0, float(np.min(position[:, 2] - radius)) - 0.1 * RADIUS],
              normal=[0.0, 0.0, 1.0])
    scene = vb.Scene(particles, bonds, walls=walls, seed=seed)
    contact = vb.HertzMindlin(young=1e8, poisson=0.3, restitution=0.5, friction=0.5)
    scene.pipeline = vb.default_pipeline(
        scene, law=vb.Maxwell(relaxation="exponential"), contact=contact,
        recorders=[vb.Recorder(vb.every(100), "position", "velocity", "intact")])
    return scene


def main():
    scene = build()
    dt = 0.25 * vb.critical_timestep(scene)
    print(f"{len(scene.particles)} particles, {len(scene.bonds)} bonds, dt = {dt:.3g} s")
    ds = scene.run(until=DURATION, dt=dt)
    broken = vb.analysis.broken_fraction(ds).values
    sizes = vb.analysis.fragment_sizes(ds, scene.bonds).values
    final = sizes[-1][sizes[-1] > 0]
    momentum = vb.analysis.linear_momentum(ds, scene.particles).isel(xyz=2).values
    print(f"broken fraction {broken[-1]:.3f}; {len(final)} fragments, sizes {final.tolist()}")
    print(f"momentum along z [kg m/s]: before {momentum[0]:.6g}, at the last two samples "
          f"{momentum[-2]:.6g} and {momentum[-1]:.6g}")
    return broken[-1], final, momentum


if __name__ == "__main__":
    main()
