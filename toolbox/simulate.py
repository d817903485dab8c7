"""The batched closed loop: one vectorized pass over time for many realizations."""

from __future__ import annotations

import numpy as np

from .controllers.base import Controller, start_law
from .errors import ParameterError
from .plants.base import initial_row, start_plant
from .progress import Progress
from .random import normalize_seeds
from .results import Results
from .scenarios import Scenario
from .validation import check_memory, shape_text

__all__ = ["simulate", "run_bytes", "check_run_size", "BYTES_PER_STEP"]

#: Bytes a run holds per realization and step before the law's own records: the loop's
#: histories (y, u, y_c, y_hat, dy_hat, d and its copy: 7 float64; h, its copy and the
#: arrival flags: 3 bool) and the realization-first copies Results keeps (5 float64).
BYTES_PER_STEP = 12 * 8 + 3


def run_bytes(steps: int, batch: int, horizon: int = 0) -> int:
    """A lower bound of the bytes :func:`simulate` allocates for ``batch`` realizations
    over ``steps`` steps (a law's records come on top)."""
    return (steps + 2) * batch * BYTES_PER_STEP + (steps + horizon + 2) * 8


def check_run_size(steps: int, batch: int, horizon: int = 0, *, steps_name: str = "steps",
                   seeds_name: str = "seeds") -> None:
    """Refuse a run whose arrays would not fit in memory, blaming the larger of its two sizes.

    Raises
    ------
    ParameterError
        Naming ``steps_name`` or ``seeds_name``, with the bytes needed and the machine's memory.
    """
    name, value = (steps_name, steps) if steps >= batch else (seeds_name, batch)
    check_memory(name, value, run_bytes(steps, batch, horizon),
                 f"{batch} realization(s) × {steps + 1} steps ({BYTES_PER_STEP} bytes per realization and step)",
                 f"{steps_name} or {seeds_name}")


def simulate(scenario: Scenario, controller: Controller, seeds=1, *, progress=False) -> Results:
    """Run ``controller`` on ``scenario`` for every seed at once.

    Each seed fixes one realization of the attack and the disturbance (see
    :mod:`toolbox.random`); every controller meets the same realization for the
    same seed. The realizations are advanced together, as a batch.

    Parameters
    ----------
    scenario : Scenario
    controller : Controller
    seeds : int or sequence of int
        The seeds, one per realization (``[7]`` for the seed 7 alone), or their
        number ``K`` for the seeds ``0 ... K-1`` (as ``seeds = K`` in a study file
        and ``--seeds K`` on the command line). Seeds must be distinct.
    progress : bool or {"bar", "lines"}, default False
        Show the steps done: ``True`` a tqdm bar when standard error is a terminal,
        else a plain line per 10 % (:mod:`toolbox.progress`).

    Returns
    -------
    Results
        Signals with the realization first, ``(B, steps + 1)``, index = time.

    Notes
    -----
    Step ``t`` (``1 <= t <= T``): the measurement ``y(t)`` crosses the network
    (arrives with ``h(t)``), the receiver compensates and decodes it, the law
    computes ``u(t)`` (from ``t = first_step`` on), and the plant produces
    ``y(t+1) = f(...) + d(t)``. A realization that diverges is frozen at NaN
    from the step it left the bound; the others go on. Until the first step the
    output is the plant's :meth:`~toolbox.plants.PlantRun.initial_output`.

    Every law run is handed ``arrived``, the time-major history of the arrival flags
    ``h(k)`` filled for ``k <= t`` (see :mod:`toolbox.controllers.base`).

    Raises
    ------
    ParameterError
        A bad argument, a run whose arrays would not fit in the machine's memory
        (checked before any is allocated), or a plant or law that returns something
        other than one value per realization, shape ``(B,)`` (never broadcast).
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError("scenario", type(scenario).__name__, "a toolbox Scenario")
    if not isinstance(controller, Controller):
        raise ParameterError("controller", type(controller).__name__, "a toolbox controller")
    seeds = normalize_seeds(seeds)
    with Progress(scenario.steps, progress, desc=controller.name, unit="step") as bar:
        return run_loop(scenario, controller, seeds, bar)


def run_loop(scenario: Scenario, controller: Controller, seeds: np.ndarray, bar: Progress, *,
             arrivals: np.ndarray | None = None, disturbance: np.ndarray | None = None,
             quantizer=None, upsilon: np.ndarray | None = None, runs: tuple[int, ...] | None = None,
             law_values: dict[str, np.ndarray] | None = None) -> Results:
    """:func:`simulate` on checked arguments, reporting each step to ``bar`` (``compare``
    shares one bar between its controllers).

    ``arrivals`` and ``disturbance``, realization-first as :meth:`Network.arrivals
    <toolbox.network.Network.arrivals>` and :meth:`Disturbance.realize
    <toolbox.plants.Disturbance.realize>` return them, replace the scenario's draws, and
    ``quantizer`` its network's quantizer (one that may hold a step per realization), and
    ``upsilon`` (``(steps + 1, B)``) the receiver's scaling schedule: so
    realizations of several scenarios that differ only there advance as one batch, a
    seed repeated once per scenario (:mod:`toolbox.studies.batching`). ``runs`` then
    gives the sizes of the runs side by side in the batch (consecutive realizations):
    a run whose realizations have all diverged would have ended its loop, so its bits
    per sample are those counted until then, not the levels the loop goes on to send
    for its stopped rows while the others go on. ``law_values`` (name -> ``(B,)``) gives
    the law one value per realization of some of its numbers
    (:meth:`~toolbox.controllers.LawRun.take_realization_values`).
    """
    batch, steps = seeds.size, scenario.steps
    ny, nu = scenario.plant.ny, scenario.plant.nu
    multi = (ny, nu) != (1, 1)  # channel-last arrays; one output and one input keep today's shapes
    y_row, u_row = ((batch, ny), (batch, nu)) if multi else ((batch,), (batch,))
    check_run_size(steps, batch * max(ny, nu), controller.horizon)
    law = start_law(controller, batch, steps, ny, nu)  # refuses channels the law cannot take, before any step
    if law_values:
        law.take_realization_values(law_values)
    if arrivals is None:
        arrivals = scenario.network.arrivals(seeds, steps, ny)
    if disturbance is None:
        disturbance = scenario.disturbance.realize(seeds, steps, ny)
    h = _with_channel_axis(arrivals, multi)
    d = _with_channel_axis(disturbance, multi)
    y_star = _with_channel_axis(scenario.reference.values(steps + controller.horizon + 2), multi, axis=1)

    # Time-major histories: row t is contiguous, which keeps the loop cheap.
    y = np.zeros((steps + 2, *y_row))
    u = np.zeros((steps + 2, *u_row))
    y_c = np.zeros((steps + 1, *y_row))
    y_hat = np.zeros((steps + 1, *y_row))
    dy_hat = np.zeros((steps + 1, *y_row))
    arrived = np.zeros((steps + 1, *y_row), dtype=bool)  # h(k), filled for k <= t like y_hat
    h_t = np.ascontiguousarray(np.swapaxes(h, 0, 1))
    d_t = np.ascontiguousarray(np.swapaxes(d, 0, 1))
    diverged_at = np.full(batch, -1, dtype=np.int64)
    alive = np.ones(batch, dtype=bool)
    edges = None if runs is None else np.cumsum([0, *runs])
    stopped_bits = {}  # run -> its bits when its last realization stopped
    bound = scenario.divergence_bound

    plant = start_plant(scenario.plant, batch)
    quantizer = scenario.network.quantizer if quantizer is None else quantizer
    receiver = controller.receiver.start(y_row if multi else batch, steps, quantizer,
                                         **({} if upsilon is None else {"upsilon": upsilon}))
    first = scenario.first_step
    y[: first + 1] = initial_row(plant.initial_output(first), y_row)
    initial_input = scenario.plant.initial_input
    if np.any(np.asarray(initial_input) != 0.0):  # else the zeros stay as allocated
        u[:first] = initial_row(initial_input, u_row, "plant.initial_input")
    # A part that takes channel axes with one channel sees (..., B, 1) views of the same arrays.
    plant_io = _channel_views(plant, multi, y, u)
    law_io = _channel_views(law, multi, y_hat, dy_hat, u, y_star, arrived)
    plant_shape = y_row if multi or not getattr(plant, "channel_axis", False) else (batch, 1)
    law_shape = u_row if multi or not getattr(law, "channel_axis", False) else (batch, 1)
    y_in, u_in = plant_io
    yh_in, dyh_in, ul_in, ys_in, arr_in = law_io
    # A (B, 1) result of a channel-axis part in a single-channel loop goes back to (B,)
    squeeze_u, squeeze_y = law_shape != u_row, plant_shape != y_row

    with np.errstate(all="ignore"):  # diverging rows may overflow; they are flagged below
        for t in range(1, steps + 1):
            if bar.mode is not None:
                bar.update(1)
            arrived[t] = h_t[t]
            y_c[t], y_hat[t], dy_hat[t] = receiver.receive(t, y[t], h_t[t])
            if t >= first:
                u_t = law.step(t, yh_in, dyh_in, ul_in, ys_in, arr_in)
                if getattr(u_t, "shape", None) != law_shape:
                    u_t = _per_realization(u_t, law_shape, "law.step")
                u[t] = u_t.reshape(u_row) if squeeze_u else u_t
                y_next = plant.step(t, y_in, u_in)
                if getattr(y_next, "shape", None) != plant_shape:  # a (1,) or scalar would broadcast
                    y_next = _per_realization(y_next, plant_shape, "plant.step")
                y_next = (y_next.reshape(y_row) if squeeze_y else y_next) + d_t[t]
                if not np.abs(y_next).max() <= bound:  # also catches NaN
                    inside = np.abs(y_next) <= bound
                    newly = alive & ~(inside.all(axis=1) if multi else inside)
                    diverged_at[newly] = t + 1
                    y_next[~alive] = np.nan  # rows stopped earlier stay stopped
                    alive &= ~newly
                    if edges is not None:
                        _stop_runs(edges, alive, stopped_bits, receiver)
                y[t + 1] = y_next
                if not alive.any():
                    break
    if bar.mode is not None and t < steps:  # every realization diverged: the steps left count as done
        bar.update(steps - t)

    extra = law.signals()
    _stop_diverged(diverged_at, y, u, y_c, y_hat, dy_hat, *extra.values())
    bits = receiver.bits()
    for k, value in stopped_bits.items():
        bits[edges[k]:edges[k + 1]] = value
    return Results.from_run(
        scenario=scenario,
        controller=controller,
        seeds=seeds,
        y=y[: steps + 1],
        u=u[: steps + 1],
        y_star=y_star[: steps + 1],
        y_compensated=y_c,
        y_received=y_hat,
        dy_received=dy_hat,
        h=h,
        d=d,
        bits=bits.sum(axis=1) if multi else bits,
        channel_bits=bits if multi else None,
        diverged_at=diverged_at,
        extra=extra,
    )


def _stop_runs(edges: np.ndarray, alive: np.ndarray, stopped_bits: dict, receiver) -> None:
    """Keep the bits of each run of the batch (``edges``: its bounds) whose realizations have
    all stopped now, as that run alone would report them."""
    for k in range(edges.size - 1):
        if k not in stopped_bits and not alive[edges[k]:edges[k + 1]].any():
            stopped_bits[k] = receiver.bits()[edges[k]:edges[k + 1]].copy()


def _with_channel_axis(arr: np.ndarray, multi: bool, axis: int = 2) -> np.ndarray:
    """``arr`` with its channel axis: a single-output array gains one when the run has channels."""
    return arr if not multi or arr.ndim > axis else np.expand_dims(arr, axis)


def _channel_views(run, multi: bool, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The histories a run sees: as they are, or with a channel axis of one for a run that
    takes channel axes (:attr:`~toolbox.controllers.LawRun.channel_axis`) in a single-channel loop."""
    if multi or not getattr(run, "channel_axis", False):
        return arrays
    return tuple(a[..., None] for a in arrays)


def _per_realization(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (one value per realization and channel), or a
    ParameterError naming ``name``."""
    what = "one real number per realization" if len(shape) == 1 else "one real number per realization and channel"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, type(value).__name__, f"{what}, shape {shape_text(shape)}") from None
    if arr.shape == shape:
        return arr
    raise ParameterError(f"{name} result shape", arr.shape,
                         f"{shape_text(shape)}: {what} (a result is never broadcast over the batch)")


def _stop_diverged(diverged_at, y, *arrays):
    """Blank every time-major signal from the step at which its realization diverged on.

    The output keeps the value that left the bound (``y[diverged_at]``); every other
    signal is NaN from that step on, because a realization stops there: the loop does
    not receive, decide or record for it any more. A batch whose other rows go on
    computes that step for the stopped row too, and a run of the row alone (which ends
    the loop) does not, so both are blanked alike: a seed's result does not depend on
    its batch.
    """
    rows = np.flatnonzero(diverged_at >= 0)
    for b in rows:
        y[diverged_at[b] + 1 :, b] = np.nan
    for arr in (a for a in arrays if a.dtype.kind == "f"):
        for b in rows:
            arr[diverged_at[b] :, b] = np.nan
