"""Benchmark: a 10-point x 100-seed sweep of the four data-driven controllers.

Measures, side by side in one run, the closed-loop steps per second of

* the batch kernel: one ``simulate`` per controller at B = points x seeds (every
  realization of the sweep in one batch, at the first grid point: the rate the loop
  reaches, without a study around it);
* the study run per point (``batch_points=False``: one ``simulate`` per chunk, i.e. per
  grid point and seed block);
* the study with its grid points merged (the default: points that differ only in the
  attack run as one batch, :mod:`toolbox.studies.batching`);

and the wall time of the same study

* serial, all in memory (no results store, merged points): the reference;
* serial with the results store (.npz chunks, atomic writes, checksums);
* joblib, 2 local processes, with the store;
* Dask, a LocalCluster of 2 single-threaded worker processes, with the store
  (cluster start-up timed separately);
* a rerun that finds every chunk finished (the cost of resuming);
* the store's own work alone: writing every chunk of the sweep to a fresh store
  and reading them all back with their checks (independent of the simulation
  time, so it stays meaningful on a loaded machine).

Each figure is the median of ``--repeats`` runs (a fresh store folder each time).
Every mode must give the same rows bit for bit; the script checks it.

Usage::

    python comparisons/benchmarks/bench_sweep.py [--out DIR] [--quick] [--repeats R] [--rates-only]
        [--axis arrival_prob|lam]

Writes ``sweep.json`` to ``results/benchmarks/`` (or ``--out DIR``) and prints a table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import pandas as pd

import toolbox
from toolbox import simulate
from toolbox.controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC
from toolbox.errors import TheoremConditionWarning
from toolbox.results import package_versions
from toolbox.studies import Study, StudyEntry, run_chunk, run_study
from toolbox.studies.store import ResultStore

#: The swept parameter (``--axis``): the attack's arrival probability, or a law's number (lam).
AXES = {
    "arrival_prob": ("network.attack.arrival_prob", lambda i: round(0.45 + 0.05 * i, 4)),
    "lam": ("controller.lam", lambda i: 10.0 + 5.0 * i),
}


def make_study(points: int, seeds: int, chunk_seeds: int, steps: int, axis: str = "arrival_prob") -> Study:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        controllers = (MFAC.paper(), MFAPC.paper(), QDDMFAPC.paper(), IMFAPC.paper())
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=steps)
    entries = tuple(StudyEntry(c, ("paper",)) for c in controllers)
    key, value = AXES[axis]
    return Study("bench_sweep", {"paper": base}, entries, tuple(range(seeds)), chunk_seeds=chunk_seeds,
                 grid={key: [value(i) for i in range(points)]})


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    p.add_argument("--quick", action="store_true", help="4 points x 20 seeds x 300 steps")
    p.add_argument("--repeats", type=int, default=3, help="runs per mode (median reported, default 3)")
    p.add_argument("--rates-only", action="store_true", help="only the kernel, per-point and merged rates")
    p.add_argument("--axis", choices=sorted(AXES), default="arrival_prob",
                   help="the swept parameter: the attack's arrival probability (default) or the laws' lam")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be >= 1")
    points, seeds, steps = (4, 20, 300) if args.quick else (10, 100, 1000)
    chunk_seeds = 25 if not args.quick else 10
    study = make_study(points, seeds, chunk_seeds, steps, args.axis)
    n_chunks = len(study.chunks())
    rates, rate_times, identical = _rates(study, points * seeds, args.repeats)
    if args.rates_only:
        doc = {"benchmark": "sweep", "config": {"axis": args.axis, "points": points, "seeds": seeds, "controllers": 4,
                                                 "steps": steps,
                                                 "chunks": n_chunks, "chunk_seeds": chunk_seeds,
                                                 "repeats": args.repeats},
               "rate_times_s": rate_times, "steps_per_s": rates, "identical_rows": bool(identical),
               "machine": {"cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
                           "platform": platform.platform()}, "versions": package_versions()}
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "sweep.json").write_text(json.dumps(doc, indent=1))
        print(f"identical rows, merged and per point: {identical}")
        return 0 if identical else 1

    from distributed import Client, LocalCluster

    times: dict[str, list[float]] = {k: [] for k in ("memory", "store", "joblib", "dask", "resume", "write", "read")}
    chunks = study.chunks()
    frames = [run_chunk(c) for c in chunks]
    reference = None
    identical = True
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        root = Path(tmp)
        cluster_start, (cluster, client) = timed(lambda: _cluster(LocalCluster, Client))
        try:
            # Warm-up: imports, the loky pool and the Dask workers' imports are not part of the figures.
            run_study(study, store=False, backend="joblib", workers=2)
            run_study(study, store=False, backend="dask", scheduler=client)
            for r in range(args.repeats):
                t, out = timed(lambda: run_study(study, store=False))
                times["memory"].append(t)
                reference = out.runs if reference is None else reference
                modes = (("store", {"backend": "serial"}), ("joblib", {"backend": "joblib", "workers": 2}),
                         ("dask", {"backend": "dask", "scheduler": client}))
                for name, kw in modes:
                    folder = root / f"{name}{r}"  # a fresh store: every chunk is computed and written
                    t, out = timed(lambda folder=folder, kw=kw: run_study(study, store=folder, **kw))
                    times[name].append(t)
                    identical &= out.computed == n_chunks and out.runs.equals(reference)
                t, out = timed(lambda folder=root / f"store{r}": run_study(study, store=folder))
                times["resume"].append(t)
                identical &= out.reused == n_chunks and out.runs.equals(reference)
                t, store = timed(lambda r=r: _write_all(root / f"direct{r}", study, chunks, frames))
                times["write"].append(t)
                t, back = timed(lambda store=store: [store.load(c.id, seeds=c.seeds, rows=c.rows) for c in chunks])
                times["read"].append(t)
                identical &= all(b is not None and b.equals(f) for b, f in zip(back, frames))
            store_bytes = sum(f.stat().st_size for f in (root / "store0").rglob("*") if f.is_file())
        finally:
            client.close()
            cluster.close()

    med = {k: statistics.median(v) for k, v in times.items()}
    rows = [
        ("serial, in memory", "memory", "reference"),
        ("serial + store", "store", f"{med['store'] / med['memory']:.3f} x memory"),
        ("joblib, 2 processes + store", "joblib", f"{med['store'] / med['joblib']:.2f} x speed-up vs serial+store"),
        ("dask LocalCluster, 2 workers + store", "dask",
         f"{med['store'] / med['dask']:.2f} x speed-up vs serial+store"),
        ("rerun, every chunk finished", "resume", f"{med['resume'] / med['memory']:.3f} x memory"),
        ("store alone: write every chunk", "write", f"{med['write'] / med['memory']:.3f} x memory"),
        ("store alone: read + check every chunk", "read", f"{med['read'] / med['memory']:.3f} x memory"),
    ]
    overhead = med["store"] - med["memory"]
    table = pd.DataFrame(
        [(label, f"{med[k]:.3f}", f"{min(times[k]):.3f}", f"{max(times[k]):.3f}", note) for label, k, note in rows],
        columns=["mode", "median s", "min s", "max s", "ratio"],
    )
    print(f"\nbench_sweep: {points} points x {seeds} seeds x 4 controllers, T = {steps}, "
          f"{n_chunks} chunks of {chunk_seeds} seeds; median of {args.repeats} runs; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}\n")
    print(table.to_string(index=False))
    print(f"\nstore overhead, end to end (serial + store - in memory): {overhead:+.3f} s "
          f"({100 * overhead / med['memory']:+.1f} %)")
    print(f"store overhead, its own work (write + read): {med['write'] + med['read']:.3f} s "
          f"({100 * (med['write'] + med['read']) / med['memory']:.1f} % of the in-memory run), "
          f"{1e3 * med['write'] / n_chunks:.2f} ms per chunk written, {1e3 * med['read'] / n_chunks:.2f} ms read; "
          f"store size {store_bytes / 1024:.0f} KiB")
    print(f"Dask LocalCluster start-up: {cluster_start:.2f} s (not in the figures above)")
    print(f"identical rows across modes: {identical}")

    doc = {
        "benchmark": "sweep",
        "config": {"points": points, "seeds": seeds, "controllers": 4, "steps": steps,
                   "chunks": n_chunks, "chunk_seeds": chunk_seeds, "repeats": args.repeats},
        "rate_times_s": rate_times,
        "steps_per_s": rates,
        "times_s": times,
        "median_s": med,
        "store_overhead_s": overhead,
        "store_overhead_fraction": overhead / med["memory"],
        "store_write_ms_per_chunk": 1e3 * med["write"] / n_chunks,
        "store_read_ms_per_chunk": 1e3 * med["read"] / n_chunks,
        "store_own_work_fraction": (med["write"] + med["read"]) / med["memory"],
        "store_bytes": store_bytes,
        "speedup_joblib_vs_serial_store": med["store"] / med["joblib"],
        "speedup_dask_vs_serial_store": med["store"] / med["dask"],
        "dask_cluster_start_s": cluster_start,
        "identical_rows": bool(identical),
        "machine": {"cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "platform": platform.platform()},
        "versions": package_versions(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "sweep.json"
    path.write_text(json.dumps(doc, indent=1))
    print(f"wrote {path}")
    return 0 if identical else 1


def _rates(study: Study, batch: int, repeats: int):
    """Closed-loop steps per second of the kernel (one simulate per controller at ``batch``
    realizations), the per-point study and the merged study: medians of ``repeats``, printed."""
    controllers = [e.controller for e in study.entries]
    scenario = study.resolved("paper", 0)[0]
    total = len(controllers) * batch * scenario.steps  # closed-loop steps of the sweep, and of the kernel's batch
    kinds = {
        "kernel": lambda: [simulate(scenario, c, seeds=batch) for c in controllers],
        "per point": lambda: run_study(study, store=False, batch_points=False),
        "merged": lambda: run_study(study, store=False),
    }
    times: dict[str, list[float]] = {k: [] for k in kinds}
    outs = {}
    for _ in range(repeats):  # interleaved, so that a change of the machine's load meets every mode
        for name, fn in kinds.items():
            t, outs[name] = timed(fn)
            times[name].append(t)
    identical = outs["merged"].runs.equals(outs["per point"].runs)
    med = {k: statistics.median(v) for k, v in times.items()}
    rates = {k: total / v for k, v in med.items()}
    table = pd.DataFrame(
        [(name, f"{med[name]:.3f}", f"{rates[name] / 1e6:.3f}", f"{rates[name] / rates['kernel']:.3f}")
         for name in kinds],
        columns=["path", "median s", "M steps/s", "x kernel"])
    print(f"\nsweep rates: {len(controllers)} controllers x {batch} realizations x {scenario.steps} steps "
          f"({total / 1e6:.1f} M closed-loop steps); median of {repeats}; load average {os.getloadavg()[0]:.2f}\n")
    print(table.to_string(index=False))
    print(f"merged / per point: {rates['merged'] / rates['per point']:.2f} x")
    return rates, times, identical


def _write_all(folder, study, chunks, frames) -> ResultStore:
    store = ResultStore(folder, study.name, study.config(strict=True), readable=study.config())
    for chunk, frame in zip(chunks, frames):
        store.save(chunk.id, frame, config=chunk.config(), seeds=chunk.seeds)
    return store


def _cluster(LocalCluster, Client):
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    return cluster, Client(cluster)


if __name__ == "__main__":
    raise SystemExit(main())
