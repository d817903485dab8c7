"""Whole studies before and after: two source trees measured side by side in one run.

    python comparisons/benchmarks/bench_studies.py --base DIR [--head DIR] [--repeats R] [--seeds K] [--only NAME ...]
    python comparisons/benchmarks/bench_studies.py --qp-paths [--repeats R]

``DIR`` is a checkout of another commit (e.g. ``git worktree add --detach /tmp/base <commit>``);
``--head`` defaults to this tree. Each item runs in a fresh subprocess whose working directory
is the tree, so ``python -m toolbox`` imports that tree's package:

* the studies ``comparisons/baselines/paper.toml``, ``comparisons/baselines/lti.toml`` (with
  its ``--import``), ``comparisons/constraints/constraints.toml`` and
  ``comparisons/model_based/model_based.toml`` at ``--seeds`` seeds (default 100), serial,
  with tables and figures, into a fresh output folder without a store
  (``python -m toolbox run FILE --seeds K --out TMP --quiet --no-store``);
* the paper's reproduction (``python -m toolbox reproduce paper --out TMP --quiet``, 100 seeds);
* the IMFAPC batch rate: closed-loop steps per CPU second of one ``toolbox.simulate`` of
  IMFAPC on the paper scenario at B = 1000 (``bench_batch.py``'s row, median of 5 in the
  subprocess).

``--qp-paths`` instead measures, in this process and tree, the constrained IMFAPC step's two paths
(``qp_path="dense"`` and ``"cvxpy"``) on the constraint study's bounds (paper scenario with its
disturbance, ``|u| <= 4``, ``|Δu| <= 1``, 300 steps): CPU ms per realization-step at B = 1 and 100
for Nu = 1 and 3, the paths alternating, medians of ``--repeats``, and the largest difference of
their inputs.

The two trees alternate within every repeat (base first in odd repeats, head first in even
ones, so that a drift of the machine's load falls on both). Wall time and CPU time (the
child's user + system, ``resource.getrusage``) are recorded; the table shows medians over the
repeats and the ratios head / base. The machine is shared: CPU time is the figure to
compare, wall time says what a user waited. Writes ``studies.json`` to
``results/benchmarks/`` (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[2]

#: name -> arguments of ``python -m toolbox`` (``{out}``: a fresh folder, ``{seeds}``: the seed count)
STUDIES = {
    "baselines/paper": ["run", "comparisons/baselines/paper.toml", "--seeds", "{seeds}"],
    "baselines/lti": ["run", "comparisons/baselines/lti.toml", "--import", "comparisons/baselines/lti_model.py",
                      "--seeds", "{seeds}"],
    "constraints": ["run", "comparisons/constraints/constraints.toml", "--seeds", "{seeds}"],
    "model_based": ["run", "comparisons/model_based/model_based.toml", "--seeds", "{seeds}"],
}
STUDY_TAIL = ["--out", "{out}", "--quiet", "--no-store"]
REPRODUCE = ["reproduce", "paper", "--out", "{out}", "--quiet"]

#: The IMFAPC batch rate, printed as one number by a subprocess in the tree.
RATE_SNIPPET = """
import statistics, time, warnings
import toolbox
from toolbox.controllers import IMFAPC
from toolbox.errors import TheoremConditionWarning
warnings.simplefilter("ignore", TheoremConditionWarning)
scenario, controller = toolbox.scenarios.paper(), IMFAPC.paper()
toolbox.simulate(scenario, controller, seeds=range(10))
times = []
for _ in range(5):
    start = time.process_time()
    toolbox.simulate(scenario, controller, seeds=range(1000))
    times.append(time.process_time() - start)
print(1000 * scenario.steps / statistics.median(times))
"""


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_item(tree: Path, name: str, seeds: int) -> dict:
    """One measurement of item ``name`` in ``tree``: wall and CPU seconds (and the rate for the rate item)."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    out = Path(tempfile.mkdtemp(prefix="bench_studies_"))
    try:
        if name == "IMFAPC batch rate":
            cmd = [sys.executable, "-c", RATE_SNIPPET]
        else:
            args = STUDIES[name] + STUDY_TAIL if name in STUDIES else REPRODUCE
            cmd = [sys.executable, "-m", "toolbox", *(a.format(out=out, seeds=seeds) for a in args)]
        cpu0, wall0 = _child_cpu(), time.perf_counter()
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - wall0, _child_cpu() - cpu0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if proc.returncode:
        raise SystemExit(f"{name} failed in {tree}:\n{proc.stderr[-2000:]}")
    row = {"wall_s": wall, "cpu_s": cpu}
    if name == "IMFAPC batch rate":
        row["steps_per_cpu_s"] = float(proc.stdout.split()[-1])
    return row


def qp_paths(repeats: int) -> list[dict]:
    """The constrained step's dense and cvxpy paths side by side (see the module docs)."""
    import dataclasses
    import warnings

    import numpy as np

    import toolbox
    from toolbox.controllers import ConstrainedIMFAPC
    from toolbox.errors import TheoremConditionWarning

    warnings.simplefilter("ignore", TheoremConditionWarning)
    scenario = dataclasses.replace(toolbox.scenarios.paper(disturbance=True), steps=300)
    rows = []
    for Nu in (1, 3):
        for batch in (1, 100):
            seeds = range(batch)
            times: dict[str, list[float]] = {"dense": [], "cvxpy": []}
            results = {}
            for r in range(repeats):
                for path in ("dense", "cvxpy") if r % 2 == 0 else ("cvxpy", "dense"):
                    ctrl = ConstrainedIMFAPC.paper(Nu=Nu, u_min=-4.0, u_max=4.0, du_max=1.0, qp_path=path)
                    start = time.process_time()
                    results[path] = toolbox.simulate(scenario, ctrl, seeds=seeds)
                    times[path].append((time.process_time() - start) / (batch * scenario.steps) * 1e3)
            dense, cvx = (statistics.median(times[k]) for k in ("dense", "cvxpy"))
            diff = float(np.nanmax(np.abs(results["dense"].u - results["cvxpy"].u)))
            rows.append({"Nu": Nu, "batch": batch, "dense_ms": dense, "cvxpy_ms": cvx, "ratio": cvx / dense,
                         "max_abs_u_difference": diff})
    return rows


def _describe(tree: Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (subprocess.CalledProcessError, FileNotFoundError):
        return "?"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", type=Path, help="the tree measured as 'before' (required unless --qp-paths)")
    p.add_argument("--head", type=Path, default=HERE, help="the tree measured as 'after' (default: this one)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seeds", type=int, default=100)
    items = [*STUDIES, "reproduce paper", "IMFAPC batch rate"]
    p.add_argument("--only", nargs="+", choices=items, default=items, metavar="NAME",
                   help=f"items to measure (default all: {', '.join(items)})")
    p.add_argument("--qp-paths", action="store_true", help="the constrained step's two paths (module docs)")
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    if args.qp_paths:
        rows = qp_paths(args.repeats)
        print(f"ConstrainedIMFAPC, |u| <= 4, |du| <= 1, paper scenario with disturbance, 300 steps; CPU ms per "
              f"realization-step, medians of {args.repeats}")
        print("| Nu | B | dense | cvxpy | cvxpy / dense | max \\|u_dense - u_cvxpy\\| |")
        print("| --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(f"| {r['Nu']} | {r['batch']} | {r['dense_ms']:.4f} | {r['cvxpy_ms']:.4f} | {r['ratio']:.0f} | "
                  f"{r['max_abs_u_difference']:.1e} |")
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "studies_qp_paths.json").write_text(json.dumps({"name": "studies_qp_paths", "rows": rows,
                                                                    "repeats": args.repeats}, indent=2))
        return 0
    if args.base is None:
        p.error("--base is required (unless --qp-paths)")
    trees = {"base": args.base.resolve(), "head": args.head.resolve()}
    runs: dict[str, dict[str, list]] = {name: {"base": [], "head": []} for name in args.only}
    for r in range(args.repeats):
        order = ("base", "head") if r % 2 == 0 else ("head", "base")
        for name in args.only:
            for side in order:
                row = run_item(trees[side], name, args.seeds)
                runs[name][side].append(row)
                print(f"repeat {r + 1} {side:4s} {name:18s} wall {row['wall_s']:7.1f} s  cpu {row['cpu_s']:7.1f} s",
                      file=sys.stderr, flush=True)
    table = []
    for name, sides in runs.items():
        row = {"item": name}
        for side in ("base", "head"):
            for key in sides[side][0]:
                row[f"{side}_{key}"] = statistics.median(v[key] for v in sides[side])
        for key in sides["base"][0]:
            row[f"ratio_{key}"] = row[f"head_{key}"] / row[f"base_{key}"]
        table.append(row)
    load = os.getloadavg()
    print(f"base {trees['base']} ({_describe(trees['base'])}), head {trees['head']} ({_describe(trees['head'])}); "
          f"{args.seeds} seeds, medians of {args.repeats} repeats; load average at the end {load[0]:.1f}")
    print("| item | base wall s | head wall s | head/base wall | base CPU s | head CPU s | head/base CPU |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for row in table:
        print(f"| {row['item']} | {row['base_wall_s']:.1f} | {row['head_wall_s']:.1f} | {row['ratio_wall_s']:.2f} | "
              f"{row['base_cpu_s']:.1f} | {row['head_cpu_s']:.1f} | {row['ratio_cpu_s']:.2f} |")
    for row in table:
        if "base_steps_per_cpu_s" in row:
            print(f"IMFAPC batch rate (B = 1000, steps per CPU s): base {row['base_steps_per_cpu_s']:,.0f}, "
                  f"head {row['head_steps_per_cpu_s']:,.0f}, head/base {row['ratio_steps_per_cpu_s']:.3f}")
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"name": "studies", "base": {"tree": str(trees["base"]), "commit": _describe(trees["base"])},
              "head": {"tree": str(trees["head"]), "commit": _describe(trees["head"])}, "seeds": args.seeds,
              "repeats": args.repeats, "table": table, "runs": runs, "loadavg_end": load,
              "python": platform.python_version(), "machine": platform.machine()}
    (args.out / "studies.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
