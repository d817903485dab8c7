"""A control law as a discrete-time python-control ``NonlinearIOSystem`` (:meth:`Controller.to_iosys`).

The system at sample ``k``
--------------------------
Inputs: ``y`` (the measurement ``y(k)``) and the reference preview ``y_star[j] = y*(k + j)``
for ``j = 0 ... N``, ``N`` the law's :attr:`~toolbox.controllers.base.Law.horizon` (1 for the
laws that aim at ``y*(k+1)`` alone: MFAC, PID, LQI; ``N`` for law (22) and DeePC). The
toolbox's laws read ``j >= 1`` (they aim at the next output); ``y_star[0]`` is there so that
an index is the offset. :func:`reference_preview` builds these rows from a reference
sequence. Output: ``u`` (the input ``u(k)``), with direct feed-through from ``y(k)``, as in
the toolbox's loop: the law computes ``u(k)`` from the measurement of the same step.

State: everything the law carries from one step to the next, as one vector:

* ``k`` — the steps taken (0: not started);
* the last ``W`` inputs ``u(k-W) ... u(k-1)``, received outputs ``y_hat`` and their
  increments ``dy_hat`` (``W`` the law's :attr:`~toolbox.controllers.base.Law.lookback`, at least
  2), zero before the start;
* the arrays of the law's run listed in its :attr:`~toolbox.controllers.base.LawRun.carried`
  (the PPD estimate, the AR predictor, the integrator, the observer state, ...), flattened.

Each call of the update or output function loads that vector into one scratch run of the
law (a batch of one realization), lets it take one step on short histories rebuilt from
the windows, and reads the state back: the functions are pure functions of the state and
the input, as python-control requires (``interconnect`` evaluates an output function
several times per step, first with other inputs). The numbers are the toolbox's own
(the same run code, one realization).

Timing (the toolbox's loop, :func:`toolbox.simulate`): until ``first_step`` the output is
``u = 0`` and the law's state does not move; the received-output windows do, from
``k = 1`` on (the loop's receiver runs from ``t = 1``; at ``k = 0`` it delivers 0). Start
from the zero state (``input_output_response``'s default ``X0 = 0``): the first update
writes the law's initial state (``phi0``, ``theta0``, ...) into it.

What it does not model: the network. The received output is the measurement itself
(the receiver's compensation is the identity when every packet arrives, and there is no
quantizer or encoder); the arrival flags read as "every packet arrived" from ``k = 1``.
Runs with an attack or a quantizer are :func:`toolbox.simulate`'s.

This module imports nothing of :mod:`toolbox.controllers.base` (which imports it lazily).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError
from ..validation import check_int

if TYPE_CHECKING:
    import control

__all__ = ["LawSystem", "reference_preview", "carried_state", "load_carried_state"]

#: At most this many (state, input) pairs are remembered: interconnect evaluates the same pair
#: several times per step (outputs, then the update), and a law step may be a QP solve.
_CACHE_SIZE = 8


def reference_preview(values, horizon: int) -> np.ndarray:
    """The reference inputs of a law's I/O system: row ``j`` is ``y*(k + j)``, ``j = 0 ... horizon``.

    Parameters
    ----------
    values : array_like, shape (T + horizon + 1,)
        The reference ``y*(0) ... y*(T + horizon)`` (e.g.
        ``scenario.reference.values(steps + horizon + 1)``).
    horizon : int
        The law's horizon ``N`` (:attr:`toolbox.controllers.base.Controller.horizon`).

    Returns
    -------
    ndarray, shape (horizon + 1, T + 1)
        Column ``k`` is the preview at sample ``k``: the ``U`` rows of the ``y_star``
        inputs for ``control.input_output_response``.
    """
    horizon = check_int("horizon", horizon, low=0)
    values = np.asarray(values, dtype=float).reshape(-1)
    steps = values.size - horizon - 1
    if steps < 0:
        raise ParameterError("values", f"{values.size} values", f"at least horizon + 1 = {horizon + 1} values")
    return np.stack([values[j : j + steps + 1] for j in range(horizon + 1)])


def _resolve(run: Any, path: str) -> tuple[Any, str] | None:
    """The object holding the last attribute of ``path`` and that attribute's name (None: a part is None)."""
    *parents, name = path.split(".")
    owner = run
    for part in parents:
        owner = getattr(owner, part)
        if owner is None:
            return None
    return owner, name


def carried_state(run: Any) -> dict[str, np.ndarray]:
    """The arrays a run carries between steps (its :attr:`~toolbox.controllers.base.LawRun.carried`), as floats.

    A path through an attribute that is ``None`` (an AR predictor a law with ``Nu = 1``
    does not run) is left out. Each value is flattened: with a batch of one, ``(1, n)``
    becomes ``(n,)``; a Python scalar (a flag) becomes one number.
    """
    out = {}
    for path in run.carried:
        where = _resolve(run, path)
        if where is not None:
            out[path] = np.asarray(getattr(*where), dtype=float).reshape(-1)
    return out


def load_carried_state(run: Any, values: dict[str, np.ndarray]) -> None:
    """Set a run's carried arrays from :func:`carried_state`'s form (shapes and types restored).

    Each attribute gets a new array (never written in place: the run may have handed
    the old one out, as an estimator hands out its estimate).
    """
    for path, flat in values.items():
        owner, name = _resolve(run, path)
        current = getattr(owner, name)
        if isinstance(current, np.ndarray):
            value = np.array(flat, dtype=current.dtype).reshape(current.shape)
        else:
            value = type(current)(flat[0])
        setattr(owner, name, value)


class LawSystem:
    """The update and output functions of a law's I/O system, and the system (see the module docs).

    Parameters
    ----------
    start : callable
        ``start(batch, steps)``: a new run of the law (of the six-argument contract).
    label : str
        The controller's label (the law's name in messages).
    lookback : int
        How many past samples the run reads (:attr:`toolbox.controllers.base.Law.lookback`).
    horizon : int
        How many future references it reads (:attr:`toolbox.controllers.base.Law.horizon`).
    first_step : int
        The first sample at which the law acts, >= 2.

    Raises
    ------
    NotImplementedError
        The run declares no :attr:`~toolbox.controllers.base.LawRun.carried` state.
    """

    def __init__(self, start: Callable[[int, int], Any], label: str, lookback: int, horizon: int, first_step: int):
        self.first = check_int("first_step", first_step, low=2)
        self.W = max(check_int("lookback", lookback, low=0), 2)  # the loop's t >= 2: a run may read u[t-2]
        self.N = check_int("horizon", horizon, low=0)
        self.run = start(1, self.W)
        if getattr(self.run, "carried", None) is None:
            raise NotImplementedError(f"{label}: its run ({type(self.run).__name__}) declares no carried state, so it "
                                      "cannot become an I/O system; list the attributes that carry its state from "
                                      "one step to the next in LawRun.carried (see the interoperability page)")
        self.label = label
        self.initial = carried_state(self.run)
        self.layout = {path: v.size for path, v in self.initial.items()}
        W = self.W
        # Histories of one realization, reused by every call (a run never writes into them).
        self.y_hat = np.zeros((W + 1, 1))
        self.dy_hat = np.zeros((W + 1, 1))
        self.u = np.zeros((W + 2, 1))
        self.arrived = np.zeros((W + 1, 1), dtype=bool)
        self.nstates = 1 + 3 * W + sum(self.layout.values())
        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}

    # -- the state vector --------------------------------------------------------------------
    @property
    def state_labels(self) -> list[str]:
        """Names of the state's entries, in order."""
        W = self.W
        names = ["k"]
        for signal in ("u", "y_hat", "dy_hat"):
            names += [f"{signal}(k-{W - j})" for j in range(W)]
        for path, size in self.layout.items():
            names += [path] if size == 1 else [f"{path}[{i}]" for i in range(size)]
        return names

    @property
    def input_labels(self) -> list[str]:
        """``y`` and ``y_star[0] ... y_star[N]``."""
        return ["y"] + [f"y_star[{j}]" for j in range(self.N + 1)]

    def _carried(self, x: np.ndarray) -> dict[str, np.ndarray]:
        out, at = {}, 1 + 3 * self.W
        for path, size in self.layout.items():
            out[path] = x[at : at + size]
            at += size
        return out

    # -- one step ----------------------------------------------------------------------------
    def _received(self, k: int, x: np.ndarray, y: float) -> tuple[float, float]:
        """``y_hat(k)`` and ``dy_hat(k)`` on an ideal network (0 at ``k = 0``: the loop's receiver starts at 1)."""
        if k < 1:
            return 0.0, 0.0
        y_prev = x[2 * self.W]  # y_hat(k-1), the newest entry of its window
        return y, y - y_prev

    def _law(self, k: int, x: np.ndarray, inputs: np.ndarray) -> tuple[float, np.ndarray]:
        """``u(k)`` and the carried state after the step (the run's step at ``t = W`` on the windows)."""
        key = x.tobytes() + inputs.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        W, N = self.W, self.N
        y_hat_k, dy_hat_k = self._received(k, x, float(inputs[0]))
        self.u[:W, 0] = x[1 : 1 + W]
        self.y_hat[:W, 0] = x[1 + W : 1 + 2 * W]
        self.y_hat[W, 0] = y_hat_k
        self.dy_hat[:W, 0] = x[1 + 2 * W : 1 + 3 * W]
        self.dy_hat[W, 0] = dy_hat_k
        self.arrived[:, 0] = np.arange(k - W, k + 1) >= 1
        # A new reference array per call: law (22)'s run caches its window sums by the array's identity.
        y_star = np.zeros(W + N + 2)
        y_star[W : W + N + 1] = inputs[1 : N + 2]
        load_carried_state(self.run, self._carried(x))
        with np.errstate(all="ignore"):  # as in the loop: a diverging run may overflow
            u_k = np.asarray(self.run.step(W, self.y_hat, self.dy_hat, self.u, y_star, self.arrived))
        if u_k.shape != (1,):
            raise ParameterError("law.step result shape", u_k.shape, "(1,): one value per realization")
        after = carried_state(self.run)
        result = (float(u_k[0]), np.concatenate([after[p] for p in self.layout]) if after else np.zeros(0))
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.clear()
        self._cache[key] = result
        return result

    def output(self, t: float, x: np.ndarray, inputs: np.ndarray, params: dict | None = None) -> np.ndarray:
        """``u(k)``: 0 before ``first_step``, else the law's step (pure: the state is not changed)."""
        x, inputs = np.asarray(x, dtype=float), np.asarray(inputs, dtype=float)
        k = int(round(x[0]))
        if k < self.first:
            return np.zeros(1)
        return np.array([self._law(k, x, inputs)[0]])

    def update(self, t: float, x: np.ndarray, inputs: np.ndarray, params: dict | None = None) -> np.ndarray:
        """The state at ``k + 1``: the windows moved by one sample, the law's state after its step."""
        x, inputs = np.asarray(x, dtype=float), np.asarray(inputs, dtype=float)
        W = self.W
        k = int(round(x[0]))
        y_hat_k, dy_hat_k = self._received(k, x, float(inputs[0]))
        nxt = np.empty(self.nstates)
        nxt[0] = k + 1
        if k < self.first:
            u_k = 0.0
            carried = self._carried(x) if k > 0 else self.initial  # the zero state starts the law
            carried = np.concatenate([carried[p] for p in self.layout]) if carried else np.zeros(0)
        else:
            u_k, carried = self._law(k, x, inputs)
        for j, value in enumerate((u_k, y_hat_k, dy_hat_k)):
            window = x[1 + j * W : 1 + (j + 1) * W]
            nxt[1 + j * W : (j + 1) * W] = window[1:]
            nxt[(j + 1) * W] = value
        nxt[1 + 3 * W :] = carried
        return nxt

    def system(self, dt: Any, name: str) -> control.NonlinearIOSystem:
        """The ``control.NonlinearIOSystem`` with these functions."""
        import control

        if not (dt is True or (isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt)
                               and dt > 0)):
            raise ParameterError("dt", dt, "True (unspecified sample time) or a sample time > 0")
        return control.nlsys(self.update, self.output, inputs=self.input_labels, outputs=["u"],
                             states=self.state_labels, dt=dt, name=name)
