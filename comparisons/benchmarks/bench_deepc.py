"""DeePC per realization-step: the dense path (factored once, DAQP) against the cvxpy path.

    python comparisons/benchmarks/bench_deepc.py [--steps N] [--repeats R] [--quick] [--out DIR]

``DeePC.paper()`` (incremental form, lambda_g = 100, |u| <= 10, the paper plant's
first-regime data) on the paper scenario (DoS + quantizer, seeds 0 ... B-1) at
B = 1 and B = 100, with ``qp="dense"`` and ``qp="cvxpy"`` (Clarabel, the batch as one
problem), the repeats interleaved so load changes hit both alike. A row gives the
median over the computed steps (the first two left out: cvxpy compiles its problem at
the first) of one ``LawRun.step`` for the whole batch, in wall and in CPU time
(``time.process_time``), divided by B; median over the repeats. ``cvxpy/dense`` is the
ratio of the two paths' figures in this run, and ``max |Δu|`` the largest difference of
the applied inputs between the two paths over the run (every realization, every step).
A second table does the same for the bounded case of the tests (an LTI plant of order
3, |u| <= 0.4, |Δu| <= 0.15, 24 to 34 steps at an active bound in 120).

Targets (issue 23): <= 0.03 ms per realization-step at B = 100, <= 0.5 ms at B = 1.
Figures go to ``results/benchmarks/deepc.json`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers import DeePC, Experiment, Law, LawRun
from toolbox.errors import TheoremConditionWarning
from toolbox.network import Receiver
from toolbox.plants import ControlSystemPlant, SquareWave, TransferFunction

TARGETS_MS = {1: 0.5, 100: 0.03}
PATHS = ("dense", "cvxpy")
SYS3 = TransferFunction(num=(0.2, 0.1, 0.05), den=tuple(np.poly([0.9, 0.6 + 0.3j, 0.6 - 0.3j]).real), dt=1)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Timed(Law):
    """Wraps a law; its run records the wall and CPU time of every batched step."""

    inner: Law

    @property
    def horizon(self) -> int:
        return self.inner.horizon

    def start(self, batch: int, steps: int) -> LawRun:
        return TimedRun(self.inner.start(batch, steps), steps)


class TimedRun(LawRun):
    def __init__(self, inner: LawRun, steps: int):
        self.inner = inner
        self.wall, self.cpu = np.full(steps + 1, np.nan), np.full(steps + 1, np.nan)

    def step(self, t, *args, **kwargs):
        w0, c0 = time.perf_counter(), time.process_time()
        out = self.inner.step(t, *args, **kwargs)
        self.wall[t], self.cpu[t] = time.perf_counter() - w0, time.process_time() - c0
        return out

    def signals(self):
        return {**self.inner.signals(), "bench_wall": self.wall[:, None], "bench_cpu": self.cpu[:, None]}


def cases(steps: int) -> dict:
    """``name: (scenario, {path: controller})``."""
    paper = dataclasses.replace(toolbox.scenarios.paper(), steps=steps)
    lti = toolbox.Scenario(plant=ControlSystemPlant(SYS3), reference=SquareWave(1.0, 40.0), steps=steps)
    data = Experiment(plant=ControlSystemPlant(SYS3), signal="prbs", length=300, seed=1)
    bounded = dict(data=data, T_ini=3, N=10, u_min=-0.4, u_max=0.4, du_max=0.15, receiver=Receiver("hold", "none"))
    return {"paper": (paper, {p: DeePC.paper(qp=p) for p in PATHS}),
            "lti bounded": (lti, {p: DeePC(qp=p, **bounded) for p in PATHS})}


def run(scenario, controller, batch):
    timed = dataclasses.replace(controller, law=Timed(inner=controller.law))
    res = toolbox.simulate(scenario, timed, seeds=batch)
    keep = slice(scenario.first_step + 2, None)
    s = res.signals
    return {"wall": float(np.nanmedian(s["bench_wall"][0, keep])) / batch,
            "cpu": float(np.nanmedian(s["bench_cpu"][0, keep])) / batch,
            "u": res.u, "failed": int((s["fallback"][:, scenario.first_step:] >= 2).sum())}


def bench(name, scenario, controllers, batches, repeats):
    rows = []
    for B in batches:
        runs = {p: [] for p in controllers}
        for _ in range(repeats):  # interleaved
            for p, ctrl in controllers.items():
                runs[p].append(run(scenario, ctrl, B))
        du = float(np.max(np.abs(runs["dense"][0]["u"] - runs["cvxpy"][0]["u"])))
        med = {p: {k: statistics.median(r[k] for r in rr) * 1e3 for k in ("wall", "cpu")} for p, rr in runs.items()}
        for p in controllers:
            row = {"case": name, "B": B, "qp": p, "wall_ms": med[p]["wall"], "cpu_ms": med[p]["cpu"],
                   "cvxpy_over_dense_wall": med["cvxpy"]["wall"] / med["dense"]["wall"],
                   "cvxpy_over_dense_cpu": med["cvxpy"]["cpu"] / med["dense"]["cpu"],
                   "max_abs_du_dense_vs_cvxpy": du, "failed_steps": runs[p][0]["failed"]}
            if p == "dense" and name == "paper":
                row["target_ms"] = TARGETS_MS.get(B)
                row["target_met"] = bool(row["target_ms"] is not None and min(row["wall_ms"], row["cpu_ms"])
                                         <= row["target_ms"])
            rows.append(row)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=200, help="closed-loop steps (default 200)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="60 steps, one repeat")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    steps, repeats = (60, 1) if args.quick else (args.steps, args.repeats)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    rows = []
    for name, (scenario, controllers) in cases(steps).items():
        rows += bench(name, scenario, controllers, (1, 100), repeats)
    head = (f"{'case':12} {'B':>4} {'qp':6} {'wall ms':>9} {'CPU ms':>9} {'cvxpy/dense wall':>16} {'CPU':>7} "
            f"{'max |Δu|':>9} {'failed':>6}")
    print(f"\nDeePC per realization-step ({steps} steps, median over the steps and {repeats} repeat(s))\n{head}\n"
          + "-" * len(head))
    for r in rows:
        print(f"{r['case']:12} {r['B']:>4} {r['qp']:6} {r['wall_ms']:9.4f} {r['cpu_ms']:9.4f} "
              f"{r['cvxpy_over_dense_wall']:15.1f}x {r['cvxpy_over_dense_cpu']:6.1f}x "
              f"{r['max_abs_du_dense_vs_cvxpy']:9.1e} {r['failed_steps']:6d}")
    for r in rows:
        if "target_ms" in r:
            print(f"paper, B = {r['B']}: dense {min(r['wall_ms'], r['cpu_ms']):.4f} ms per realization-step "
                  f"(target <= {r['target_ms']} ms: {'met' if r['target_met'] else 'NOT met'})")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    from importlib.metadata import version

    import cvxpy
    import daqp  # noqa: F401  (its version is in the metadata below)

    meta = {"python": platform.python_version(), "cvxpy": cvxpy.__version__, "daqp": version("daqp"),
            "machine": platform.machine(), "steps": steps, "repeats": repeats, "quick": args.quick}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "deepc.json"
    path.write_text(json.dumps({"rows": rows, "meta": meta}, indent=2), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
