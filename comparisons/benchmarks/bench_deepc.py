"""DeePC per realization-step: the dense path (factored once, DAQP) against the cvxpy path.

    python comparisons/benchmarks/bench_deepc.py [--part loop|options|all] [--steps N] [--repeats R]
                                                 [--quick] [--out DIR]

**loop** —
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

**options** — the ways to solve the same QPs that were weighed: the ``theta`` of every
realization and step of one run of the paper case (B = 100, qp="dense") and of the
bounded LTI case (B = 20) are recorded, and each solver solves them step by step (warm
starts carried from step to step, as in closed loop): the batched cvxpy problem
(Clarabel), DAQP alone per realization (``daqp.Model``, factored once, warm-started),
:class:`~toolbox.controllers.deepc.qp.DenseDeePC` (the working-set check over the batch,
DAQP where it fails), an OSQP-style ADMM vectorized over the batch in numpy (factored
once, warm-started, run until every realization's residuals are below 1e-9), and PIQP
and ProxQP's dense solvers per realization (set up once, updated; skipped when not
installed: they are not dependencies). The table gives the median per
realization-step (CPU) and the largest difference of the planned inputs from DAQP's.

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
from bench_nmpc import Timed  # the same timing wrapper (this folder is on sys.path for a script)

import toolbox
from toolbox.controllers import DeePC, Experiment, Law, LawRun
from toolbox.errors import TheoremConditionWarning
from toolbox.network import Receiver
from toolbox.plants import ControlSystemPlant, SquareWave, TransferFunction

TARGETS_MS = {1: 0.5, 100: 0.03}
PATHS = ("dense", "cvxpy")
SYS3 = TransferFunction(num=(0.2, 0.1, 0.05), den=tuple(np.poly([0.9, 0.6 + 0.3j, 0.6 - 0.3j]).real), dt=1)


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


@dataclasses.dataclass(frozen=True, kw_only=True)
class Recording(Law):
    """Wraps a DeePC law; its run keeps every step's ``theta`` (the QP's parameter)."""

    inner: Law

    @property
    def horizon(self) -> int:
        return self.inner.horizon

    def start(self, batch: int, steps: int) -> LawRun:
        return RecordingRun(self.inner.start(batch, steps))


class RecordingRun(LawRun):
    def __init__(self, inner: LawRun):
        self.inner, self.thetas = inner, []

    def step(self, t, *args, **kwargs):
        out = self.inner.step(t, *args, **kwargs)
        self.thetas.append(self.inner.theta.copy())
        return out

    def signals(self):
        return self.inner.signals()


def record_thetas(scenario, controller, batch):
    law = Recording(inner=controller.law)
    runs = []
    start = law.start

    def keep(b, steps):
        run = start(b, steps)
        runs.append(run)
        return run

    object.__setattr__(law, "start", keep)
    toolbox.simulate(scenario, dataclasses.replace(controller, law=law), seeds=batch)
    return np.array(runs[0].thetas)  # (steps, B, n_theta)


class BatchedADMM:
    """OSQP's iteration (rho fixed, relaxation 1.6) for a ParametricQP's problem in z, vectorized over the batch."""

    def __init__(self, dense, rho=0.1, sigma=1e-6, alpha=1.6, eps=1e-9, max_iter=20000):
        self.d, self.rho, self.sigma, self.alpha, self.eps, self.max_iter = dense, rho, sigma, alpha, eps, max_iter
        A = dense.A
        self.K = np.linalg.inv(dense.H + sigma * np.eye(dense.n_z) + rho * A.T @ A)  # factored once
        self.x = self.z = self.y = None

    def solve(self, theta):
        d, rho, a = self.d, self.rho, self.alpha
        f, off = theta @ d.F.T, theta @ d.O.T
        lo, hi = d.low - off, d.high - off
        if self.x is None:
            self.x = np.zeros((theta.shape[0], d.n_z))
            self.z, self.y = self.x @ d.A.T, np.zeros((theta.shape[0], d.m))
        x, z, y = self.x, self.z, self.y
        for it in range(1, self.max_iter + 1):
            xt = (self.sigma * x - f + (rho * z - y) @ d.A) @ self.K
            zt = xt @ d.A.T
            x = a * xt + (1 - a) * x
            zr = a * zt + (1 - a) * z
            z_new = np.clip(zr + y / rho, lo, hi)
            y = y + rho * (zr - z_new)
            z = z_new
            if it % 10 == 0:
                rp = np.max(np.abs(x @ d.A.T - z), initial=0.0)
                rd = np.max(np.abs(x @ d.H + f + y @ d.A))
                if rp < self.eps and rd < self.eps:
                    break
        self.x, self.z, self.y = x, z, y
        return theta @ d.Xp.T + x @ d.Z.T, it


def _per_realization(setup, solve, dense, B, pick):
    """A solver called once per realization: ``setup(b, H, f, A, low, high)`` at the first step, then
    ``solve(b, f, low, high)`` returning ``z``; the planned inputs of the batch."""
    ready = [False] * B
    def run(th):
        plans = []
        for b in range(B):
            f, off = dense.F @ th[b], dense.O @ th[b]
            if not ready[b]:
                setup(b, dense.H, f, dense.A, dense.low - off, dense.high - off)
                ready[b] = True
            z = solve(b, f, dense.low - off, dense.high - off)
            plans.append((dense.Xp @ th[b] + dense.Z @ z)[pick])
        return np.array(plans)

    return run


def _piqp(dense, B, pick):
    import piqp

    solvers = [piqp.DenseSolver() for _ in range(B)]
    for solver in solvers:
        solver.settings.eps_abs = solver.settings.eps_rel = 1e-10

    def setup(b, H, f, A, low, high):
        solvers[b].setup(H, f, None, None, A, low, high)

    def solve(b, f, low, high):
        solvers[b].update(c=f, h_l=low, h_u=high)
        solvers[b].solve()
        return solvers[b].result.x

    return _per_realization(setup, solve, dense, B, pick)


def _proxqp(dense, B, pick):
    import proxsuite

    qps = [proxsuite.proxqp.dense.QP(dense.n_z, 0, dense.m) for _ in range(B)]
    for qp in qps:
        qp.settings.eps_abs = 1e-10

    def setup(b, H, f, A, low, high):
        qps[b].init(H, f, None, None, A, low, high)

    def solve(b, f, low, high):
        qps[b].update(g=f, l=low, u=high)
        qps[b].solve()
        return qps[b].results.x

    return _per_realization(setup, solve, dense, B, pick)


def options(dense_law, cvx_law, B):
    """``name: solve(theta) -> planned inputs (B, N)`` for every option, each with its own warm state."""
    from toolbox.controllers.deepc.qp import DenseDeePC

    def fresh():
        keys = ("q", "w", "lambda_g", "lambda_y", "u_min", "u_max", "du_max", "incremental")
        return DenseDeePC(dense_law.reduced, B, **{k: getattr(dense_law, k) for k in keys})

    red = dense_law.reduced
    pick = slice(red.n_sigma, red.n_sigma + red.N)
    check, alone, admm, cvx = fresh(), fresh().qp, BatchedADMM(fresh().qp), cvx_law.problem(B)
    solvers = {"working-set check + DAQP": lambda th: check.solve(th).u,
               "DAQP per realization": lambda th: np.array([alone._daqp(b, th[b])[0][pick] for b in range(B)]),
               "cvxpy batched (Clarabel)": lambda th: cvx.solve(th).u,
               "ADMM batched (numpy)": lambda th: admm.solve(th)[0][:, pick]}
    for name, make in (("PIQP dense per realization", _piqp), ("ProxQP dense per realization", _proxqp)):
        try:
            solvers[name] = make(fresh().qp, B, pick)
        except ImportError:
            pass
    return solvers


def bench_options(steps):
    out = []
    for name, (scenario, controllers) in cases(steps).items():
        B = 100 if name == "paper" else 20
        thetas = record_thetas(scenario, controllers["dense"], B)
        solvers = options(controllers["dense"].law, controllers["cvxpy"].law, B)
        times, plans = {k: [] for k in solvers}, {k: [] for k in solvers}
        for th in thetas:  # the solvers take turns at every step: load changes hit all alike
            for k, fn in solvers.items():
                c0 = time.process_time()
                plans[k].append(fn(th))
                times[k].append(time.process_time() - c0)
        ref = np.array(plans["DAQP per realization"])
        for k in solvers:
            out.append({"case": name, "B": B, "solver": k,
                        "cpu_ms": float(np.median(times[k][2:])) * 1e3 / B,  # cvxpy compiles at the first solve
                        "max_abs_du_vs_daqp": float(np.nanmax(np.abs(np.array(plans[k]) - ref)))})
    head = f"{'case':12} {'B':>4} {'solver':30} {'CPU ms':>9} {'max |Δu| vs DAQP':>17}"
    print(f"\nThe options, on the same recorded QPs ({steps} steps; median per realization-step)\n{head}\n"
          + "-" * len(head))
    for r in out:
        print(f"{r['case']:12} {r['B']:>4} {r['solver']:30} {r['cpu_ms']:9.4f} {r['max_abs_du_vs_daqp']:17.1e}")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=("loop", "options", "all"), default="all")
    p.add_argument("--steps", type=int, default=200, help="closed-loop steps (default 200)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="60 steps, one repeat")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    steps, repeats = (60, 1) if args.quick else (args.steps, args.repeats)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    out = {"meta": {}}
    if args.part in ("options", "all"):
        out["options"] = bench_options(steps)
    if args.part == "options":
        return _write(args, out, steps, repeats)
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
    out["rows"] = rows
    return _write(args, out, steps, repeats)


def _write(args, out, steps, repeats) -> int:
    from importlib.metadata import version

    import cvxpy

    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    out["meta"] = {"python": platform.python_version(), "cvxpy": cvxpy.__version__, "daqp": version("daqp"),
                   "machine": platform.machine(), "steps": steps, "repeats": repeats, "quick": args.quick}
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "deepc.json"
    path.write_text(json.dumps(out, indent=2), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
