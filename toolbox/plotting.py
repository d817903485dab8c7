"""Figures of results: signals of one realization, one signal of several controllers.

matplotlib's object-oriented API with the non-interactive Agg backend: nothing
opens a window and nothing depends on global pyplot state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

__all__ = ["new_figure", "plot_results", "plot_signal_comparison", "save_figure"]

_OUTPUT_SIGNALS = ("y_star", "y", "y_compensated", "y_received")
_SIGNAL_LABELS = {
    "y_star": "y*",
    "y": "y",
    "y_compensated": "y_c (compensated)",
    "y_received": "ŷ (decoded)",
    "u": "u",
    "h": "h (1 = arrived)",
    "d": "d",
    "phi": "φ̂",
}


def new_figure(rows: int = 1, height: float = 3.0) -> tuple[Figure, np.ndarray]:
    """A figure with ``rows`` stacked axes sharing the time axis; returns ``(fig, axes)``."""
    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def plot_results(results, realization: int = 0, signals=("y_star", "y", "y_compensated", "u"), axes=None) -> Figure:
    """Signals of one realization over time: outputs on the top axes, others below."""
    outputs = [s for s in signals if s in _OUTPUT_SIGNALS]
    others = [s for s in signals if s not in _OUTPUT_SIGNALS]
    n_axes = int(bool(outputs)) + len(others)
    if axes is None:
        fig, axes = new_figure(n_axes)
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    t = results.t
    k = 0
    if outputs:
        for s in outputs:
            style = {"y_star": dict(color="k", ls="--", lw=1.0)}.get(s, dict(lw=1.0))
            axes[0].plot(t, getattr(results, s)[realization], label=_SIGNAL_LABELS.get(s, s), **style)
        axes[0].set_ylabel("output")
        axes[0].legend(loc="upper right", fontsize="small")
        k = 1
    for s in others:
        ax = axes[k]
        data = getattr(results, s)[realization]
        (ax.step(t, data, where="post", lw=0.8) if s == "h" else ax.plot(t, data, lw=1.0))
        ax.set_ylabel(_SIGNAL_LABELS.get(s, s))
        k += 1
    axes[-1].set_xlabel("time t" if results.dt != 1 else "time step t")
    axes[0].set_title(f"{results.controller}, seed {int(results.seeds[realization])}")
    return fig


def plot_signal_comparison(results_list, signal: str, realization: int = 0, title: str | None = None,
                           reference: bool = False, ylabel: str | None = None) -> Figure:
    """One signal of several controllers on common axes (same seed index)."""
    fig, (ax,) = new_figure(1, 3.2)
    first = results_list[0]
    if reference:
        ax.plot(first.t, first.y_star[realization], color="k", ls="--", lw=1.0, label="y*")
    for res in results_list:
        data = res.error if signal == "error" else getattr(res, signal)
        ax.plot(res.t, data[realization], lw=0.9, label=res.controller)
    ax.set_xlabel("time t" if first.dt != 1 else "time step t")
    ax.set_ylabel(ylabel or _SIGNAL_LABELS.get(signal, signal))
    ax.legend(loc="upper right", fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def save_figure(fig: Figure, path, dpi: int = 130) -> Path:
    """Save a figure (PNG by the suffix) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
