"""NMPC against do-mpc on do-mpc's own CSTR example: the same problem, closed-loop cost and speed.

    python comparisons/benchmarks/bench_do_mpc_cstr.py --example /path/to/do-mpc/examples/CSTR
                                                       [--repeats R] [--out DIR]
                                                       [--solvers ipopt,ipopt-adaptive,preset,sqp-qrqp-regularized]

**do-mpc**: its example's nominal controller (``examples/CSTR/template_mpc.py`` with
``n_robust = 0`` and ``alpha = beta = 1``: horizon 20, ``t_step = 0.005`` h, Radau
collocation of degree 2 on one element, ``(C_b - 0.6)^2`` as ``lterm`` and ``mterm``,
``rterm`` F 0.1 and Q_dot 1e-3 on the scaled inputs F/100 and Q_dot/2000, the state and
input bounds, the soft bound T_R <= 140 with penalty 100, IPOPT), in closed loop with the
example's simulator (CVODES at 1e-10) and state feedback for 50 steps from its initial
state, as the example's ``main.py``; the setup is
``tests/fixtures/do_mpc/make_cstr_closed_loop.py``'s (imported from there).

**ours**: :func:`toolbox.controllers.nmpc.do_mpc_example.do_mpc_cstr` — the same problem
with the toolbox's NMPC (``StateSpaceModel.from_ode(..., discretization="radau")``, the
same bounds, costs, scaling and soft bound, full state feedback) on the toolbox's CSTR
(RK4, 10 substeps per sample), through :func:`toolbox.simulate`; solvers: ``ipopt``
(the toolbox's IPOPT defaults and warm start), ``ipopt-adaptive`` (the same with
``mu_strategy = adaptive``), ``preset`` (the example's own solver,
:data:`~toolbox.controllers.nmpc.do_mpc_example.DO_MPC_CSTR_SOLVER`: sqpmethod with the
sparse QP solver qrqp, one call per realization, the exact Hessian of the Lagrangian
unshifted) and ``sqp-qrqp-regularized`` (the same with the toolbox's default
``convexify_strategy = "regularize"``); ``sqp`` (the default dense QP, daqp) on request: it is slow
on this problem's 260 equality constraints.

Printed per controller: the closed-loop cost over the 50 steps (do-mpc's objective along
the trajectory, :func:`~toolbox.controllers.nmpc.do_mpc_example.closed_loop_cost`), its
relative difference from do-mpc's (target within 1 %), max |Δx| per state and max |Δu|
per input against do-mpc's trajectory, the median CPU ms per step
(``time.process_time`` around ``mpc.make_step`` and around our law's step; medians over
the 50 steps, then over the repeats, the two interleaved) and do-mpc's median over ours
(target >= 10×); the same for the mean over the steps (the first steps, from a cold start,
take the most iterations). Figures go to ``results/benchmarks/do_mpc_cstr.json`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers import Law, LawRun
from toolbox.controllers.nmpc.do_mpc_example import closed_loop_cost, do_mpc_cstr, trajectory

ROOT = Path(__file__).resolve().parents[2]
STEPS = 50
SOLVERS = {"ipopt": dict(solver="ipopt"),
           "ipopt-adaptive": dict(solver="ipopt", solver_options={"ipopt.mu_strategy": "adaptive"}),
           "preset": dict(),  # DO_MPC_CSTR_SOLVER: sqpmethod + qrqp, the exact Hessian unshifted
           "sqp-qrqp-regularized": dict(solver="sqp", qpsol="qrqp", batch="loop"),  # the toolbox's shift
           "sqp": dict(solver="sqp", qpsol="daqp", batch="map")}


@dataclasses.dataclass(frozen=True, kw_only=True)
class TimedLaw(Law):
    """A law whose run records the CPU time of every step."""

    inner: Law

    @property
    def horizon(self) -> int:
        return self.inner.horizon

    def check_channels(self, ny: int, nu: int) -> None:
        self.inner.check_channels(ny, nu)

    def start(self, batch: int, steps: int, ny: int = 1, nu: int = 1) -> LawRun:
        return TimedRun(self.inner.start(batch, steps, ny, nu), steps)


class TimedRun(LawRun):
    def __init__(self, inner: LawRun, steps: int):
        self.inner, self.cpu = inner, np.full(steps + 1, np.nan)

    def step(self, t, *args, **kwargs):
        start = time.process_time()
        out = self.inner.step(t, *args, **kwargs)
        self.cpu[t] = time.process_time() - start
        return out

    def signals(self):
        return {**self.inner.signals(), "bench_cpu": self.cpu[:, None]}


def run_ours(options: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    scenario, controller = do_mpc_cstr(STEPS, **options)
    timed = dataclasses.replace(controller, law=TimedLaw(inner=controller.law))
    res = toolbox.simulate(scenario, timed, seeds=1)
    x, u = trajectory(res)
    failures = int((res.signals["fallback"][0, 2:2 + STEPS] != 0).sum())
    return x, u, res.signals["bench_cpu"][0, 2:2 + STEPS], {"fallbacks": failures}


def compare(name: str, x, u, x_ref, u_ref, cost_ref, seconds) -> dict:
    cost = closed_loop_cost(x, u)
    return {"controller": name, "cost": cost, "cost_rel_diff": cost / cost_ref - 1.0,
            "max_abs_dx": np.abs(x - x_ref).max(axis=0).tolist(), "max_abs_du": np.abs(u - u_ref).max(axis=0).tolist(),
            "median_cpu_ms": 1e3 * seconds}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--example", type=Path, required=True, help="do-mpc's examples/CSTR folder")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--solvers", default="ipopt,ipopt-adaptive,preset,sqp-qrqp-regularized",
                   help=f"ours, of {', '.join(SOLVERS)}")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "do_mpc"))
    from make_cstr_closed_loop import closed_loop  # do-mpc's setup, the fixture's

    solvers = [s for s in args.solvers.split(",") if s]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    do_mpc_ms, ours_ms, last = [], {s: [] for s in solvers}, {}
    do_mpc_mean, ours_mean = [], {s: [] for s in solvers}
    for _ in range(args.repeats):  # interleaved, so that load changes hit both alike
        x_ref, u_ref, seconds = closed_loop(str(args.example), STEPS)
        do_mpc_ms.append(float(np.median(seconds)))
        do_mpc_mean.append(float(np.mean(seconds)))
        for s in solvers:
            x, u, cpu, info = run_ours(SOLVERS[s])
            ours_ms[s].append(float(np.median(cpu)))
            ours_mean[s].append(float(np.mean(cpu)))
            last[s] = (x, u, info)
    cost_ref = closed_loop_cost(x_ref, u_ref)
    rows = [compare("do-mpc", x_ref, u_ref, x_ref, u_ref, cost_ref, statistics.median(do_mpc_ms))
            | {"mean_cpu_ms": 1e3 * statistics.median(do_mpc_mean)}]
    for s in solvers:
        x, u, info = last[s]
        rows.append(compare(f"ours ({s})", x, u, x_ref, u_ref, cost_ref, statistics.median(ours_ms[s])) | info
                    | {"mean_cpu_ms": 1e3 * statistics.median(ours_mean[s])})
    base, base_mean = rows[0]["median_cpu_ms"], rows[0]["mean_cpu_ms"]
    head = (f"{'controller':22} {'cost':>10} {'vs do-mpc':>10} {'max |Δx| C_a, C_b, T_R, T_K':>36} "
            f"{'max |Δu| F, Q_dot':>20} {'CPU ms/step':>11} {'do-mpc/this':>11} {'mean ms':>8} {'ratio':>6}")
    print(f"\ndo-mpc's CSTR example, nominal MPC, {STEPS} closed-loop steps, median of {args.repeats} repeat(s)\n"
          f"{head}\n" + "-" * len(head))
    for r in rows:
        r["do_mpc_over_this"] = base / r["median_cpu_ms"]
        r["do_mpc_over_this_mean"] = base_mean / r["mean_cpu_ms"]
        dx = ", ".join(f"{v:.1e}" for v in r["max_abs_dx"])
        du = ", ".join(f"{v:.1e}" for v in r["max_abs_du"])
        print(f"{r['controller']:22} {r['cost']:10.6f} {100 * r['cost_rel_diff']:+9.4f}% {dx:>36} {du:>20} "
              f"{r['median_cpu_ms']:11.2f} {r['do_mpc_over_this']:10.1f}x {r['mean_cpu_ms']:8.2f} "
              f"{r['do_mpc_over_this_mean']:5.1f}x")
    print("targets: cost within 1 % of do-mpc's, >= 10x faster per step")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    from importlib.metadata import version

    out = {"meta": {"python": platform.python_version(), "casadi": version("casadi"), "do_mpc": version("do-mpc"),
                    "machine": platform.machine(), "steps": STEPS, "repeats": args.repeats,
                    "do_mpc_ms_per_repeat": do_mpc_ms, "ours_ms_per_repeat": ours_ms},
           "rows": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "do_mpc_cstr.json"
    path.write_text(json.dumps(out, indent=2), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
