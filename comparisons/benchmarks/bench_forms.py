"""Cost of exact rows: the window and state sums against the batched BLAS products they replace.

The partial- and full-form MFAC laws (PFDL, FFDL) and the LTI path of
``ControlSystemPlant`` add up their short products (over the window, over the states)
column by column in a fixed order, so that a realization's numbers are the same in a
batch of any size. This script times them against the batched products (``einsum``,
``@``) that summed in an order of BLAS's choosing, kept here as the reference, in one
run and interleaved (the two alternate within every repeat; medians of the repeats),
at B = 1 and B = 1000:

- the law's step alone on fixed signals (PFDL ``L = 3``, FFDL ``Ly = 1, Lu = 2``),
- the plant's step alone (a 2- and a 3-state system),
- closed loops through ``toolbox.simulate``: PFDL and FFDL (``mu = 1``) on the paper
  scenario, IMFAPC on the 2-state LTI plant of ``comparisons/baselines/lti.toml``.

Prints a table (median CPU and wall seconds of the reference and of the exact sums,
their ratios) and writes it to ``results/benchmarks/forms.json`` (or ``--out DIR``).

Usage: ``python comparisons/benchmarks/bench_forms.py [--out DIR] [--quick]``
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import platform
import statistics
import time
import warnings
from pathlib import Path

import control
import numpy as np

import toolbox
from toolbox.controllers import FFDLMFAC, IMFAPC, PFDLMFAC
from toolbox.controllers.mfac import forms
from toolbox.errors import TheoremConditionWarning
from toolbox.plants import ControlSystemPlant, SquareWave
from toolbox.plants import control_system as cs

# --- the reference: the batched products the exact sums replace ------------------------------------------------


def _blas_update(self, dy, dh):
    denominator = self.mu + np.einsum("bi,bi->b", dh, dh)
    innovation = dy - np.einsum("bi,bi->b", self.phi, dh)
    phi = self.phi + self.eta * dh / denominator[:, None] * innovation[:, None]
    if self.rule == "vector":
        small = (np.sqrt(np.einsum("bi,bi->b", phi, phi)) <= self.eps) | (
            np.sqrt(np.einsum("bi,bi->b", dh, dh)) <= self.eps)
        self.reset = small | (np.sign(phi[:, self.key]) != self._sign0)
        phi[self.reset] = self.phi0
    else:
        self.reset = self._sign0 * phi[:, self.key] < self.eps
        phi[self.reset, self.key] = self.phi_reset
    self.phi = phi
    return phi


def _blas_step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
    u_past = u[np.maximum(t - self._u_lags, 0)]
    du = u_past[:-1] - u_past[1:]
    dy = dy_hat[np.maximum(t - self._y_lags, 0)]
    regressor = np.concatenate([dy[1:], du]).T
    phi = self.estimator.update(dy_hat[t], regressor)
    self.phi_log[t] = phi.T
    history = np.concatenate([dy[:-1], du[:-1]]).T
    pk = phi[:, self.key]
    a = pk / (self.law.lam + pk * pk)
    terms = np.einsum("bi,bi->b", phi[:, self._blas_others] * self._blas_rho_others, history)
    u_t = u[t - 1] + (self.rho_key * (a * (y_star[t + 1] - y_hat[t])) - a * terms)
    if self._clip is not None:
        u_t = np.clip(u_t, *self._clip)
    return u_t


def _blas_plant_step(self, t, y, u):
    u_t = u[t]
    self.x = self.x @ self.a.T + np.outer(u_t, self.b[:, 0])
    return self.x @ self.c[0] + self.d[0, 0] * u_t


def _blas_initial_output(self, t):
    return self.x @ self.c[0]


@contextlib.contextmanager
def _blas():
    """Run the forms and the LTI plant with the batched products while inside."""
    init = forms.FormRun.__init__

    def blas_init(self, law, batch, steps):
        init(self, law, batch, steps)
        self._blas_others = np.array(self._others, dtype=np.intp)
        self._blas_rho_others = self._rho[self._blas_others]
        self.estimator.phi = np.ascontiguousarray(self.estimator.phi)  # the row-major start it had

    saved = [(forms.FormRun, "__init__", init), (forms.FormRun, "step", forms.FormRun.step),
             (forms.PseudoGradientEstimator, "update", forms.PseudoGradientEstimator.update),
             (cs._SystemRun, "step", cs._SystemRun.step),
             (cs._SystemRun, "initial_output", cs._SystemRun.initial_output)]
    forms.FormRun.__init__, forms.FormRun.step = blas_init, _blas_step
    forms.PseudoGradientEstimator.update = _blas_update
    cs._SystemRun.step, cs._SystemRun.initial_output = _blas_plant_step, _blas_initial_output
    try:
        yield
    finally:
        for owner, name, value in saved:
            setattr(owner, name, value)


# --- what is timed -------------------------------------------------------------------------------------------------


def _law_loop(controller, batch, steps=1000):
    rng = np.random.default_rng(0)
    y_hat = rng.uniform(-1.0, 1.0, (steps + 1, batch))
    dy_hat = np.diff(y_hat, axis=0, prepend=0.0)
    u = rng.uniform(-1.0, 1.0, (steps + 2, batch))
    y_star = np.where(np.arange(steps + 3) % 100 < 50, 1.0, -1.0)

    def run():
        r = controller.law.start(batch, steps)
        for t in range(2, steps + 1):
            r.step(t, y_hat, dy_hat, u, y_star)
    return run


def _plant_loop(plant, batch, steps=1000):
    u = np.random.default_rng(0).uniform(-1.0, 1.0, (steps + 2, batch))
    y = np.zeros((steps + 2, batch))

    def run():
        r = plant.start(batch)
        r.initial_output(1)
        for t in range(1, steps + 1):
            r.step(t, y, u)
    return run


def _simulate(scenario, controller, batch):
    return lambda: toolbox.simulate(scenario, controller, seeds=batch)


def _cases():
    paper = toolbox.scenarios.paper()
    tf = control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1)
    lti = dataclasses.replace(paper, plant=ControlSystemPlant(tf), reference=SquareWave(amplitude=1.0,
                                                                                         half_period=100.0))
    three = ControlSystemPlant(control.ss([[0.5, 0.1, 0.0], [0.0, 0.3, 0.2], [0.1, 0.0, 0.4]], [[1.0], [0.5], [0.2]],
                                          [[1.0, 0.0, 0.5]], [[0.0]], dt=True))
    pfdl, ffdl = PFDLMFAC.paper(mu=1.0), FFDLMFAC.paper(mu=1.0)
    imfapc = IMFAPC.paper(mu=0.1, lam=5.0, rho=1.0, phi0=0.2)
    for batch in (1, 1000):
        yield f"PFDL step, B={batch}", _law_loop(pfdl, batch)
        yield f"FFDL step, B={batch}", _law_loop(ffdl, batch)
        yield f"LTI plant 2 states, B={batch}", _plant_loop(lti.plant, batch)
        yield f"LTI plant 3 states, B={batch}", _plant_loop(three, batch)
        yield f"simulate PFDL paper, B={batch}", _simulate(paper, pfdl, batch)
        yield f"simulate FFDL paper, B={batch}", _simulate(paper, ffdl, batch)
        yield f"simulate IMFAPC LTI, B={batch}", _simulate(lti, imfapc, batch)


def _interleaved(fn, repeats):
    """CPU and wall seconds of the reference and of the exact sums; the one that runs first alternates."""
    times = {(impl, clock): [] for impl in ("blas", "exact") for clock in ("cpu", "wall")}
    for i in range(repeats):
        for impl in (("blas", "exact") if i % 2 == 0 else ("exact", "blas")):
            with _blas() if impl == "blas" else contextlib.nullcontext():
                cpu, wall = time.process_time(), time.perf_counter()
                fn()
                times[impl, "cpu"].append(time.process_time() - cpu)
                times[impl, "wall"].append(time.perf_counter() - wall)
    return {f"{impl}_{clock}_median_s": statistics.median(v) for (impl, clock), v in times.items()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="7 repeats instead of 15")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    repeats = 7 if args.quick else 15
    rows = []
    for name, fn in _cases():
        fn()  # warm up (imports, caches)
        row = {"case": name, "repeats": repeats, **_interleaved(fn, repeats)}
        for clock in ("cpu", "wall"):
            row[f"ratio_{clock}"] = row[f"exact_{clock}_median_s"] / row[f"blas_{clock}_median_s"]
        rows.append(row)

    print(f"exact sums against batched BLAS products; machine: {platform.processor() or platform.machine()}, "
          f"numpy {np.__version__}; medians of {repeats} interleaved repeats, CPU seconds of this process "
          "(wall seconds beside them: on a shared machine they also count the waits)")
    print(f"{'case':<34} {'BLAS cpu':>9} {'exact cpu':>9} {'ratio':>6}   "
          f"{'BLAS wall':>9} {'exact wall':>10} {'ratio':>6}")
    for r in rows:
        print(f"{r['case']:<34} {r['blas_cpu_median_s']:>9.4f} {r['exact_cpu_median_s']:>9.4f} {r['ratio_cpu']:>6.3f}"
              f"   {r['blas_wall_median_s']:>9.4f} {r['exact_wall_median_s']:>10.4f} {r['ratio_wall']:>6.3f}")
    result = {"name": "forms", "rows": rows, "numpy": np.__version__, "python": platform.python_version()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "forms.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
