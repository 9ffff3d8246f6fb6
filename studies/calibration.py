"""Calibration: bond parameters fitted so that a simulated laboratory test
(creep, relaxation or DMA, :mod:`studies.characterisation`) matches a
target curve, measured or synthetic.

The fit
-------
Parameters theta (moduli, viscosities) are fitted as p = log theta, with
bounds, by ``scipy.optimize.least_squares`` (trust-region reflective) on
the residuals

    r_j = (y_sim(x_j; theta) - y_j) / s_j

over the target's samples x_j (times, or frequencies): ``error=
"relative"`` (the default; s_j = |y_j|, samples with y_j = 0 left out,
the model of a noise proportional to the signal), or ``"absolute"`` (s_j
the root mean square of the variable, the model of a constant noise). A
simulation on its own time grid is interpolated linearly onto the target's
(give it a ``samples`` fine enough); a DMA runs at the target's
frequencies. Several variables (DMA: E' and E'') are stacked.

The Jacobian is by forward differences in p (step ``step``, backward at an
upper bound): its n columns are n independent simulations, run in parallel
as one :func:`studies.sweep.sweep` of n cases on Dask distributed (an
embedded LocalCluster by default, ``scheduler=`` an address or a Client
for a cluster, ``scheduler="serial"`` in this process). Every simulation
is cached by its parameters' key (:func:`studies.sweep.case_key`; on Dask
also on disk, as the sweep's case files in ``out``, so a rerun on the same
folder skips them).

Uncertainty
-----------
At the solution, with J the Jacobian of r in p, m residuals and n
parameters, s^2 = sum r^2 / (m - n) and cov(p) = s^2 (J^T J)^-1; to first
order theta_k = e^{p_k} has the standard deviation theta_k sqrt(cov(p)_kk)
(``uncertainty``) and the correlations of p. It is honest where the noise
is independent between samples and the model fits (then the true values
lie within 2 sigma about 95 % of the time).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from viscobond.studies import characterisation as ch
from viscobond.studies.sweep import case_key

#: Per test: the characterisation function's name, the target's
#: coordinate, and the variables compared.
TESTS = {"creep": ("creep", "time", ("strain",)),
         "relaxation": ("relaxation", "time", ("stress",)),
         "dma": ("dma", "frequency", ("storage", "loss"))}


def read_target(path, test):
    """The target Dataset of ``test`` from a NetCDF file, or from a CSV file
    with a header naming the coordinate and the variables (``time,strain``;
    ``time,stress``; ``frequency,storage,loss``; other columns ignored)."""
    coordinate, variables = TESTS[_test(test)][1:]
    if str(path).lower().endswith(".csv"):
        data = np.genfromtxt(path, delimiter=",", names=True)
        names = data.dtype.names or ()
        missing = [n for n in (coordinate, *variables) if n not in names]
        if missing:
            raise ValueError(f"target {path}: the CSV header has no column {missing[0]!r} "
                             f"(a {test} target needs {coordinate}, {', '.join(variables)})")
        return xr.Dataset({v: (coordinate, np.atleast_1d(data[v])) for v in variables},
                          coords={coordinate: np.atleast_1d(data[coordinate])})
    return xr.load_dataset(path)


def _test(test):
    if test not in TESTS:
        raise ValueError(f"calibrate: test must be one of {', '.join(map(repr, TESTS))}, "
                         f"got {test!r}")
    return test


def _bounds(parameters):
    if not isinstance(parameters, dict) or not parameters:
        raise ValueError(f"calibrate: parameters must be a non-empty dict name -> (lo, hi), "
                         f"got {parameters!r}")
    out = {}
    for name, pair in parameters.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"calibrate: parameters[{name!r}] must be (lo, hi), got "
                             f"{pair!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"calibrate: parameters[{name!r}] must be finite bounds "
                             f"0 < lo < hi, got {pair!r}")
        out[name] = (lo, hi)
    return out


def _check_target(target, test):
    coordinate, variables = TESTS[test][1:]
    if not isinstance(target, xr.Dataset):
        raise ValueError(f"calibrate: target must be an xarray Dataset, got "
                         f"{type(target).__name__}")
    for name in (coordinate, *variables):
        if name not in target.variables:
            raise ValueError(f"calibrate: the {test} target has no {name!r} (it needs "
                             f"{coordinate} and {', '.join(variables)})")
    x = target[coordinate].values
    if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"calibrate: target {coordinate} must be one finite axis of >= 2 "
                         f"samples")
    for name in variables:
        if target[name].dims != (coordinate,) or not np.all(np.isfinite(target[name].values)):
            raise ValueError(f"calibrate: target {name} must be finite along {coordinate}")


class Simulation:
    """One case: ``build(**params)`` (a :class:`studies.characterisation.Specimen`)
    put through ``test`` with ``options``; returns its Dataset. Picklable
    (a sweep's build)."""

    def __init__(self, build, test, options):
        self.build, self.test, self.options = build, test, dict(options)

    def __call__(self, **params):
        specimen = self.build(**params)
        return getattr(ch, TESTS[self.test][0])(specimen, **self.options)


def _options(test, target, options):
    """The test's options, defaults from the target: the duration of a time
    curve (its last time), the frequencies of a DMA."""
    options = dict(options)
    if test == "dma":
        options.setdefault("frequencies", target.frequency.values)
    else:
        options.setdefault("duration", float(target.time.values.max()))
    return options


def _on_target(ds, target, test):
    """The simulated variables on the target's samples (m,) per variable."""
    coordinate, variables = TESTS[test][1:]
    x = target[coordinate].values
    sim = ds[coordinate].values
    if test == "dma":
        if sim.shape != x.shape or not np.allclose(sim, x, rtol=1e-12, atol=0):
            raise ValueError("calibrate: the DMA ran at other frequencies than the target's")
        return [ds[v].values for v in variables]
    if x.min() < sim.min() or x.max() > sim.max() * (1 + 1e-12):
        raise ValueError(f"calibrate: the target's times {x.min():g} .. {x.max():g} s are "
                         f"outside the simulated {sim.min():g} .. {sim.max():g} s")
    return [np.interp(x, sim, ds[v].values) for v in variables]


class _Evaluator:
    """Runs (and caches) simulations for parameter sets, serially or as
    sweeps on a Dask client, with a progress bar over simulations."""

    def __init__(self, simulation, scheduler, workers, threads, out, progress):
        from tqdm.auto import tqdm

        self.simulation, self.scheduler = simulation, scheduler
        self.workers, self.threads = workers, threads
        self.out = out
        self.cache, self.order = {}, []
        self.ran = 0  # simulations run (the others came from the case files of ``out``)
        self.bar = tqdm(unit="sim", desc="calibrate", file=sys.stderr,
                        disable=None if progress is None else not progress)
        self.client = None
        if scheduler != "serial":
            from viscobond.studies.sweep import _client

            self._context = _client(scheduler, workers, threads)
            self.client = self._context.__enter__()

    def close(self):
        self.bar.close()
        if self.client is not None:
            self._context.__exit__(None, None, None)
            self.client = None

    def __call__(self, cases):
        """The Datasets of the parameter dicts ``cases`` (run what is not cached)."""
        keys = [case_key(c) for c in cases]
        todo = [(k, c) for k, c in dict(zip(keys, cases)).items() if k not in self.cache]
        if todo and self.client is None:
            for key, params in todo:
                self._store(key, params, self.simulation(**params), True)
        elif todo:
            from viscobond.studies.sweep import sweep

            result = sweep(self.simulation, [c for _, c in todo], out=self.out,
                           scheduler=self.client, threads=self.threads, progress=False,
                           echo=False)
            for (key, params), record in zip(todo, result.cases):
                if record.status == "error":
                    raise RuntimeError(f"calibrate: the simulation of {params} failed: "
                                       f"{record.error}")
                ds = xr.load_dataset(record.path).squeeze("case", drop=True)
                self._store(key, params, ds.drop_vars(list(params), errors="ignore"),
                            record.status == "done")
        return [self.cache[k][1] for k in keys]

    def _store(self, key, params, ds, ran):
        self.cache[key] = (params, ds)
        self.order.append(key)
        self.ran += ran
        self.bar.update()

    def cases(self):
        """Every simulation run, stacked along ``case`` in the order run, the
        parameters as coordinates."""
        parts = []
        for n, key in enumerate(self.order):
            params, ds = self.cache[key]
            parts.append(ds.expand_dims(case=[n]).assign_coords(
                {**{name: ("case", [float(v)]) for name, v in params.items()},
                 "key": ("case", [key])}))
        return xr.concat(parts, dim="case", join="outer", combine_attrs="drop_conflicts")


@dataclass
class CalibrationResult:
    """What :func:`calibrate` returns.

    parameters, uncertainty : dict name -> value (1 sigma, module docstring)
    correlation : (n, n) array of the log-parameters' correlations
    residual : float, the root mean square of the residuals r at the
        solution (relative error: a fraction of the signal)
    cost : float, sum r^2 / 2
    simulations : int, the number of simulations run (parameter sets whose
        case file a rerun found in ``out`` are not counted)
    evaluations : int, the residual evaluations of the optimiser
    cases_used : int, the parameter sets the fit used (run or found)
    success, message : the optimiser's
    fit : Dataset, the simulated curve at the solution on the target's samples
    cases : Dataset, every simulation run, along ``case``
    """

    parameters: dict
    uncertainty: dict
    correlation: np.ndarray
    residual: float
    cost: float
    simulations: int
    evaluations: int
    success: bool
    message: str
    cases_used: int = 0
    fit: xr.Dataset | None = None
    cases: xr.Dataset | None = field(default=None, repr=False)

    def table(self):
        """The fitted parameters, their 1-sigma uncertainties and the totals."""
        lines = [f"{'parameter':<18}{'value':>14}{'1 sigma':>12}{'relative':>10}"]
        for name, value in self.parameters.items():
            sigma = self.uncertainty[name]
            lines.append(f"{name:<18}{value:14.6g}{sigma:12.3g}{sigma / value:10.2%}")
        lines.append(f"rms residual {self.residual:.3g}, {self.simulations} simulations run "
                     f"({self.cases_used} parameter sets used), {self.evaluations} evaluations, "
                     f"{self.message}")
        return "\n".join(lines)

    def __str__(self):
        return self.table()

    def dataset(self):
        """One Dataset: the cases, the fit (``fit_<variable>``), the
        parameters and uncertainties as attrs."""
        ds = self.cases.copy() if self.cases is not None else xr.Dataset()
        if self.fit is not None:
            fit = self.fit.rename({v: f"fit_{v}" for v in self.fit.data_vars})
            ds = xr.merge([ds, fit.rename({d: f"target_{d}" for d in fit.dims})],
                          combine_attrs="drop_conflicts")
        for name, value in self.parameters.items():
            ds.attrs[f"fitted_{name}"] = value
            ds.attrs[f"sigma_{name}"] = self.uncertainty[name]
        ds.attrs.update(residual_rms=self.residual, simulations=self.simulations,
                        evaluations=self.evaluations, message=self.message)
        return ds


def calibrate(build, target, parameters, test="creep", *, start=None, error="relative",
              step=1e-6, scheduler=None, workers=None, threads=1, out=None, progress=None,
              max_evaluations=50, tolerance=1e-8, **options):
    """Fit ``parameters`` of ``build`` so that ``test`` on its specimen
    matches ``target`` (module docstring).

    Parameters
    ----------
    build : callable
        ``build(**params) -> Specimen`` (:mod:`studies.characterisation`)
        for the fitted parameters (and picklable, for Dask).
    target : xarray.Dataset
        The curve to match: ``strain`` along ``time`` (creep), ``stress``
        along ``time`` (relaxation), ``storage`` and ``loss`` along
        ``frequency`` (dma); see :func:`read_target` for files.
    parameters : dict name -> (lo, hi)
        The fitted parameters (keyword arguments of ``build``) and their
        bounds, 0 < lo < hi.
    test : "creep", "relaxation" or "dma"
    start : dict, optional
        Initial values (default: the geometric mean of the bounds).
    error : "relative" or "absolute"
        The residuals' scale (module docstring).
    step : float
        The forward-difference step in log-parameter.
    scheduler : None, str, distributed.Client, or "serial"
        Where the simulations run (:func:`studies.sweep.sweep`): None an
        embedded LocalCluster of ``workers`` processes, an address or a
        Client, or "serial": in this process, no Dask.
    workers, threads : the LocalCluster's workers, numba threads per case
    out : str, optional
        The sweep's folder (case files, reused by a rerun; Dask only);
        default a temporary folder, removed at the end.
    progress : bool or None
        A progress bar over simulations (None: when stderr is a terminal).
    max_evaluations : int
        The optimiser's limit on residual evaluations.
    tolerance : float
        ``ftol``, ``xtol`` and ``gtol`` of ``least_squares``.
    **options
        The test's options (:func:`studies.characterisation.creep`:
        ``stress``; ``relaxation``: ``strain``, ``ramp``; ``dma``:
        ``strain``, ...); ``duration`` defaults to the target's last time,
        ``frequencies`` to the target's.

    Returns
    -------
    CalibrationResult
    """
    from scipy.optimize import least_squares

    test = _test(test)
    if not callable(build):
        raise ValueError(f"calibrate: build must be a callable build(**params), got {build!r}")
    bounds = _bounds(parameters)
    _check_target(target, test)
    if error not in ("relative", "absolute"):
        raise ValueError(f"calibrate: error must be 'relative' or 'absolute', got {error!r}")
    if not (isinstance(step, float) and 0 < step < 0.1):
        raise ValueError(f"calibrate: step must be a float in (0, 0.1), got {step!r}")
    if not isinstance(max_evaluations, int) or max_evaluations < 1:
        raise ValueError(f"calibrate: max_evaluations must be an integer >= 1, got "
                         f"{max_evaluations!r}")
    names = list(bounds)
    lo = np.log([bounds[n][0] for n in names])
    hi = np.log([bounds[n][1] for n in names])
    if start is None:
        p0 = 0.5 * (lo + hi)
    else:
        unknown = set(start) - set(names)
        if unknown:
            raise ValueError(f"calibrate: start names {sorted(unknown)}, not among the "
                             f"parameters {names}")
        p0 = np.array([math.log(_inside(n, start.get(n, math.sqrt(bounds[n][0] * bounds[n][1])),
                                        bounds[n])) for n in names])
    variables = TESTS[test][2]
    y = [target[v].values.astype(np.float64) for v in variables]
    if error == "relative":
        keep = [value != 0 for value in y]
        scale = [np.abs(value) for value in y]
    else:
        keep = [np.ones(value.shape, bool) for value in y]
        scale = [np.full(value.shape, np.sqrt(np.mean(value**2)) or 1.0) for value in y]
    options = _options(test, target, options)
    folder = tempfile.TemporaryDirectory(prefix="calibrate-") if out is None else None
    evaluate = _Evaluator(Simulation(build, test, options), scheduler, workers, threads,
                          folder.name if folder else out, progress)

    def params(p):
        return {n: float(math.exp(v)) for n, v in zip(names, p)}

    def residuals(ds):
        sim = _on_target(ds, target, test)
        return np.concatenate([(s[k] - v[k]) / sc[k] for s, v, sc, k in zip(sim, y, scale, keep)])

    def fun(p):
        r = residuals(evaluate([params(p)])[0])
        evaluate.bar.set_postfix(rms=f"{np.sqrt(np.mean(r**2)):.3g}")
        return r

    def jac(p):
        shifted = []
        for k in range(len(p)):
            q = p.copy()
            q[k] += step if p[k] + step <= hi[k] else -step
            shifted.append(q)
        base = residuals(evaluate([params(p)])[0])
        runs = evaluate([params(q) for q in shifted])
        return np.stack([(residuals(ds) - base) / (q[k] - p[k])
                         for k, (ds, q) in enumerate(zip(runs, shifted))], axis=1)

    try:
        fit = least_squares(fun, p0, jac=jac, bounds=(lo, hi), method="trf",
                            x_scale=1.0, ftol=tolerance, xtol=tolerance, gtol=tolerance,
                            max_nfev=max_evaluations)
        J = jac(fit.x)
        r = fun(fit.x)
        m, n = r.size, len(names)
        s2 = float(r @ r) / max(m - n, 1)
        cov = s2 * np.linalg.pinv(J.T @ J)
        sigma_p = np.sqrt(np.diag(cov))
        value = params(fit.x)
        uncertainty = {k: value[k] * sp for k, sp in zip(names, sigma_p)}
        correlation = cov / np.outer(sigma_p, sigma_p)
        best = evaluate([value])[0]
        coordinate = TESTS[test][1]
        fitted = xr.Dataset({v: (coordinate, s) for v, s in
                             zip(variables, _on_target(best, target, test))},
                            coords={coordinate: target[coordinate].values})
        return CalibrationResult(value, uncertainty, correlation, float(np.sqrt(np.mean(r**2))),
                                 float(fit.cost), evaluate.ran, int(fit.nfev),
                                 bool(fit.success), str(fit.message), len(evaluate.order),
                                 fitted, evaluate.cases())
    finally:
        evaluate.close()
        if folder is not None:
            folder.cleanup()


def _inside(name, value, bounds):
    value = float(value)
    if not bounds[0] <= value <= bounds[1]:
        raise ValueError(f"calibrate: start[{name!r}] = {value!r} is outside its bounds "
                         f"{bounds}")
    return value


def run_script(script, target, test=None, scheduler=None, workers=None, threads=1,
               out="calibration", progress=None):
    """``viscobond calibrate SCRIPT --target FILE``: run SCRIPT (``__name__``
    "__viscobond_calibrate__"), take its ``build`` and ``PARAMETERS`` (name
    -> (lo, hi)), and optionally ``TEST`` (default "creep"), ``OPTIONS`` (the
    test's options) and ``START``; calibrate against the target file; write
    OUT/calibration.nc and OUT/calibration.txt; return the result."""
    import runpy

    namespace = runpy.run_path(script, run_name="__viscobond_calibrate__")
    if not callable(namespace.get("build")):
        raise SystemExit(f"viscobond calibrate: {script} defines no build(**params)")
    if not isinstance(namespace.get("PARAMETERS"), dict):
        raise SystemExit(f"viscobond calibrate: {script} defines no PARAMETERS dict "
                         f"(name -> (lo, hi))")
    test = test or namespace.get("TEST", "creep")
    data = read_target(target, test)
    os.makedirs(out, exist_ok=True)
    result = calibrate(namespace["build"], data, namespace["PARAMETERS"], test,
                       start=namespace.get("START"), scheduler=scheduler, workers=workers,
                       threads=threads, out=os.path.join(out, "cases"), progress=progress,
                       **namespace.get("OPTIONS", {}))
    result.dataset().to_netcdf(os.path.join(out, "calibration.nc"))
    with open(os.path.join(out, "calibration.txt"), "w") as summary:
        summary.write(result.table() + "\n")
    print(result.table())
    return result
