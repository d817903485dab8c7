"""Simulation results: named signals with the realization first, metrics, plots, files.

A results file (:meth:`Results.save`) is an ``.npz`` archive without pickles: every
signal, the seeds, and a JSON header with the format version, the scenario and
controller configuration, the package versions and the *fingerprint* of what made
the run (:mod:`toolbox.fingerprint`). :meth:`Results.load` checks the format
version and every array's shape, and names what is wrong with a file.
"""

from __future__ import annotations

import datetime as _dt
import functools
import platform
from importlib import metadata as _md
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .errors import FingerprintError
from .metrics import channel_metrics, tracking_metrics
from .serialization import to_dict

if TYPE_CHECKING:
    import control
    import xarray
    from matplotlib.figure import Figure

__all__ = ["Results", "RESULTS_FORMAT", "package_versions"]

#: Version of the results file layout this toolbox writes (and the newest it reads).
RESULTS_FORMAT = 2
_VERSIONED = ("numpy", "scipy", "pandas", "control", "casadi", "cvxpy", "matplotlib")
#: Signals with one value per time step shared by the batch (all others are (B, T + 1)).
_SHARED_SIGNALS = ("y_star",)


def package_versions() -> dict[str, str]:
    """Versions of Python and the packages a result depends on (a fresh copy)."""
    return dict(_read_versions())


@functools.lru_cache(maxsize=1)
def _read_versions() -> dict[str, str]:
    # Reading package metadata costs milliseconds; versions cannot change within a process.
    from . import __version__

    out = {"python": platform.python_version(), "toolbox": __version__}
    for name in _VERSIONED:
        try:
            out[name] = _md.version(name)
        except _md.PackageNotFoundError:
            out[name] = "not installed"
    return out


class Results:
    """The signals of one controller over a batch of realizations.

    Every signal is an array of shape ``(B, T + 1)`` indexed by realization then
    time ``0 ... T``: ``y``, ``u``, ``y_star`` (a broadcast view), ``y_received``
    (what the law used, ``y_hat``), ``dy_received``, ``y_compensated`` (``y_c``),
    ``h`` (1 = the packet arrived), ``d`` (disturbance), plus the controller's own
    records (``phi`` for the data-driven laws; solver status and times for
    optimizer-based ones) in :attr:`signals`.

    Attributes
    ----------
    controller : str
        The controller's label.
    seeds : ndarray, shape (B,)
    bits : ndarray, shape (B,)
        Bits per sample used on the network.
    diverged_at : ndarray, shape (B,)
        Step at which each realization left the divergence bound, -1 if never.
    dt : float
        Sample time (the plant's :attr:`~toolbox.plants.Plant.sample_time`): ``t``
        is ``k * dt`` and the integral metrics are sums times ``dt``.
    metadata : dict
        Scenario and controller configuration, seeds, package versions, sample time.
    """

    def __init__(self, controller: str, seeds, signals: dict, bits, diverged_at, metadata: dict,
                 dt: float = 1.0, made_of: tuple | None = None, channel_bits=None):
        self.controller = controller
        self.seeds = np.asarray(seeds)
        self.signals = dict(signals)
        self.bits = np.asarray(bits, dtype=float)
        self.channel_bits = None if channel_bits is None else np.asarray(channel_bits, dtype=float)
        self.diverged_at = np.asarray(diverged_at, dtype=np.int64)
        self.metadata = metadata
        self.dt = float(dt)
        self._made_of = made_of  # (scenario, controller) of a fresh run: its fingerprint is made on demand

    @classmethod
    def from_run(cls, *, scenario, controller, seeds, y_star, h, d, bits, diverged_at, extra, channel_bits=None,
                 **time_major):
        """Assemble results from the simulation loop's time-major arrays (``h`` and ``d``
        are realization-first already)."""
        signals = {name: np.ascontiguousarray(np.swapaxes(arr, 0, 1)) for name, arr in time_major.items()}
        signals["h"] = h
        signals["d"] = d
        signals.update({name: np.ascontiguousarray(np.swapaxes(arr, 0, 1)) for name, arr in extra.items()})
        signals["y_star"] = np.asarray(y_star)
        dt = float(scenario.plant.sample_time)
        meta = {
            "controller": to_dict(controller),
            "scenario": to_dict(scenario),
            "seeds": [int(s) for s in seeds],
            "sample_time": dt,
            "versions": package_versions(),
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        }
        return cls(controller.name, seeds, signals, bits, diverged_at, meta, dt=dt, made_of=(scenario, controller),
                   channel_bits=channel_bits)

    # -- signals ---------------------------------------------------------------------------
    def __getattr__(self, name: str) -> np.ndarray:
        signals = self.__dict__.get("signals", {})
        if name in signals:
            arr = signals[name]
            return np.broadcast_to(arr, (self.seeds.size, *arr.shape)) if name == "y_star" else arr
        raise AttributeError(f"{type(self).__name__} has no signal {name!r}; signals: {', '.join(signals)}")

    @property
    def ny(self) -> int:
        """The number of output channels (signals of several carry a last axis of them)."""
        y = self.signals["y"]
        return 1 if y.ndim == 2 else y.shape[2]

    @property
    def nu(self) -> int:
        """The number of input channels."""
        u = self.signals["u"]
        return 1 if u.ndim == 2 else u.shape[2]

    @property
    def k(self) -> np.ndarray:
        """Step index ``0 ... T``."""
        return np.arange(self.signals["y"].shape[1])

    @property
    def t(self) -> np.ndarray:
        """Time ``k * dt`` of each step (the step index when ``dt = 1``)."""
        return self.k * self.dt

    @property
    def fingerprint(self) -> str | None:
        """SHA-256 of everything that made the run (scenario, controller, seeds, toolbox
        version; :func:`toolbox.fingerprint.fingerprint`), or ``None`` if a part cannot
        be fingerprinted (``metadata["fingerprint_error"]`` says which)."""
        if "fingerprint" not in self.metadata and self._made_of is not None:
            from .fingerprint import fingerprint

            scenario, controller = self._made_of
            try:
                self.metadata["fingerprint"] = fingerprint(
                    {"scenario": scenario, "controller": controller, "seeds": [int(s) for s in self.seeds]})
            except FingerprintError as exc:
                self.metadata["fingerprint"] = None
                self.metadata["fingerprint_error"] = str(exc)
        return self.metadata.get("fingerprint")

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e = y* - y``, shape ``(B, T + 1)``."""
        return self.signals["y_star"] - self.signals["y"]

    @property
    def diverged(self) -> np.ndarray:
        """True for realizations that diverged (and were stopped)."""
        return self.diverged_at >= 0

    @property
    def diverged_time(self) -> np.ndarray:
        """Time ``diverged_at * dt`` at which each realization diverged, in the plant's time
        unit, NaN where it did not, shape ``(B,)``."""
        return np.where(self.diverged, self.diverged_at * self.dt, np.nan)

    def __len__(self) -> int:
        return self.seeds.size

    def __repr__(self) -> str:
        b, n = self.signals["y"].shape[:2]
        return f"Results({self.controller!r}, realizations={b}, steps={n - 1}, diverged={int(self.diverged.sum())})"

    # -- metrics and plots ------------------------------------------------------------------
    def metrics(self) -> pd.DataFrame:
        """One row per realization: ``controller``, ``seed``, the metrics of
        :data:`toolbox.metrics.METRICS`, ``diverged`` and ``diverged_at``.

        A run with several channels has one row per realization and channel, with a
        ``channel`` column after ``seed``: ``"0"``, ``"1"``, ... and ``"all"`` for the
        channels together (:func:`toolbox.metrics.channel_metrics` defines each).
        """
        y, u = self.signals["y"], self.signals["u"]
        if y.ndim == 2 and u.ndim == 2:
            m = tracking_metrics(self.t, y, self.signals["y_star"], u, self.bits, dt=self.dt)
            table = pd.DataFrame({"controller": self.controller, "seed": self.seeds, **m})
            table["diverged"] = self.diverged
            table["diverged_at"] = self.diverged_at
            return table
        y, u = (a if a.ndim == 3 else a[..., None] for a in (y, u))
        y_star = self.signals["y_star"]
        y_star = y_star if y_star.ndim == 2 else y_star[:, None]  # (T + 1, ny)
        bits = self.channel_bits if self.channel_bits is not None else self.bits[:, None]
        labels, m = channel_metrics(self.t, y, y_star, u, bits, dt=self.dt)
        rows = len(labels)
        table = pd.DataFrame({"controller": self.controller, "seed": np.repeat(self.seeds, rows),
                              "channel": np.tile(labels, self.seeds.size),
                              **{k: v.reshape(-1) for k, v in m.items()}})
        table["diverged"] = np.repeat(self.diverged, rows)
        table["diverged_at"] = np.repeat(self.diverged_at, rows)
        return table

    def plot(self, realization: int = 0, signals=("y_star", "y", "y_compensated", "u"), axes=None) -> Figure:
        """Plot signals of one realization over time; returns the matplotlib figure.

        Outputs (``y_star``, ``y``, ``y_compensated``, ``y_received``) share the top
        axes; ``u`` and other signals go on the axes below.
        """
        from .plotting import plot_results

        return plot_results(self, realization=realization, signals=signals, axes=axes)

    # -- files ------------------------------------------------------------------------------
    def save(self, path, *, overwrite: bool = False) -> Path:
        """Write an ``.npz`` file (no pickles): every signal, and a JSON header with the
        format version, the metadata and the fingerprint.

        ``".npz"`` is appended to a name without it (``"h0.3"`` becomes ``"h0.3.npz"``;
        nothing of the name is replaced). The file is written whole or not at all.
        Returns the path written.

        Raises
        ------
        ResultsFileError
            The file exists (pass ``overwrite=True`` to replace it), or the path is a
            folder or its folder cannot be made.
        """
        self.fingerprint  # noqa: B018 - computed into the metadata before it is written
        b, n = self.signals["y"].shape[:2]
        header = {"format": RESULTS_FORMAT, "controller": self.controller, "metadata": self.metadata,
                  "signals": list(self.signals), "realizations": b, "steps": n - 1, "sample_time": self.dt}
        arrays = {f"signal__{k}": v for k, v in self.signals.items()}
        from .results_io import write_results  # the file format: loaded when a file is written

        if self.channel_bits is not None:
            arrays["channel_bits"] = self.channel_bits
        return write_results(path, header, overwrite=overwrite, seeds=self.seeds, bits=self.bits,
                             diverged_at=self.diverged_at, **arrays)

    @classmethod
    def load(cls, path) -> Results:
        """Read a file written by :meth:`save`.

        Raises
        ------
        ResultsFileError
            The file is missing, not an ``.npz`` archive, truncated, not a toolbox
            results file, written in a newer format, or an array has the wrong shape;
            the message says which.
        """
        from .results_io import read_results  # the file format: loaded when a file is read

        signals, seeds, bits, diverged_at, header, channel_bits = read_results(Path(path), RESULTS_FORMAT,
                                                                               _SHARED_SIGNALS)
        meta = header["metadata"]
        dt = header.get("sample_time", meta.get("sample_time", 1.0))
        return cls(header["controller"], seeds, signals, bits, diverged_at, meta, dt=dt, channel_bits=channel_bits)

    def config(self) -> dict[str, Any]:
        """The scenario and controller configuration as plain data."""
        return {"scenario": self.metadata.get("scenario"), "controller": self.metadata.get("controller")}

    # -- other libraries' forms ----------------------------------------------------------------
    def to_xarray(self) -> xarray.Dataset:
        """The result as an ``xarray.Dataset`` (xarray is the optional extra ``xarray``).

        Every signal is a data variable over the dimensions ``realization`` and ``time``
        (a run with several channels adds ``output`` and ``input``: :data:`toolbox.export.CHANNEL_DIMS`);
        ``y_star`` is broadcast over the realizations. ``bits`` and ``diverged_at`` are
        variables over ``realization``.

        Returns
        -------
        xarray.Dataset
            Coordinates ``seed`` (per realization), ``time`` (``k * dt``, the plant's
            time unit) and the step index ``k`` (both along ``time``). Attributes:
            ``controller``, ``sample_time``, ``config`` (the metadata, scenario and
            controller configuration and package versions, as one JSON string:
            netCDF attributes hold plain strings and numbers only), ``fingerprint``
            (or ``fingerprint_error`` when there is none) and ``toolbox_version``.

        Raises
        ------
        ImportError
            xarray is not installed; the message names the extra to install.

        Examples
        --------
        >>> ds = res.to_xarray()                                # doctest: +SKIP
        >>> ds["y"].sel(time=slice(100, 200)).mean("realization")  # doctest: +SKIP
        >>> ds.to_netcdf("run.nc")                              # doctest: +SKIP
        """
        from .export import results_to_xarray

        return results_to_xarray(self)

    def to_dataframe(self) -> pd.DataFrame:
        """The signals as a long table: one row per realization and time step.

        Returns
        -------
        DataFrame
            Columns ``controller``, ``seed``, ``k``, ``time`` (``k * dt``) and one column
            per signal (``y``, ``u``, ``y_star``, ...; a multi-channel signal gives one
            column per channel, ``name[c]``). Rows run through the time steps of the
            first realization, then of the next.
        """
        from .export import results_to_dataframe

        return results_to_dataframe(self)

    def response(self, realization: int = 0, *, outputs=("y",), inputs=("u",)) -> control.TimeResponseData:
        """One realization as a python-control ``TimeResponseData``.

        python-control's plotting (``control.time_response_plot`` or the response's
        ``plot()``) and its analysis of responses work on it.

        Parameters
        ----------
        realization : int, default 0
            Index of the realization (not its seed; ``-1`` is the last).
        outputs : sequence of str, default ("y",)
            Signals given as the response's outputs, e.g. ``("y", "y_star")`` to plot
            the reference with the output.
        inputs : sequence of str, default ("u",)
            Signals given as the response's inputs.

        Returns
        -------
        control.TimeResponseData
            Time ``t`` (``k * dt``); with one output and one input a SISO response
            (1-D ``outputs`` and ``inputs``), else one row per signal, labelled by its
            name.

        Raises
        ------
        ParameterError
            An index outside the batch, or an unknown signal name.
        """
        from .export import results_response

        return results_response(self, realization, outputs, inputs)
