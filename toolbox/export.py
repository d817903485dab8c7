"""Results in other libraries' forms: xarray datasets, long pandas tables, python-control responses.

:class:`toolbox.Results` and :class:`toolbox.studies.Comparison` call these functions
(``to_xarray``, ``to_dataframe``, ``response``); the heavy libraries are imported
inside them, so ``import toolbox`` stays as fast as before. xarray is an optional
extra (``pip install "mfapc-toolbox[xarray]"``); pandas and python-control are base
dependencies.

Layout. A signal of a :class:`~toolbox.Results` is an array ``(B, T + 1)``:
realization first, then time. Its dimensions are named by :data:`SIGNAL_DIMS`
(``realization``, ``time``). A run with several channels adds the dimension
``output`` (``y``, ``y_star``, ``y_received``, ``h``, ... of shape ``(B, T + 1,
ny)``) or ``input`` (``u``, ``(B, T + 1, nu)``), and a law's matrix record such as the
pseudo-Jacobian estimate ``phi`` ``(B, T + 1, ny, nu)`` both; an axis of another
length is ``<signal>_axis<k>``. Time is ``k * dt`` (the plant's time unit,
:attr:`toolbox.Results.dt`), and the step index ``k`` is kept beside it.

The functions take the results object itself and read only its public attributes
(``signals``, ``seeds``, ``t``, ``k``, ``dt``, ``metadata``, ``fingerprint``, ...):
this module imports nothing of the toolbox's results (which import it lazily).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .errors import ConfigurationError, ParameterError

if TYPE_CHECKING:
    import control
    import xarray

__all__ = ["SIGNAL_DIMS", "CHANNEL_DIMS", "XARRAY_EXTRA", "require_xarray", "results_to_xarray", "results_to_dataframe",
           "results_response", "comparison_to_xarray", "comparison_to_dataframe", "config_json"]

#: Dimension names of every signal's first two axes, ``(B, T + 1)``.
SIGNAL_DIMS = ("realization", "time")
#: The dimensions of a run's output and input channels (a signal's axes after time).
CHANNEL_DIMS = ("output", "input")
#: The standard signals over the input channels, and over the output channels.
INPUT_SIGNALS = ("u",)
OUTPUT_SIGNALS = ("y", "y_star", "y_received", "dy_received", "y_compensated", "h", "d")
#: The optional dependency group that brings xarray.
XARRAY_EXTRA = "xarray"

#: What the standard signals hold (the variables' ``long_name``; a law's own records are named as they are).
_LONG_NAMES = {
    "y": "plant output y",
    "u": "applied input u",
    "y_star": "reference y*",
    "y_received": "output the law used (y_hat)",
    "dy_received": "output increment the law used (dy_hat)",
    "y_compensated": "compensated measurement y_c",
    "h": "packet arrived (1) or lost (0)",
    "d": "disturbance d",
    "phi": "PPD estimate phi_hat",
}


def require_xarray() -> Any:
    """Import xarray, or raise an ImportError that names the extra to install.

    Raises
    ------
    ImportError
        xarray is not installed.
    """
    try:
        import xarray
    except ImportError as exc:
        raise ImportError(f"to_xarray needs xarray, an optional dependency of the toolbox: install it with "
                          f'pip install "mfapc-toolbox[{XARRAY_EXTRA}]" (or pip install xarray)') from exc
    return xarray


def config_json(value: Any) -> str:
    """``value`` (plain data: the metadata of a result) as a JSON string.

    netCDF attributes hold numbers and strings only, so the nested configuration is
    kept as one JSON string (``json.loads`` reads it back). NumPy scalars and arrays
    become numbers and lists; anything else that JSON cannot hold becomes its ``str``.
    """
    return json.dumps(value, default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _dims(name: str, arr: np.ndarray, ny: int, nu: int) -> tuple[str, ...]:
    """The dimension names of a signal: realization, time, then its channel axes."""
    if arr.ndim < 2:
        raise ParameterError(f"signal {name!r} shape", arr.shape, "(realizations, steps + 1, ...)")
    rest = arr.shape[2:]
    if not rest:
        return SIGNAL_DIMS
    if name in INPUT_SIGNALS and rest == (nu,):
        return (*SIGNAL_DIMS, "input")
    if name in OUTPUT_SIGNALS and rest == (ny,):
        return (*SIGNAL_DIMS, "output")
    if rest == (ny, nu):
        return (*SIGNAL_DIMS, *CHANNEL_DIMS)
    return (*SIGNAL_DIMS, *(f"{name}_axis{k}" for k in range(2, arr.ndim)))


def _channel_counts(results) -> tuple[int, int]:
    y, u = results.signals["y"], results.signals["u"]
    return (1 if y.ndim == 2 else y.shape[2]), (1 if u.ndim == 2 else u.shape[2])


def _signal(results, name: str) -> np.ndarray:
    """A signal as ``(B, T + 1[, C])``: the shared reference broadcast over the batch (a view)."""
    return getattr(results, name)


def _check_names(results, names: Sequence[str], what: str) -> list[str]:
    if isinstance(names, str):
        names = [names]
    names = list(names)
    unknown = [n for n in names if n not in results.signals]
    if unknown or not names:
        raise ParameterError(what, names, f"a non-empty list of signal names: {', '.join(results.signals)}")
    return names


def _attributes(results) -> dict[str, Any]:
    """The dataset attributes of one result: plain strings and numbers only (netCDF's rule)."""
    fingerprint = results.fingerprint
    attrs = {
        "controller": results.controller,
        "sample_time": results.dt,
        "config": config_json(results.metadata),
        "toolbox_version": str(results.metadata.get("versions", {}).get("toolbox", "")),
    }
    if fingerprint is not None:
        attrs["fingerprint"] = fingerprint
    else:  # netCDF attributes cannot be None: say why there is none instead
        attrs["fingerprint_error"] = str(results.metadata.get("fingerprint_error", "not recorded"))
    return attrs


#: Attributes of the ``diverged_time`` variable.
_DIVERGED_TIME = {"long_name": "time diverged_at * dt at which the realization diverged (NaN: never)",
                  "units": "the plant's time unit"}


def _coordinates(results) -> dict[str, tuple]:
    time_attrs = {"long_name": "time k * dt", "units": "the plant's time unit", "sample_time": results.dt}
    return {
        "seed": ("realization", np.asarray(results.seeds, dtype=np.int64), {"long_name": "seed of the realization"}),
        "time": ("time", np.asarray(results.t, dtype=float), time_attrs),
        "k": ("time", np.asarray(results.k, dtype=np.int64), {"long_name": "step index"}),
    }


def results_to_xarray(results) -> xarray.Dataset:
    """One result as an ``xarray.Dataset`` (see :meth:`toolbox.Results.to_xarray`)."""
    xr = require_xarray()
    data_vars = {}
    ny, nu = _channel_counts(results)
    for name in results.signals:
        arr = _signal(results, name)
        data_vars[name] = (_dims(name, arr, ny, nu), arr, {"long_name": _LONG_NAMES.get(name, name)})
    data_vars["bits"] = ("realization", results.bits, {"long_name": "bits per sample on the network"})
    data_vars["diverged_at"] = ("realization", results.diverged_at,
                                {"long_name": "step at which the realization diverged (-1: never)"})
    data_vars["diverged_time"] = ("realization", results.diverged_time, _DIVERGED_TIME)
    return xr.Dataset(data_vars, coords=_coordinates(results), attrs=_attributes(results))


def results_to_dataframe(results) -> pd.DataFrame:
    """One result as a long table (see :meth:`toolbox.Results.to_dataframe`)."""
    b, n = results.signals["y"].shape[:2]
    columns: dict[str, Any] = {
        "controller": np.full(b * n, results.controller, dtype=object),
        "seed": np.repeat(np.asarray(results.seeds, dtype=np.int64), n),
        "k": np.tile(np.asarray(results.k, dtype=np.int64), b),
        "time": np.tile(np.asarray(results.t, dtype=float), b),
    }
    for name in results.signals:
        arr = _signal(results, name)
        if arr.ndim == 2:
            columns[name] = arr.reshape(b * n)  # realization-major, as the index columns above
        else:  # one column per channel (or matrix element), "name[c]" ("name[i,j]")
            for index in np.ndindex(arr.shape[2:]):
                columns[f"{name}[{','.join(map(str, index))}]"] = arr[(slice(None), slice(None), *index)].reshape(b * n)
    return pd.DataFrame(columns)


def results_response(results, realization: int, outputs: Sequence[str], inputs: Sequence[str]
                     ) -> control.TimeResponseData:
    """One realization as a python-control response (see :meth:`toolbox.Results.response`)."""
    import control

    b = results.seeds.size
    if isinstance(realization, bool) or not isinstance(realization, (int, np.integer)) or not -b <= realization < b:
        raise ParameterError("realization", realization, f"an index of one of the {b} realizations, 0 ... {b - 1}")
    outputs, inputs = _check_names(results, outputs, "outputs"), _check_names(results, inputs, "inputs")
    i = int(realization) % b
    ys, output_labels = _rows(results, outputs, i)
    us, input_labels = _rows(results, inputs, i)
    siso = len(ys) == 1 and len(us) == 1
    return control.TimeResponseData(
        np.asarray(results.t, dtype=float), ys[0] if siso else ys, inputs=us[0] if siso else us, issiso=siso,
        output_labels=output_labels, input_labels=input_labels, sysname=results.controller,
        title=f"{results.controller}, seed {int(results.seeds[i])}")


def _rows(results, names: Sequence[str], i: int) -> tuple[np.ndarray, list[str]]:
    """Realization ``i`` of the named signals as one row per signal and channel (``y[0]``,
    ``y[1]`` for a signal of several channels), with the rows' labels."""
    rows, labels = [], []
    for name in names:
        arr = np.asarray(_signal(results, name)[i], dtype=float)
        if arr.ndim == 1:
            rows.append(arr)
            labels.append(name)
        else:
            flat = arr.reshape(arr.shape[0], -1)
            rows.extend(flat.T)
            labels.extend(f"{name}[{','.join(map(str, index))}]" for index in np.ndindex(arr.shape[1:]))
    return np.array(rows), labels


def _same_realizations(results: Mapping[str, Any]) -> tuple[Any, int, int]:
    if not results:
        raise ConfigurationError("this comparison kept no results (keep_results=False): nothing to export")
    first = next(iter(results.values()))
    b, n = first.signals["y"].shape[:2]
    for label, res in results.items():
        if res.signals["y"].shape != first.signals["y"].shape or not np.array_equal(res.seeds, first.seeds):
            raise ConfigurationError(f"controller {label!r}: other realizations or steps than {first.controller!r}; "
                                     "the controllers of one dataset share seeds and steps")
    return first, b, n


def comparison_to_xarray(results: Mapping[str, Any]) -> xarray.Dataset:
    """Every controller's result in one ``xarray.Dataset`` with a leading ``controller`` dimension.

    A signal that some controllers do not record (``phi`` of a data-driven law beside
    a PID, a solver's records) is NaN for the others; its values become floats then.
    """
    xr = require_xarray()
    first, b, n = _same_realizations(results)
    labels = list(results)
    names = list(dict.fromkeys(name for res in results.values() for name in res.signals))
    data_vars = {}
    for name in names:
        arrays = [_signal(res, name) if name in res.signals else None for res in results.values()]
        present = [a for a in arrays if a is not None]
        shape = present[0].shape
        if any(a.shape != shape for a in present):
            raise ConfigurationError(f"signal {name!r} has different shapes across the controllers")
        dtype = np.result_type(*present) if len(present) == len(arrays) else np.result_type(float, *present)
        stacked = np.empty((len(arrays), *shape), dtype=dtype)
        for j, a in enumerate(arrays):
            stacked[j] = math.nan if a is None else a
        dims = ("controller", *_dims(name, present[0], *_channel_counts(first)))
        data_vars[name] = (dims, stacked, {"long_name": _LONG_NAMES.get(name, name)})
    data_vars["bits"] = (("controller", "realization"), np.stack([r.bits for r in results.values()]),
                         {"long_name": "bits per sample on the network"})
    data_vars["diverged_at"] = (("controller", "realization"), np.stack([r.diverged_at for r in results.values()]),
                                {"long_name": "step at which the realization diverged (-1: never)"})
    data_vars["diverged_time"] = (("controller", "realization"),
                                  np.stack([r.diverged_time for r in results.values()]), _DIVERGED_TIME)
    coords = _coordinates(first)
    coords["controller"] = ("controller", np.array(labels, dtype=object), {"long_name": "controller label"})
    each = {label: _attributes(res) for label, res in results.items()}
    attrs = {
        "controllers": config_json(labels),
        "sample_time": first.dt,
        "config": config_json({label: res.metadata for label, res in results.items()}),
        "fingerprints": config_json({label: a.get("fingerprint") for label, a in each.items()}),
        "toolbox_version": each[labels[0]]["toolbox_version"],
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def comparison_to_dataframe(results: Mapping[str, Any]) -> pd.DataFrame:
    """Every controller's long table, one after the other (a signal a controller lacks is NaN)."""
    _same_realizations(results)
    return pd.concat([results_to_dataframe(res) for res in results.values()], ignore_index=True)
