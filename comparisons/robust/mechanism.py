"""Why IMFAPC diverges under heavy attack, shown on one run, and what the robust variant changes.

    python comparisons/robust/mechanism.py [--out DIR] [--hbar 0.2] [--seeds K]

Runs IMFAPC (the paper's parameters, no input bounds) on the paper's scenario at a low
arrival probability h̄ for seeds 0 ... K-1, picks the diverging run with the median
divergence time (not hand-picked) and draws, for the whole run (symlog) and a zoom
around the onset: the output y, the compensated output y_c and the decoded ŷ; the
input u and its increment Δu; the PPD estimate the law used and the value (16) gave
before the reset (17); the arrival flags h(t). The same attack realization under
``IMFAPC.robust()`` is drawn beside it. Writes to DIR (default ``results/robust``):

* ``mechanism_h<hbar>.png``: the diverging run;
* ``robust_h<hbar>.png``: the same attack realization under the robust variant;
* ``mechanism.md``: the statistics quoted on the robustness page (over the stale steps
  of every diverging run before it diverged), two controlled experiments (one packet
  every k steps, ``ScheduleDoS``; one burst of L losses across a reference step) and the
  decomposition: the estimator (paper / gated) × the law at stale steps, at four h̄,
  and the hold law with either estimator for three initial estimates φ̂(1).

``docs/figures/mechanism_h0.2.png`` and ``docs/figures/robust_h0.2.png`` are the two
figures of the default run (``--dpi 70``).
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.errors import TheoremConditionWarning
from toolbox.network import BernoulliDoS, ScheduleDoS
from toolbox.plotting import save_figure
from toolbox.studies.tables import to_markdown


def attacked(hbar: float, attack=None, steps: int | None = None):
    sc = toolbox.scenarios.paper()
    sc = dataclasses.replace(sc, network=dataclasses.replace(sc.network, attack=attack or BernoulliDoS(hbar)))
    return sc if steps is None else dataclasses.replace(sc, steps=steps)


def raw_estimate(res, b: int, law, first: int) -> tuple[np.ndarray, np.ndarray]:
    """(16) before the reset (17) for realization ``b``, and where (17) reset it."""
    phi, u, dy = res.phi[b], res.u[b], res.dy_received[b]
    raw = np.full(phi.size, np.nan)
    reset = np.zeros(phi.size, bool)
    for t in range(first, phi.size):
        if not np.isfinite(phi[t]):
            break
        prev = law.phi0 if t == first else phi[t - 1]
        du = u[t - 1] - u[t - 2]
        raw[t] = prev + law.eta * du / (law.mu + du * du) * (dy[t] - prev * du)
        reset[t] = abs(raw[t]) <= law.eps or abs(du) <= law.eps or np.sign(raw[t]) != np.sign(law.phi0)
    return raw, reset


def _shade(ax, h, t0, t1):
    stale = ~h[t0:t1 + 1].astype(bool)
    edges = np.flatnonzero(np.diff(np.r_[0, stale.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t0 + a - 0.5, t0 + b - 0.5, color="0.88", lw=0, zorder=0)


def trace_figure(res, b: int, law, windows, title: str, raw=None):
    """Output, input, estimate and arrivals of realization ``b`` over the given time windows."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 9), layout="constrained")
    axs = fig.subplots(4, len(windows), sharex="col", squeeze=False, gridspec_kw=dict(height_ratios=[3, 2, 2, 0.6]))
    h = res.h[b]
    for col, (t0, t1, symlog) in enumerate(windows):
        t = np.arange(t0, t1 + 1)
        sl = slice(t0, t1 + 1)
        ax = axs[0, col]
        _shade(ax, h, t0, t1)
        ax.plot(t, res.y_star[b, sl], "k--", lw=1, label="y*")
        ax.plot(t, res.y[b, sl], "C0", lw=1.2, label="y (plant)")
        ax.step(t, res.y_compensated[b, sl], "C1", where="post", lw=1.2, label="y_c (hold-last)")
        ax.plot(t, res.y_received[b, sl], "C3.", ms=3, label="ŷ (decoded)")
        ax.set_ylabel("output")
        ax = axs[1, col]
        _shade(ax, h, t0, t1)
        ax.step(t, res.u[b, sl], "C2", where="post", lw=1.2, label="u")
        ax.step(t, np.diff(res.u[b, t0 - 1:t1 + 1]), "C4", where="post", lw=0.8, label="Δu")
        ax.set_ylabel("input")
        ax = axs[2, col]
        _shade(ax, h, t0, t1)
        ax.plot(t, res.phi[b, sl], "C0o-", ms=3, lw=0.8, label="φ̂ used by the law")
        if raw is not None:
            ax.plot(t, np.abs(raw[0][sl]), "C3x", ms=4, label="|φ̂| from (16), before (17)")
            rs = raw[1][sl]
            ax.plot(t[rs], np.full(rs.sum(), law.phi0), "k|", ms=10, label="reset (17) to φ̂(1)")
        ax.set_yscale("log")
        ax.set_ylabel("PPD estimate")
        ax = axs[3, col]
        ax.bar(t, h[sl].astype(int), width=1.0, color="C0")
        ax.set_ylim(0, 1.2)
        ax.set_yticks([0, 1])
        ax.set_ylabel("h(t)")
        ax.set_xlabel("t")
        if symlog:
            for a in axs[:2, col]:
                a.set_yscale("symlog", linthresh=10)
    for a in axs[:3, 0]:
        a.legend(loc="upper left", fontsize=7)
    axs[0, 0].set_title(title)
    if len(windows) > 1:
        axs[0, 1].set_title(f"zoom t = {windows[1][0]} … {windows[1][1]} (linear); grey: packet lost, y_c held")
    return fig


def stale_statistics(res, law, first: int) -> dict:
    """Over the stale steps of every diverging run, before it diverged."""
    stats = dict(stale=0, reset=0, collapsed=0, repeated=0, after_gap=[])
    for b in np.flatnonzero(res.diverged):
        end = int(res.diverged_at[b]) - 1
        raw, reset = raw_estimate(res, b, law, first)
        h, phi, u = res.h[b], res.phi[b], res.u[b]
        for t in range(first + 1, end):
            du, du_prev = u[t] - u[t - 1], u[t - 1] - u[t - 2]
            if not h[t]:
                stats["stale"] += 1
                stats["reset"] += bool(reset[t])
                stats["collapsed"] += bool(not reset[t] and 0 < phi[t] < 0.1)
                stats["repeated"] += bool(du_prev != 0 and abs(du - du_prev) <= 0.01 * abs(du_prev))
            elif t >= first + 3 and not h[t - 1] and not h[t - 2] and not h[t - 3]:
                stats["after_gap"].append(phi[t])
    n = max(stats["stale"], 1)
    return {"stale steps": stats["stale"], "φ̂ reset to φ̂(1)": f"{stats['reset'] / n:.0%}",
            "φ̂ collapsed (0 < φ̂ < 0.1, no reset)": f"{stats['collapsed'] / n:.0%}",
            "Δu(t) repeats Δu(t-1) within 1 %": f"{stats['repeated'] / n:.0%}",
            "median φ̂ at the first arrival after ≥ 3 losses": f"{np.median(stats['after_gap']):.3g}"}


def periodic(controllers, ks=range(1, 11)) -> list[dict]:
    """One packet every k steps (a deterministic attack): MAE, or the step of divergence."""
    rows = []
    for k in ks:
        mask = np.arange(1001) % k == 0
        row = {"k": k}
        for label, c in controllers.items():
            r = toolbox.simulate(attacked(0.0, ScheduleDoS(mask)), c, seeds=[0])
            row[label] = f"diverged at t = {r.diverged_at[0]}" if r.diverged[0] else f"{r.metrics().mae.iloc[0]:.3g}"
        rows.append(row)
    return rows


def burst(controllers, lengths=(0, 2, 4, 6, 8, 12, 16, 24)) -> list[dict]:
    """One burst of L losses from t = 297 (the reference flips at t = 301): peak abs(e) in t = 297 … 399."""
    rows = []
    for L in lengths:
        mask = np.ones(421, bool)
        mask[297:297 + L] = False
        row = {"L": L}
        for label, c in controllers.items():
            r = toolbox.simulate(attacked(0.0, ScheduleDoS(mask), steps=420), c, seeds=[0])
            row[f"{label}: peak abs(e)"] = f"{np.nanmax(np.abs(r.y_star[0, 297:400] - r.y[0, 297:400])):.3g}"
            row[f"{label}: peak abs(u)"] = f"{np.nanmax(np.abs(r.u[0, 297:400])):.3g}"
        rows.append(row)
    return rows


def decomposition(hbars=(0.1, 0.2, 0.3, 0.5), seeds=range(100)) -> list[dict]:
    """Which change removes the divergence: estimator (paper / gated) × law at stale steps."""
    rows = []
    for gate in (False, True):
        for stale in (None, "hold", "predict"):
            row = {"estimator": "gated" if gate else "paper", "stale": stale or "None (paper)"}
            controller = IMFAPC.paper(stale=stale, gate_estimator=gate)
            for hbar in hbars:
                m = toolbox.simulate(attacked(hbar), controller, seeds=seeds).metrics()
                ok = ~m["diverged"]
                mae = f"{m.loc[ok, 'mae'].mean():.3g}" if ok.any() else "n/a"
                row[f"h̄ = {hbar}"] = f"{int(m['diverged'].sum())} / {mae}"
            rows.append(row)
    return rows


def phi0_sensitivity(hbars=(0.1, 0.5), phi0s=(0.5, 1.5, 6.0), seeds=range(100)) -> list[dict]:
    """The hold law with the paper's estimator or the gated one, for several initial estimates."""
    rows = []
    for hbar in hbars:
        for phi0 in phi0s:
            row = {"h̄": hbar, "φ̂(1)": phi0}
            for gate in (False, True):
                controller = IMFAPC.paper(stale="hold", gate_estimator=gate, phi0=phi0)
                m = toolbox.simulate(attacked(hbar), controller, seeds=seeds).metrics()
                ok = ~m["diverged"]
                row[f"{'gated' if gate else 'paper'} estimator"] = (
                    f"{int(m['diverged'].sum())} / {m.loc[ok, 'mae'].mean():.3g}" if ok.any() else "all diverged")
            rows.append(row)
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("results/robust"))
    p.add_argument("--hbar", type=float, default=0.2)
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--dpi", type=int, default=70)
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", TheoremConditionWarning)
    sc = attacked(args.hbar)
    paper, robust = IMFAPC.paper(), IMFAPC.robust()
    res = toolbox.simulate(sc, paper, seeds=range(args.seeds))
    diverging = np.flatnonzero(res.diverged)
    if diverging.size == 0:
        raise SystemExit(f"no run diverged at h̄ = {args.hbar} over {args.seeds} seeds")
    b = int(diverging[np.argsort(res.diverged_at[diverging], kind="stable")][diverging.size // 2])
    end = int(res.diverged_at[b])
    e = res.y_star[b] - res.y[b]
    onset = int(np.flatnonzero(np.abs(e[sc.first_step:]) > 15)[0] + sc.first_step)
    zoom = (max(sc.first_step, onset - 35), min(end, onset + 25))
    windows = [(sc.first_step, end, True), (*zoom, False)]
    raw = raw_estimate(res, b, paper.law, sc.first_step)
    title = f"IMFAPC (paper), h̄ = {args.hbar}, seed {res.seeds[b]}: diverges at t = {end} (symlog)"
    paths = [save_figure(trace_figure(res, b, paper.law, windows, title, raw), args.out / f"mechanism_h{args.hbar}.png",
                         dpi=args.dpi)]
    rob = toolbox.simulate(sc, robust, seeds=[int(res.seeds[b])])
    title = f"IMFAPC.robust(), the same attack realization (h̄ = {args.hbar}, seed {res.seeds[b]})"
    paths.append(save_figure(trace_figure(rob, 0, robust.law, [(sc.first_step, 1000, False), (*zoom, False)], title),
                             args.out / f"robust_h{args.hbar}.png", dpi=args.dpi))

    controllers = {"IMFAPC": paper, "IMFAPC robust": robust, "IMFAPC robust (predict)": IMFAPC.robust(stale="predict")}
    stats = stale_statistics(res, paper.law, sc.first_step)
    text = [f"# Mechanism of IMFAPC's divergence (h̄ = {args.hbar}, seeds 0-{args.seeds - 1})", "",
            f"{int(res.diverged.sum())} of {args.seeds} runs diverged; the run drawn is seed {res.seeds[b]} "
            f"(median divergence time among them, t = {end}).", "",
            "## At the stale steps of the diverging runs (before they diverged)", "",
            to_markdown(_frame([stats])), "## One packet every k steps (ScheduleDoS, seed irrelevant): MAE", "",
            to_markdown(_frame(periodic(controllers))),
            "## One burst of L losses from t = 297 (the reference flips at t = 301)", "",
            to_markdown(_frame(burst(controllers))),
            f"## Which change removes the divergence (diverged of {args.seeds} / MAE of the others)", "",
            to_markdown(_frame(decomposition(seeds=range(args.seeds)))),
            f"## stale = 'hold': the paper's or the gated estimator, by φ̂(1) (diverged of {args.seeds} / MAE)", "",
            to_markdown(_frame(phi0_sensitivity(seeds=range(args.seeds))))]
    (args.out / "mechanism.md").write_text("\n".join(text), encoding="utf-8")
    print("\n".join(text))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _frame(rows):
    import pandas as pd

    return pd.DataFrame(rows)


if __name__ == "__main__":
    raise SystemExit(main())
