"""The batched closed loop: one vectorized pass over time for many realizations."""

from __future__ import annotations

import numpy as np

from .controllers.base import Controller, start_law
from .errors import ParameterError
from .plants.base import start_plant
from .progress import Progress
from .random import normalize_seeds, streams
from .results import Results
from .scenarios import Scenario
from .validation import check_memory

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


def run_loop(scenario: Scenario, controller: Controller, seeds: np.ndarray, bar: Progress) -> Results:
    """:func:`simulate` on checked arguments, reporting each step to ``bar`` (``compare``
    shares one bar between its controllers)."""
    batch, steps = seeds.size, scenario.steps
    check_run_size(steps, batch, controller.horizon)
    h = scenario.network.attack.sample(streams(seeds, "attack"), steps)
    d = scenario.disturbance.sample(streams(seeds, "disturbance"), steps)
    y_star = scenario.reference.values(steps + controller.horizon + 2)

    # Time-major histories: row t is contiguous, which keeps the loop cheap.
    y = np.zeros((steps + 2, batch))
    u = np.zeros((steps + 2, batch))
    y_c = np.zeros((steps + 1, batch))
    y_hat = np.zeros((steps + 1, batch))
    dy_hat = np.zeros((steps + 1, batch))
    arrived = np.zeros((steps + 1, batch), dtype=bool)  # h(k), filled for k <= t like y_hat
    h_t = np.ascontiguousarray(h.T)
    d_t = np.ascontiguousarray(d.T)
    diverged_at = np.full(batch, -1, dtype=np.int64)
    alive = np.ones(batch, dtype=bool)
    bound = scenario.divergence_bound

    plant = start_plant(scenario.plant, batch)
    receiver = controller.receiver.start(batch, steps, scenario.network.quantizer)
    law = start_law(controller, batch, steps)
    first = scenario.first_step
    y[: first + 1] = _per_realization(plant.initial_output(first), batch,
                                      "plant.initial_output", allow_scalar=True)

    with np.errstate(all="ignore"):  # diverging rows may overflow; they are flagged below
        for t in range(1, steps + 1):
            if bar.mode is not None:
                bar.update(1)
            arrived[t] = h_t[t]
            y_c[t], y_hat[t], dy_hat[t] = receiver.receive(t, y[t], h_t[t])
            if t >= first:
                u_t = law.step(t, y_hat, dy_hat, u, y_star, arrived)
                if getattr(u_t, "shape", None) != (batch,):
                    _per_realization(u_t, batch, "law.step")
                u[t] = u_t
                y_next = plant.step(t, y, u)
                if getattr(y_next, "shape", None) != (batch,):  # a (1,) or scalar would broadcast
                    y_next = _per_realization(y_next, batch, "plant.step")
                y_next = y_next + d_t[t]
                if not np.abs(y_next).max() <= bound:  # also catches NaN
                    newly = alive & ~(np.abs(y_next) <= bound)
                    diverged_at[newly] = t + 1
                    y_next[~alive] = np.nan  # rows stopped earlier stay stopped
                    alive &= ~newly
                y[t + 1] = y_next
                if not alive.any():
                    break
    if bar.mode is not None and t < steps:  # every realization diverged: the steps left count as done
        bar.update(steps - t)

    extra = law.signals()
    _stop_diverged(diverged_at, y, u, y_c, y_hat, dy_hat, *extra.values())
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
        bits=receiver.bits(),
        diverged_at=diverged_at,
        extra=extra,
    )


def _per_realization(value, batch: int, name: str, allow_scalar: bool = False) -> np.ndarray:
    """``value`` as a float array of shape ``(batch,)``, or a ParameterError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, type(value).__name__, f"one real number per realization, shape ({batch},)") from None
    if arr.shape == (batch,) or (allow_scalar and arr.shape == ()):
        return arr
    raise ParameterError(f"{name} result shape", arr.shape,
                         f"({batch},): one value per realization (a result is never broadcast over the batch)")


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
