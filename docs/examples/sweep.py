"""A sweep: the Maxwell relaxation updates against the time step, on Dask.

One case is a bonded pair stretched at constant rate (both spheres
prescribed, as in compare_laws.py) with a Maxwell bond; it returns the
largest error of the bond force against the closed form
F = C V (1 - exp(-t / tau)). The grid crosses the relaxation update with
the number of steps per relaxation time; vb.sweep runs the six cases on an
embedded Dask LocalCluster and stacks their results along ``case``, the
parameters as coordinates. "explicit" is first order (the error halves with
dt), "exponential" exact to round-off for a velocity constant over the step,
"trapezoidal" second order.
"""

import sys

import numpy as np
import xarray as xr

import viscobond as vb

TAU = 1e-3                            # relaxation time eta / E [s]
END = 4.0                             # run to END * TAU
GRID = {"relaxation": ["explicit", "exponential", "trapezoidal"], "steps_per_tau": [20, 40]}


def build(relaxation, steps_per_tau):
    """One case: the stretched pair with Maxwell(relaxation); its errors."""
    held = dict(prescribed_velocity=[0.0, 0.0, 0.0], prescribed_angular_velocity=[0.0, 0.0, 0.0])
    particles = vb.Particles()
    particles.add(position=[[0.0, 0.0, 0.0], [2e-3, 0.0, 0.0]], radius=1e-3, density=2500.0,
                  **held)
    bonds = vb.Bonds.from_pairs(particles, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3,
                                viscosity=1e8 * TAU)
    speed = 1e-2 * bonds.length_init[0] / (END * TAU)
    particles.velocity[1] = (speed, 0.0, 0.0)
    scene = vb.Scene(particles, bonds, seed=0)
    scene.pipeline = vb.default_pipeline(
        scene, law=vb.Maxwell(relaxation=relaxation), breakage=False,
        recorders=[vb.Recorder(vb.every(1), "force_normal")])
    ds = scene.run(steps=int(END * steps_per_tau), dt=TAU / steps_per_tau, progress=False)
    damper = 1e8 * TAU * np.pi * bonds.radius[0] ** 2 / bonds.length_init[0]     # C [N s/m]
    exact = damper * speed * -np.expm1(-ds.time.values / TAU)
    force = ds.force_normal.isel(bond=0, xyz=0).values
    return xr.Dataset({"max_error": np.max(np.abs(force - exact)) / np.max(exact),
                       "final_force": force[-1]})


def main(out="sweep-out", workers=1):
    result = vb.sweep(build, GRID, out=out, workers=workers, progress=False)
    ds = result.dataset
    print(f"{'relaxation':<12} {'steps/tau':>9} {'max error':>10}")
    for k in range(ds.sizes["case"]):
        case = ds.isel(case=k)
        print(f"{str(case.relaxation.values):<12} {int(case.steps_per_tau):9d} "
              f"{float(case.max_error):10.3e}")
    return result


if __name__ == "__main__":     # the guard is needed: Dask starts worker processes
    main(*sys.argv[1:2])
