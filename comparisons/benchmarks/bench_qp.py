"""Per-step cost of the constrained IMFAPC step (the cvxpy QP) in closed loop.

    python comparisons/benchmarks/bench_qp.py [--out DIR] [--quick]

For Nu = 1, 3, 5 and the solvers Clarabel and OSQP, one realization of the paper's
scenario (seed 0, |u| <= 4, |du| <= 1) is run with

* ``param``: ConstrainedIMFAPC as shipped: the DPP problem built once, only the
  Parameters change per step (warm start on);
* ``rebuild``: the same cvxpy problem built anew and solved every step (what the
  parametrized form saves);
* ``law22``: unconstrained IMFAPC, law (22) (the floor: no optimizer at all).

The time of every ``LawRun.step`` call (estimator, AR predictor, G1 and the
step itself) is measured; the table gives the median and the 95th percentile per
step and the ratios measured side by side in this run. For ``param`` it also gives
the medians of the records the run keeps: cvxpy's parameter application
(``qp_compile_time``) and the wall time of the solve call (``solve_time``; the
solver's own reported time is not used: Clarabel's drifts upward with in-place
updates, see docs/constraints.md). ``param`` is one stacked problem for the batch
(here B = 1); ``rebuild`` builds that problem anew before every step.
Figures go to ``results/benchmarks/qp.json`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from toolbox import simulate
from toolbox.controllers import IMFAPC, ConstrainedIMFAPC, ConstrainedPredictiveLaw, Controller, Law, LawRun
from toolbox.controllers.mfac.qp_batch import BatchedPredictiveQP, ConstrainedRun
from toolbox.controllers.solvers import SolverStatus
from toolbox.errors import TheoremConditionWarning
from toolbox.scenarios import paper

BOUNDS = dict(u_min=-4.0, u_max=4.0, du_max=1.0)
TARGET_MS = 1.0  # median per step at Nu = 3
TARGET_RATIO = 5.0  # at least this much faster than rebuilding


class _RebuildingRun(ConstrainedRun):
    """The same run, its (stacked) cvxpy problem built anew before every step."""

    def step(self, t, *args, **kwargs):
        self.stacked = BatchedPredictiveQP(self.stacked.B, self.config.qp())
        return super().step(t, *args, **kwargs)


@dataclasses.dataclass(frozen=True, kw_only=True)
class _RebuildingLaw(ConstrainedPredictiveLaw):
    def start(self, batch, steps):
        return _RebuildingRun(self, batch, steps)


def rebuilding(controller: Controller) -> Controller:
    """The same constrained step, its QP rebuilt from scratch every step."""
    law = controller.law
    params = {f.name: getattr(law, f.name) for f in dataclasses.fields(law) if f.init}
    return controller.replace(law=_RebuildingLaw(**params))


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Timed(Law):
    """Wraps a law and times each of its run's steps."""

    inner: Law

    @property
    def horizon(self):
        return self.inner.horizon

    def start(self, batch, steps):
        return _TimedRun(self.inner.start(batch, steps), steps)


class _TimedRun(LawRun):
    def __init__(self, inner, steps):
        self.inner = inner
        self.times = np.full(steps + 1, np.nan)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        start = time.perf_counter()
        out = self.inner.step(t, y_hat, dy_hat, u, y_star)
        self.times[t] = time.perf_counter() - start
        return out

    def signals(self):
        return {**self.inner.signals(), "bench_step_time": self.times[:, None]}


def measure(controller, steps: int) -> dict:
    scenario = dataclasses.replace(paper(), steps=steps)
    timed = controller.replace(law=_Timed(inner=controller.law))
    res = simulate(scenario, timed, seeds=[0])
    t = res.signals["bench_step_time"][0]
    t = t[np.isfinite(t)] * 1e3
    out = {"median_ms": float(np.median(t)), "p95_ms": float(np.percentile(t, 95)), "steps": int(t.size)}
    s = res.signals
    if "qp_compile_time" in s:
        first = scenario.first_step
        out["median_cvxpy_parameters_ms"] = float(np.nanmedian(s["qp_compile_time"][0, first:]) * 1e3)
        out["median_solve_call_ms"] = float(np.nanmedian(s["solve_time"][0, first:]) * 1e3)
        out["non_optimal_steps"] = int((s["solver_status"][0, first:] != SolverStatus.OPTIMAL).sum())
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    steps, rebuild_steps = (200, 40) if args.quick else (1000, 150)
    rows = []
    for nu in (1, 3, 5):
        law = measure(IMFAPC.paper(Nu=nu), steps)
        rows.append(dict(Nu=nu, method="law22", solver="-", **law))
        for solver in ("CLARABEL", "OSQP"):
            param = measure(ConstrainedIMFAPC.paper(Nu=nu, solver=solver, **BOUNDS), steps)
            rebuild = measure(rebuilding(ConstrainedIMFAPC.paper(Nu=nu, solver=solver, **BOUNDS)), rebuild_steps)
            param["speedup_vs_rebuild"] = rebuild["median_ms"] / param["median_ms"]
            param["slowdown_vs_law22"] = param["median_ms"] / law["median_ms"]
            rows.append(dict(Nu=nu, method="param", solver=solver, **param))
            rows.append(dict(Nu=nu, method="rebuild", solver=solver, **rebuild))
            print(f"Nu={nu} {solver}: param {param['median_ms']:.3f} ms, rebuild {rebuild['median_ms']:.2f} ms",
                  file=sys.stderr)
    header = (f"{'Nu':>2} {'method':8} {'solver':9} {'median ms':>10} {'p95 ms':>9} {'steps':>6} "
              f"{'x rebuild':>10} {'x law22':>8} {'cvxpy ms':>9} {'solver ms':>10}")
    print(header)
    print("-" * len(header))
    for r in rows:
        def f(key, fmt, r=r):
            width = int(fmt.lstrip(">").split(".")[0])
            return format(r[key], fmt) if key in r else "-".rjust(width)
        print(f"{r['Nu']:>2} {r['method']:8} {r['solver']:9} {r['median_ms']:>10.3f} {r['p95_ms']:>9.3f} "
              f"{r['steps']:>6} {f('speedup_vs_rebuild', '>10.1f')} {f('slowdown_vs_law22', '>8.1f')} "
              f"{f('median_cvxpy_parameters_ms', '>9.3f')} {f('median_solve_call_ms', '>10.3f')}")
    targets = {}
    for solver in ("CLARABEL", "OSQP"):
        r = next(r for r in rows if r["Nu"] == 3 and r["method"] == "param" and r["solver"] == solver)
        targets[solver] = {
            "median_ms_at_Nu3": r["median_ms"],
            "median_target_met": r["median_ms"] <= TARGET_MS,
            "speedup_vs_rebuild_at_Nu3": r["speedup_vs_rebuild"],
            "speedup_target_met": r["speedup_vs_rebuild"] >= TARGET_RATIO,
        }
        print(f"\nNu = 3, {solver}: median {r['median_ms']:.3f} ms per step (target <= {TARGET_MS} ms: "
              f"{'met' if r['median_ms'] <= TARGET_MS else 'NOT met'}), {r['speedup_vs_rebuild']:.1f}x faster "
              f"than rebuilding (target >= {TARGET_RATIO}x: "
              f"{'met' if r['speedup_vs_rebuild'] >= TARGET_RATIO else 'NOT met'})")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "qp.json"
    import cvxpy

    meta = {"python": platform.python_version(), "cvxpy": cvxpy.__version__, "machine": platform.machine(),
            "steps": steps, "rebuild_steps": rebuild_steps, "bounds": BOUNDS, "quick": args.quick}
    path.write_text(json.dumps({"rows": rows, "targets": targets, "meta": meta}, indent=2), encoding="utf-8")
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
