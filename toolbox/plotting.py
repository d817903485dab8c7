"""Figures of results: signals of one realization, one signal of several controllers.

matplotlib's object-oriented API with the non-interactive Agg backend: nothing
opens a window and nothing depends on global pyplot state.

Figures a reader can read: up to 16 controllers get distinct colour and line-style
pairs (:func:`controller_styles`); more than eight controllers of several families are
drawn in one panel per family (the MFAC family, NMPC, DeePC, the classic baselines);
axis labels name the signal; legends sit outside the data; arrival flags are drawn as
a timeline of lost packets and the arrival rate (:func:`plot_arrivals`), not as a bar
code of a thousand steps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

__all__ = ["new_figure", "controller_styles", "family_of", "plot_results", "plot_signal_comparison", "plot_arrivals",
           "legend_outside", "save_figure"]

_OUTPUT_SIGNALS = ("y_star", "y", "y_compensated", "y_received")
_SIGNAL_LABELS = {
    "y_star": "y*",
    "y": "output y",
    "y_compensated": "y_c (compensated)",
    "y_received": "ŷ (decoded)",
    "u": "input u",
    "error": "tracking error e = y* - y",
    "h": "h (1 = arrived)",
    "d": "d",
    "phi": "φ̂",
}


#: Eight colours that stay apart (tab10 without its grey and olive), then the same eight
#: dashed: 16 controllers, each its own pair; a 17th starts again dotted.
_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
_LINESTYLES = ("-", "--", ":")
#: Panels by family when a comparison has more controllers than this.
_MAX_PER_PANEL = 8
_FAMILIES = {"mfac": "MFAC family", "nmpc": "model-based (NMPC)", "deepc": "DeePC", "classic": "classic (PID, LQI)"}


def controller_styles(n: int) -> list[dict]:
    """``n`` matplotlib line styles (``color``, ``linestyle``), distinct for ``n <= 16``."""
    return [{"color": _COLOURS[i % len(_COLOURS)], "linestyle": _LINESTYLES[(i // len(_COLOURS)) % len(_LINESTYLES)]}
            for i in range(n)]


def family_of(results) -> str:
    """The controller family of a result, from its law's kind (``"other"`` for a user's law)."""
    from .registry import kinds

    kind = ((results.metadata.get("controller") or {}).get("law") or {}).get("kind")
    parts = getattr(kinds("law").get(kind), "__module__", "").split(".")
    return _FAMILIES.get(parts[2], "other") if len(parts) > 2 and parts[1] == "controllers" else "other"


def legend_outside(ax, **kwargs) -> None:
    """A legend to the right of the axes, off the data (constrained layout makes room)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small", frameon=False,
              **kwargs)


def _time_label(dt: float) -> str:
    return "time step t" if dt == 1 else "time t (plant time unit)"


def new_figure(rows: int = 1, height: float = 3.0) -> tuple[Figure, np.ndarray]:
    """A figure with ``rows`` stacked axes sharing the time axis; returns ``(fig, axes)``."""
    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def _channel_count(arrays) -> int:
    """The channels of a signal of one realization, ``(T + 1,)`` (1) or ``(T + 1, C)``."""
    return 1 if np.ndim(arrays[0]) == 1 else np.shape(arrays[0])[1]


def _channel(data: np.ndarray, c: int) -> np.ndarray:
    return data if data.ndim == 1 else data[:, c]


def _suffix(count: int, c: int) -> str:
    return "" if count == 1 else f"[{c}]"


def plot_results(results, realization: int = 0, signals=("y_star", "y", "y_compensated", "u"), axes=None) -> Figure:
    """Signals of one realization over time: outputs on the top axes, others below.

    With several channels, a panel per channel: one per output channel for the output
    signals, then each other signal's channels (``u[0]``, ``u[1]``, ...) one per panel.
    """
    outputs = [s for s in signals if s in _OUTPUT_SIGNALS]
    others = [s for s in signals if s not in _OUTPUT_SIGNALS]
    data = {s: np.asarray(getattr(results, s)[realization]) for s in signals}
    ny = _channel_count([data[s] for s in outputs]) if outputs else 0
    widths = {s: _channel_count([data[s]]) for s in others}
    n_axes = ny + sum(widths.values())
    if axes is None:
        fig, axes = new_figure(n_axes, 3.0 if n_axes <= 2 else 2.2)
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    t = results.t
    k = 0
    for c in range(ny):
        for s in outputs:
            style = {"y_star": dict(color="k", ls="--", lw=1.0)}.get(s, dict(lw=1.0))
            axes[k].plot(t, _channel(data[s], c), label=_SIGNAL_LABELS.get(s, s), **style)
        axes[k].set_ylabel(f"output y{_suffix(ny, c)}")
        legend_outside(axes[k])
        k += 1
    for s in others:
        for c in range(widths[s]):
            ax = axes[k]
            series = _channel(data[s], c)
            (ax.step(t, series, where="post", lw=0.8) if s == "h" else ax.plot(t, series, lw=1.0))
            ax.set_ylabel(_SIGNAL_LABELS.get(s, s) + _suffix(widths[s], c))
            k += 1
    axes[-1].set_xlabel(_time_label(results.dt))
    axes[0].set_title(f"{results.controller}, seed {int(results.seeds[realization])}")
    return fig


def plot_signal_comparison(results_list, signal: str, realization: int = 0, title: str | None = None,
                           reference: bool = False, ylabel: str | None = None) -> Figure:
    """One signal of several controllers (same seed index), each in its own colour and
    line style; more than eight controllers of several families get one panel per family,
    and a signal of several channels one panel per channel (and family)."""
    groups: dict[str, list] = {}
    many = len(results_list) > _MAX_PER_PANEL
    for res in results_list:
        groups.setdefault(family_of(res) if many else "", []).append(res)
    series = {res.controller: np.asarray((res.error if signal == "error" else getattr(res, signal))[realization])
              for res in results_list}
    channels = _channel_count(list(series.values()))
    panels = [(family, members, c) for c in range(channels) for family, members in groups.items()]
    fig, axes = new_figure(len(panels), 3.2 if len(panels) == 1 else 2.4)
    styles = dict(zip((r.controller for r in results_list), controller_styles(len(results_list))))
    first = results_list[0]
    for ax, (family, members, c) in zip(axes, panels):
        if reference:
            ax.plot(first.t, _channel(np.asarray(first.y_star[realization]), c), color="k", ls="--", lw=1.0,
                    label="y*")
        scale = _robust_scale([_channel(data, c) for data in series.values()])
        for res in members:
            data = _channel(series[res.controller], c)
            off = scale is not None and np.nanmax(np.abs(data), initial=0.0) > scale
            ax.plot(res.t, data, lw=0.9, label=res.controller + (" (off scale)" if off else ""),
                    **styles[res.controller])
        if scale is not None:
            low, high = ax.get_ylim()
            ax.set_ylim(max(low, -scale), min(high, scale))
        ax.set_ylabel((ylabel or _SIGNAL_LABELS.get(signal, signal)) + _suffix(channels, c))
        if family:
            ax.set_title(family, fontsize="medium", loc="left")
        legend_outside(ax)
    axes[-1].set_xlabel(_time_label(first.dt))
    if title:
        fig.suptitle(title)
    return fig


def _robust_scale(series) -> float | None:
    """A y-range that a few diverging lines do not flatten: three times the median of the
    lines' peaks, or None when no line goes past it (the axes then keep their limits)."""
    peaks = np.array([np.nanmax(np.abs(s), initial=0.0) for s in series])
    peaks = peaks[np.isfinite(peaks)]
    if peaks.size == 0 or np.median(peaks) == 0:
        return None
    scale = 3.0 * float(np.median(peaks))
    return scale if peaks.max() > scale else None


def plot_arrivals(ax, t, h, window: int = 50, label: str = "arrival rate") -> None:
    """Arrival flags as a timeline: the lost packets as ticks under the axis, and the
    fraction of packets that arrived over a sliding window of ``window`` steps."""
    h = np.asarray(h, dtype=float)
    total = np.concatenate(([0.0], np.cumsum(h)))
    k = np.arange(h.size)
    start = np.maximum(k + 1 - window, 0)  # the first window steps average what there is
    rate = (total[k + 1] - total[start]) / (k + 1 - start)
    ax.plot(t, rate, lw=1.0, label=f"{label} ({window} steps)")
    ax.axhline(h.mean(), color="k", ls=":", lw=0.8, label=f"mean {h.mean():.2f}")
    lost = np.asarray(t)[h == 0]
    ax.eventplot(lost, lineoffsets=-0.08, linelengths=0.1, linewidths=0.5, colors="C3", label="lost packet")
    ax.set_ylim(-0.15, 1.05)
    ax.set_ylabel("packets arrived")
    legend_outside(ax)


def save_figure(fig: Figure, path, dpi: int = 130) -> Path:
    """Save a figure (PNG by the suffix) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
