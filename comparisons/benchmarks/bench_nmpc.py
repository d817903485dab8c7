"""NMPC against do-mpc, and the optimizer-based controllers per realization-step at B = 1, 20, 100.

    python comparisons/benchmarks/bench_nmpc.py [--part dompc|batch|lti|all] [--quick] [--out DIR]

**dompc** — the same problem for both: the paper plant's first regime as model *and*
plant, the paper's square reference, horizons N = 10 and 20, the cost
``q Σ (y* - y)² + w Σ Δu²`` with q = 1, w = 0.1, |u| <= 10, |Δu| <= 2. The
toolbox's NMPC runs with ``solver="ipopt"``, ``"sqp"`` (the default) and ``"rti"``;
do-mpc (a benchmark-only extra, ``pip install -e ".[bench]"``) is set up as a
discrete model with state ``[y(t), y(t-1), u(t-1)]`` and runs with the toolbox's
IPOPT options (the comparison) and with its own defaults. Every controller runs
the closed loop ``--steps`` steps, the repeats interleaved so load changes hit
every row alike; the table gives the median (and 95th percentile) over the steps
of the whole controller step, in wall and in CPU time (``time.process_time``),
median over the repeats, with each row's closed-loop cost against do-mpc's
(same options) and do-mpc's step time over the row's.

**batch** — per realization-step time of the toolbox's batched runs: NMPC (the same
controller, ``"sqp"`` and ``"rti"``) and ConstrainedIMFAPC (Clarabel, Nu = 1 and 3,
|u| <= 4, |Δu| <= 1) on the paper scenario (DoS + quantizer, seeds 0 ... B-1) at
B = 1, 20, 100: the median over the steps of one ``LawRun.step`` for the whole
batch (the first two computed steps left out: cvxpy compiles the stacked problem at
the first), divided by B; the ratio to B = 1 and, for NMPC, do-mpc's median step
(N = 10, same options, measured in the same run) over it.

**lti** — NMPC with a linear model on ``comparisons/baselines/lti.toml``'s attacked
scenario (a second-order LTI plant, DoS 0.5, quantizer 0.2, the disturbance; seeds 0
... B-1) with its tuning and its model exact (an ``LTIModel``), with |u| <= 5 and also
|Δu| <= 0.3: ``"sqp"`` against ``"dense"`` (the condensed QP factored once: a
working-set check over the batch, DAQP where it fails) at B = 1 and 100; per
realization-step as above, the share of realization-steps that called DAQP, and the
largest difference of the applied inputs between the two solvers. Target (issue 23):
<= 0.01 ms at B = 100.

Figures go to ``results/benchmarks/nmpc.json`` (or ``--out DIR``).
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

import casadi
import numpy as np

import toolbox
from toolbox.controllers import ConstrainedIMFAPC, Controller, Law, LawRun
from toolbox.controllers.nmpc.law import IPOPT_DEFAULTS, IPOPT_WARM_START, SOLVER_DEFAULTS, NMPCLaw, PaperModel
from toolbox.errors import TheoremConditionWarning
from toolbox.plants import PaperPlant, SquareWave

Q, W, U_MIN, U_MAX, DU_MAX = 1.0, 0.1, -10.0, 10.0, 2.0
FIRST = 5  # the paper's first computed input is u(5)
QUIET = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
OURS = SOLVER_DEFAULTS | IPOPT_DEFAULTS | IPOPT_WARM_START
SOLVERS = ("ipopt", "sqp", "rti")


def nmpc_law(N: int, solver: str) -> NMPCLaw:
    return NMPCLaw(model=PaperModel(), N=N, q=Q, w=W, u_min=U_MIN, u_max=U_MAX, du_max=DU_MAX, solver=solver)


def plant(y, u, t):
    return PaperPlant.regime_one(y[t], y[t - 1], u[t], u[t - 1])


def run_toolbox(N, steps, y_star, solver):
    run = nmpc_law(N, solver).start(1, steps)
    y, u = np.zeros((steps + 2, 1)), np.zeros((steps + 2, 1))
    dy = np.zeros((steps + 1, 1))
    wall, cpu = np.empty(steps + 1 - FIRST), np.empty(steps + 1 - FIRST)
    for i, t in enumerate(range(FIRST, steps + 1)):
        w0, c0 = time.perf_counter(), time.process_time()
        u[t] = run.step(t, y[: steps + 1], dy, u, y_star)
        wall[i], cpu[i] = time.perf_counter() - w0, time.process_time() - c0
        y[t + 1] = plant(y[:, 0], u[:, 0], t)
    fallback = run.signals()["fallback"][FIRST:, 0]
    return dict(y=y[:, 0], u=u[:, 0], wall=wall, cpu=cpu, failures=int((fallback >= 2).sum()))


def run_dompc(N, steps, y_star, options):
    import do_mpc

    model = do_mpc.model.Model("discrete")
    y0, y1, up = (model.set_variable("_x", n) for n in ("y0", "y1", "up"))
    uu = model.set_variable("_u", "u")
    ref = model.set_variable("_tvp", "yref")
    model.set_rhs("y0", PaperPlant.regime_one(y0, y1, uu, up, xp=casadi))
    model.set_rhs("y1", y0)
    model.set_rhs("up", uu)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = 1.0
    mpc.settings.n_robust = 0
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = dict(options)
    mpc.set_objective(lterm=Q * (ref - y0) ** 2, mterm=Q * (ref - y0) ** 2)
    mpc.set_rterm(u=W)
    mpc.bounds["lower", "_u", "u"] = U_MIN
    mpc.bounds["upper", "_u", "u"] = U_MAX
    mpc.set_nl_cons("du_up", uu - up, ub=DU_MAX)
    mpc.set_nl_cons("du_down", up - uu, ub=DU_MAX)
    tvp = mpc.get_tvp_template()
    now = {"t": FIRST}

    def tvp_fun(_):
        for k in range(N + 1):
            tvp["_tvp", k, "yref"] = y_star[now["t"] + k]
        return tvp

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    mpc.x0 = np.zeros(3)
    mpc.set_initial_guess()
    y, u = np.zeros(steps + 2), np.zeros(steps + 2)
    wall, cpu, failures = np.empty(steps + 1 - FIRST), np.empty(steps + 1 - FIRST), 0
    for i, t in enumerate(range(FIRST, steps + 1)):
        now["t"] = t
        x0 = np.array([y[t], y[t - 1], u[t - 1]])
        w0, c0 = time.perf_counter(), time.process_time()
        u[t] = float(mpc.make_step(x0)[0, 0])
        wall[i], cpu[i] = time.perf_counter() - w0, time.process_time() - c0
        failures += not mpc.solver_stats["success"]
        y[t + 1] = plant(y, u, t)
    return dict(y=y, u=u, wall=wall, cpu=cpu, failures=failures)


def closed_loop_cost(res, y_star, steps):
    t = np.arange(FIRST, steps + 1)
    e = y_star[t + 1] - res["y"][t + 1]
    du = res["u"][t] - res["u"][t - 1]
    return float(Q * (e @ e) + W * (du @ du))


def show(title: str, head: str, lines, note: str) -> None:
    """Print one table: title, header, rule, rows, note."""
    print(f"\n{title}\n{head}\n" + "-" * len(head))
    print("\n".join(lines))
    print(note)


def _median_of(runs, key, fn=np.median):
    return statistics.median(float(fn(r[key])) for r in runs)


def bench_dompc(steps, repeats, horizons=(10, 20)):
    variants = {f"toolbox {s}": s for s in SOLVERS} | {"do-mpc (same options)": OURS, "do-mpc (own defaults)": QUIET}
    y_star = SquareWave(5.0, 200.0).values(steps + max(horizons) + 2)
    rows = []
    for N in horizons:
        runs = {name: [] for name in variants}
        for _ in range(repeats):  # interleaved
            for name, how in variants.items():
                runs[name].append(run_toolbox(N, steps, y_star, how) if isinstance(how, str)
                                  else run_dompc(N, steps, y_star, how))
        base = runs["do-mpc (same options)"]
        base_wall, base_cpu = _median_of(base, "wall"), _median_of(base, "cpu")
        base_cost = closed_loop_cost(base[0], y_star, steps)
        for name, rr in runs.items():
            row = {"N": N, "controller": name, "wall_median_ms": 1e3 * _median_of(rr, "wall"),
                   "wall_p95_ms": 1e3 * _median_of(rr, "wall", lambda a: np.percentile(a, 95)),
                   "cpu_median_ms": 1e3 * _median_of(rr, "cpu"), "failures": rr[0]["failures"],
                   "cost": closed_loop_cost(rr[0], y_star, steps)}
            row["cost_vs_dompc_pct"] = 100 * (row["cost"] / base_cost - 1)
            row["dompc_over_this_wall"] = 1e3 * base_wall / row["wall_median_ms"]
            row["dompc_over_this_cpu"] = 1e3 * base_cpu / row["cpu_median_ms"]
            rows.append(row)
    show(f"NMPC per closed-loop step against do-mpc, paper plant regime one, {steps} steps, median of "
         f"{repeats} repeat(s)",
         f"{'N':>3} {'controller':22} {'wall med ms':>11} {'wall p95 ms':>11} {'CPU med ms':>10} {'fail':>4} "
         f"{'cost':>9} {'vs do-mpc':>9} {'do-mpc/this wall':>16} {'CPU':>7}",
         [f"{r['N']:>3} {r['controller']:22} {r['wall_median_ms']:11.3f} {r['wall_p95_ms']:11.3f} "
          f"{r['cpu_median_ms']:10.3f} {r['failures']:4d} {r['cost']:9.3f} {r['cost_vs_dompc_pct']:+8.3f}% "
          f"{r['dompc_over_this_wall']:15.1f}x {r['dompc_over_this_cpu']:6.1f}x" for r in rows],
         "vs do-mpc: closed-loop cost against do-mpc with the same options; target: >= 10x faster within 1 %.")
    return rows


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


def per_realization_step(controller: Controller, batch: int, steps: int, repeats: int,
                         scenario=None) -> tuple[float, float]:
    """Median (over repeats) of the median batched step over the computed steps, divided by B (ms)."""
    return _per_realization_step(controller, batch, steps, repeats, scenario)[:2]


def _per_realization_step(controller, batch, steps, repeats, scenario=None):
    scenario = dataclasses.replace(scenario or toolbox.scenarios.paper(), steps=steps)
    timed = dataclasses.replace(controller, law=Timed(inner=controller.law))
    walls, cpus = [], []
    for _ in range(repeats):
        res = toolbox.simulate(scenario, timed, seeds=batch)
        keep = slice(scenario.first_step + 2, None)
        walls.append(np.nanmedian(res.signals["bench_wall"][0, keep]))
        cpus.append(np.nanmedian(res.signals["bench_cpu"][0, keep]))
    return 1e3 * statistics.median(walls) / batch, 1e3 * statistics.median(cpus) / batch, res


def bench_batch(steps, repeats, dompc_ms, batches=(1, 20, 100)):
    def nmpc(solver):
        return Controller(law=nmpc_law(10, solver), label=f"NMPC {solver}")

    def qp(Nu):
        return ConstrainedIMFAPC.paper(Nu=Nu, u_min=-4.0, u_max=4.0, du_max=1.0, label=f"ConstrainedIMFAPC Nu={Nu}")

    controllers = [nmpc("sqp"), nmpc("rti"), qp(1), qp(3)]
    rows = []
    for ctrl in controllers:
        base = None
        for B in batches:
            wall, cpu = per_realization_step(ctrl, B, steps, repeats)
            base = base or (wall, cpu)
            row = {"controller": ctrl.label, "B": B, "wall_ms": wall, "cpu_ms": cpu,
                   "b1_over_this_wall": base[0] / wall, "b1_over_this_cpu": base[1] / cpu}
            if ctrl.label.startswith("NMPC") and dompc_ms:
                row["dompc_over_this_wall"] = dompc_ms[0] / wall
                row["dompc_over_this_cpu"] = dompc_ms[1] / cpu
            rows.append(row)
    def line(r):
        extra = (f"{r['dompc_over_this_wall']:15.1f}x {r['dompc_over_this_cpu']:6.1f}x"
                 if "dompc_over_this_wall" in r else "")
        return (f"{r['controller']:24} {r['B']:4d} {r['wall_ms']:8.4f} {r['cpu_ms']:8.4f} "
                f"{r['b1_over_this_wall']:12.1f}x {r['b1_over_this_cpu']:5.1f}x {extra}")

    show(f"Per realization-step time of the batched runs (paper scenario, {steps} steps, median over steps and "
         f"{repeats} repeat(s))",
         f"{'controller':24} {'B':>4} {'wall ms':>8} {'CPU ms':>8} {'B=1/this wall':>13} {'CPU':>6} "
         f"{'do-mpc/this wall':>16} {'CPU':>7}",
         [line(r) for r in rows],
         "targets: the QP at B = 100 >= 10x less per realization than at B = 1; NMPC at B = 20 >= 20x faster per "
         "realization-step than do-mpc's step (N = 10, same options, this run).")
    return rows


def bench_lti(steps, repeats, batches=(1, 100)):
    from toolbox.controllers import NMPC
    from toolbox.controllers.nmpc.models import LTIModel
    from toolbox.network import BernoulliDoS, Network, UniformQuantizer
    from toolbox.plants import ControlSystemPlant, PaperDisturbance, TransferFunction

    # comparisons/baselines/lti.toml's attacked scenario and NMPC tuning, the model exact (an LTIModel)
    system = TransferFunction(num=(0.2, 0.1), den=(1.0, -1.1, 0.3), dt=1)
    scenario = toolbox.Scenario(plant=ControlSystemPlant(system), reference=SquareWave(1.0, 100.0),
                                disturbance=PaperDisturbance(sin_amplitude=0.4, sin_period=20.0, sin_start=120,
                                                             sin_end=160, noise_amplitude=0.4, noise_start=240,
                                                             noise_end=280),
                                network=Network(attack=BernoulliDoS(0.5), quantizer=UniformQuantizer(step=0.2)),
                                steps=steps)
    cases = {"|u| <= 5": dict(u_min=-5.0, u_max=5.0), "and |Δu| <= 0.3": dict(u_min=-5.0, u_max=5.0, du_max=0.3)}
    rows = []
    for case, bounds in cases.items():
        for B in batches:
            out = {}
            for solver in ("sqp", "dense"):
                ctrl = NMPC(model=LTIModel(system), N=10, q=Q, w=W, solver=solver, **bounds)
                out[solver] = _per_realization_step(ctrl, B, steps, repeats, scenario)
            du = float(np.max(np.abs(out["dense"][2].u - out["sqp"][2].u)))
            calls = float(np.mean(out["dense"][2].solver_iterations[:, scenario.first_step:] > 0))
            for solver, (wall, cpu, _) in out.items():
                rows.append({"bounds": case, "B": B, "solver": solver, "wall_ms": wall, "cpu_ms": cpu,
                             "sqp_over_dense_cpu": out["sqp"][1] / out["dense"][1], "daqp_share": calls,
                             "max_abs_du_dense_vs_sqp": du})
    show(f"NMPC with an LTI model per realization-step ({steps} steps, lti.toml's attacked scenario, median over "
         f"the steps and "
         f"{repeats} repeat(s))",
         f"{'bounds':16} {'B':>4} {'solver':6} {'wall ms':>8} {'CPU ms':>8} {'sqp/dense CPU':>13} "
         f"{'DAQP share':>10} {'max |Δu|':>9}",
         [f"{r['bounds']:16} {r['B']:4d} {r['solver']:6} {r['wall_ms']:8.4f} {r['cpu_ms']:8.4f} "
          f"{r['sqp_over_dense_cpu']:12.1f}x {r['daqp_share']:10.2f} {r['max_abs_du_dense_vs_sqp']:9.1e}"
          for r in rows],
         "target: dense <= 0.01 ms per realization-step at B = 100; max |Δu| is sqp's tolerance (1e-6), the dense "
         "path is exact at the vertex.")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=("dompc", "batch", "lti", "all"), default="all")
    p.add_argument("--steps", type=int, default=400, help="closed-loop steps of the do-mpc part (default 400)")
    p.add_argument("--batch-steps", type=int, default=150, help="steps of the batch part (default 150)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="100 steps, one repeat")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    warnings.filterwarnings("ignore", module="do_mpc")
    steps, batch_steps, repeats = (100, 60, 1) if args.quick else (args.steps, args.batch_steps, args.repeats)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    out = {"steps": steps, "batch_steps": batch_steps, "repeats": repeats, "q": Q, "w": W, "u_min": U_MIN,
           "u_max": U_MAX, "du_max": DU_MAX, "ipopt_options": OURS}
    dompc_ms = None
    if args.part in ("dompc", "all"):
        out["dompc"] = bench_dompc(steps, repeats)
        ref = next(r for r in out["dompc"] if r["N"] == 10 and r["controller"] == "do-mpc (same options)")
        dompc_ms = (ref["wall_median_ms"], ref["cpu_median_ms"])
    if args.part in ("batch", "all"):
        out["batch"] = bench_batch(batch_steps, repeats, dompc_ms)
    if args.part in ("lti", "all"):
        out["lti"] = bench_lti(batch_steps, repeats)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "nmpc.json"
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
