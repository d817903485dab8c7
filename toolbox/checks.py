"""Contract checks a user runs on their own plant or law: every breach named at once.

:func:`check_plant` and :func:`check_law` drive a part through a few steps of a small
batch with made-up signals, the way :func:`toolbox.simulate` would, and collect every
way it breaks the per-step contract (:mod:`toolbox.plants.base`,
:mod:`toolbox.controllers.base`) into one :class:`~toolbox.errors.ContractError`,
instead of the first failure somewhere inside a long run. They check what the loop
relies on: the types, the shapes, finite values for sane inputs, histories left as
they were handed over, a law that reads nothing past time ``t``, and a batch whose
rows do not depend on each other (a realization's result must not depend on what else
is in its batch or chunk). A plant declares its channels (``ny``, ``nu``); a law is
checked for the channels given (``check_law(law, ny=2, nu=2)``), with the histories of
that many channels.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from .controllers.base import Controller, Law
from .errors import ContractError
from .plants.base import Plant, PlantRun
from .validation import shape_text

__all__ = ["check_plant", "check_law"]

#: The made-up signals are drawn from this seed: a check is reproducible.
_SEED = 20_251_223


def check_plant(plant: Plant, *, batch: int = 3, steps: int = 12, amplitude: float = 0.5,
                rtol: float = 0.0) -> None:
    """Run ``plant`` for a few steps and raise if it breaks the plant contract.

    Parameters
    ----------
    plant : Plant
        The plant to check.
    batch, steps : int
        Size of the trial batch (>= 2, so that rows can be compared) and its length.
    amplitude : float
        The trial inputs are uniform in ``[-amplitude, amplitude]``: small enough that a
        sane plant stays finite.
    rtol : float
        How far a row of the batch may be from the same realization run alone
        (0: bit for bit, as the elementwise parts of the toolbox are).

    Raises
    ------
    ContractError
        Every breach found, each named (:attr:`ContractError.violations`).
    """
    name = type(plant).__name__
    found: list[str] = []
    if not isinstance(plant, Plant):
        raise ContractError(name, [f"is a {name}, not a toolbox.plants.Plant"])
    dt = plant.sample_time
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        found.append(f"sample_time is {dt!r}: expected a finite number > 0")
    ny, nu = plant.ny, plant.nu
    u = np.random.default_rng(_SEED).uniform(-amplitude, amplitude, (steps + 2, batch, *_extra(ny, nu, nu)))
    u[:2] = 0.0
    together = _drive_plant(plant, batch, steps, u, found, "the batch")
    if together is not None and not found:
        _compare_rows(together, lambda b: _drive_plant(plant, 1, steps, u[:, b : b + 1], found,
                                                       f"realization {b} alone"), "outputs", rtol, found)
    if found:
        raise ContractError(name, found)


def _drive_plant(plant, batch, steps, u, found, what):
    """The outputs of a run over ``u``, or None after recording why there are none."""
    try:
        run = plant.start(batch)
    except Exception as exc:  # the check reports any failure of the user's code
        found.append(f"start({batch}) raised {type(exc).__name__}: {exc}")
        return None
    if not isinstance(run, PlantRun):
        earlier = callable(getattr(plant, "step", None))
        found.append(f"start({batch}) returned a {type(run).__name__}, not a toolbox.plants.PlantRun"
                     + (" (the earlier step(t, y, u, state) contract: subclass HistoryPlant or return a PlantRun)"
                        if earlier else ""))
        return None
    ny, nu = plant.ny, plant.nu
    row = (batch, *_extra(ny, nu, ny))
    y = np.zeros((steps + 2, *row))
    try:
        y0 = np.asarray(run.initial_output(1), dtype=float)
    except Exception as exc:
        found.append(f"initial_output(1) raised {type(exc).__name__}: {exc}")
        return None
    if y0.shape not in {(), row, row[1:]} or not np.all(np.isfinite(y0)):
        found.append(f"initial_output(1) for {what} is {y0!r}: expected a finite scalar or shape {shape_text(row)}")
        return None
    y[:2] = y0
    seen_y, seen_u, expected = _views(run, row, y, u)
    for t in range(1, steps + 1):
        y_seen, u_seen = y.copy(), u.copy()
        try:
            out = run.step(t, seen_y, seen_u)
        except Exception as exc:
            found.append(f"step({t}, y, u) raised {type(exc).__name__}: {exc}")
            return None
        problem = _per_row(out, expected, f"step({t}, y, u) for {what}")
        if problem:
            found.append(problem)
            return None
        if not (np.array_equal(y, y_seen, equal_nan=True) and np.array_equal(u, u_seen)):
            found.append(f"step({t}, y, u) changed the histories it was handed: a run keeps its state itself")
            return None
        y[t + 1] = np.reshape(out, row)
    return y


def check_law(law: Law | Controller, *, batch: int = 3, steps: int = 20, rtol: float = 0.0, ny: int = 1,
              nu: int = 1) -> None:
    """Run a law for a few steps on made-up signals and raise if it breaks the law contract.

    Parameters
    ----------
    law : Law or Controller
        The law to check (a controller's law is checked).
    batch, steps : int
        Size of the trial batch (>= 2) and its length.
    ny, nu : int
        The channels of the plant to check the law for (default one and one): the law
        must accept them (:meth:`~toolbox.controllers.Law.check_channels`) and take and
        return histories of that many outputs and inputs.
    rtol : float
        How far a row of the batch may be from the same realization run alone: 0 (bit
        for bit) for elementwise laws; an optimizer-based law has a solver tolerance.

    Raises
    ------
    ContractError
        Every breach found, each named (:attr:`ContractError.violations`).
    """
    if isinstance(law, Controller):
        law = law.law
    name = type(law).__name__
    found: list[str] = []
    if not isinstance(law, Law):
        raise ContractError(name, [f"is a {name}, not a toolbox.controllers.Law"])
    horizon = law.horizon
    if not (isinstance(horizon, (int, np.integer)) and horizon >= 1):
        found.append(f"horizon is {horizon!r}: expected an integer >= 1")
        raise ContractError(name, found)
    if (ny, nu) != (1, 1):
        try:
            law.check_channels(ny, nu)
        except Exception as exc:
            raise ContractError(name, [f"check_channels({ny}, {nu}) refused the channels: {exc}"]) from None
    rng = np.random.default_rng(_SEED)
    extra = _extra(ny, nu, ny)
    y_hat = rng.uniform(-1.0, 1.0, (steps + 1, batch, *extra))
    wave = np.where(np.arange(steps + horizon + 2) % 10 < 5, 1.0, -1.0)
    signals = {"y_hat": y_hat, "dy_hat": np.diff(y_hat, axis=0, prepend=0.0),
               "arrived": rng.random((steps + 1, batch, *extra)) < 0.8,
               "y_star": wave[:, None] * np.arange(1.0, ny + 1.0) if extra else wave}
    together = _drive_law(law, batch, steps, signals, found, "the batch", (ny, nu))
    if together is not None and not found:
        def alone(b):
            row = {k: (v if k == "y_star" else v[:, b : b + 1]) for k, v in signals.items()}
            return _drive_law(law, 1, steps, row, found, f"realization {b} alone", (ny, nu))

        _compare_rows(together, alone, "inputs", rtol, found)
    if found:
        raise ContractError(name, found)


def _drive_law(law, batch, steps, signals, found, what, channels=(1, 1)):
    """The inputs a run computes on ``signals`` (the future blanked at NaN), or None after
    recording why there are none."""
    ny, nu = channels
    try:
        run = law.start(batch, steps) if channels == (1, 1) else law.start(batch, steps, ny=ny, nu=nu)
    except Exception as exc:
        found.append(f"start({batch}, {steps}) raised {type(exc).__name__}: {exc}")
        return None
    step = getattr(run, "step", None)
    if not callable(step):
        found.append(f"start({batch}, {steps}) returned a {type(run).__name__} without a step method")
        return None
    if not _takes_arrivals(step):
        found.append(f"{type(run).__name__}.step takes no 'arrived' argument: the contract is "
                     "step(t, y_hat, dy_hat, u, y_star, arrived)")
        return None
    row = (batch, *_extra(ny, nu, nu))
    u = np.zeros((steps + 2, *row))
    first = 2
    for t in range(first, steps + 1):
        # What the loop has not yet filled is NaN here: a law that reads past t shows it.
        seen = {k: (v.copy() if k == "y_star" else _blank_after(v, t)) for k, v in signals.items()}
        u_seen = _blank_after(u, t - 1)
        handed = {k: v.copy() for k, v in seen.items()}
        *views, expected = _views(run, row, seen["y_hat"], seen["dy_hat"], u_seen, seen["y_star"], seen["arrived"])
        try:
            out = step(t, *views)
        except Exception as exc:
            found.append(f"step({t}, ...) raised {type(exc).__name__}: {exc}")
            return None
        problem = _per_row(out, expected, f"step({t}, ...) for {what}")
        if problem:
            found.append(problem + ("; it may read y_hat, dy_hat or u past time t (NaN there in this check)"
                                    if np.shape(out) == expected else ""))
            return None
        if any(not np.array_equal(seen[k], handed[k], equal_nan=True) for k in seen):
            found.append(f"step({t}, ...) changed the histories it was handed (y_hat, dy_hat, y_star or arrived)")
            return None
        u[t] = np.reshape(out, row)
    try:
        records = run.signals() if callable(getattr(run, "signals", None)) else {}
    except Exception as exc:
        found.append(f"signals() raised {type(exc).__name__}: {exc}")
        return None
    for key, value in dict(records).items():
        shape = np.shape(value)
        if len(shape) < 2 or shape[:2] != (steps + 1, batch):
            found.append(f"signals()[{key!r}] has shape {shape}: expected ({steps + 1}, {batch}, ...) time-major")
    return u


def _compare_rows(together: np.ndarray, alone, what: str, rtol: float, found: list[str]) -> None:
    """Record the first realization whose run alone (``alone(b)``, one column) differs from
    its column of the batch run ``together``."""
    for b in range(together.shape[1]):
        single = alone(b)
        if single is not None and not _close(single[:, 0], together[:, b], rtol):
            found.append(f"realization {b} gets other {what} in a batch of {together.shape[1]} than alone "
                         f"(max difference {_gap(single[:, 0], together[:, b]):.3g}): a row must not depend "
                         "on the other rows")
            return


def _extra(ny: int, nu: int, n: int) -> tuple[int, ...]:
    """The channel axis of a history of ``n`` channels: none for one output and one input
    (the single-channel shapes), else ``(n,)``."""
    return () if (ny, nu) == (1, 1) else (n,)


def _views(run, row: tuple[int, ...], *arrays: np.ndarray):
    """The arrays as the loop hands them to ``run``, and the shape of the result it expects
    (``row``, one result row of the loop's histories): a run that takes channel axes
    (``channel_axis``) gets a last axis of one in a single-channel loop, and returns it."""
    if len(row) == 1 and getattr(run, "channel_axis", False):
        return (*(a[..., None] for a in arrays), (row[0], 1))
    return (*arrays, row)


def _takes_arrivals(step) -> bool:
    try:
        inspect.signature(step).bind(0, None, None, None, None, None)
    except TypeError:
        return False
    except ValueError:  # no signature to read: assume it does
        return True
    return True


def _blank_after(history: np.ndarray, t: int) -> np.ndarray:
    out = history.astype(float, copy=True) if history.dtype != bool else history.copy()
    if out.dtype != bool:
        out[t + 1 :] = np.nan
    return out


def _per_row(value: Any, expected: tuple[int, ...], where: str) -> str | None:
    shape = getattr(value, "shape", None)
    if shape != expected:
        return (f"{where} returned shape {shape if shape is not None else type(value).__name__}: "
                f"expected {shape_text(expected)}")
    if not np.issubdtype(np.asarray(value).dtype, np.number):
        return f"{where} returned dtype {np.asarray(value).dtype}: expected real numbers"
    if not np.all(np.isfinite(value)):
        return f"{where} returned non-finite values {np.asarray(value)!r} for finite, small inputs"
    return None


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    return bool(np.array_equal(a, b, equal_nan=True) if rtol == 0 else np.allclose(a, b, rtol=rtol, atol=0.0,
                                                                                     equal_nan=True))


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    with np.errstate(invalid="ignore"):
        return float(np.nanmax(np.abs(a - b)))
