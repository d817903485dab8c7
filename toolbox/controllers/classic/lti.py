"""Linear models for the classic baselines (PID tuning, LQI): python-control systems as matrices.

* :func:`state_space` — ``(A, B, C, D)`` of a discrete-time python-control system (SISO
  unless asked otherwise; or its data form, :class:`~toolbox.plants.StateSpace` /
  :class:`~toolbox.plants.TransferFunction`), validated;
* :data:`PAPER_LINEARIZATION` — the paper plant's first regime linearized at the
  origin (see the baselines page of the docs);
* :func:`step_response` and :func:`first_order_fit` — the model's unit-step response in
  the toolbox's time convention and the first-order-plus-dead-time fit the PID rule
  uses (the area method).

Time convention (as :class:`~toolbox.plants.ControlSystemPlant` runs a system):
``x(t+1) = A x(t) + B u(t)`` and the output after ``u(t)`` is
``y(t+1) = C x(t+1) + D u(t)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import ParameterError
from ...plants.control_system import SystemData, TransferFunction, state_space_form

__all__ = ["PAPER_LINEARIZATION", "state_space", "dc_gain", "step_response", "first_order_fit"]

#: The paper plant's first regime linearized at the origin: ``2.5 y y1 / (1 + y^2 + y1^2)`` has a zero
#: gradient there and ``0.7 sin(s/2) cos(s/2) = 0.35 sin(s)`` (``s = y(t) + y(t-1)``) the gradient 0.35
#: in each output, so ``y(t+1) = 0.35 y(t) + 0.35 y(t-1) + 1.2 u(t) + 1.4 u(t-1)``:
#: ``(1.2 z + 1.4) / (z^2 - 0.35 z - 0.35)`` (poles 0.79 and -0.44, zero -1.17, DC gain 8.67).
PAPER_LINEARIZATION = TransferFunction(num=(1.2, 1.4), den=(1.0, -0.35, -0.35), dt=1)


def state_space(model: Any, name: str = "model", *, siso: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` as float arrays (``B`` ``n × nu``, ``C`` ``ny × n``, ``D`` ``ny × nu``:
    a column, a row and 1×1 for a SISO model).

    Parameters
    ----------
    model : control.StateSpace, control.TransferFunction, StateSpace or TransferFunction
        A discrete-time LTI system (``dt`` True or > 0) with at least one state; a
        transfer-function matrix is realized by
        :func:`~toolbox.plants.control_system.state_space_form`.
    name : str
        The parameter's name in error messages.
    siso : bool, default True
        Refuse a model of several inputs or outputs (False: take any).

    Raises
    ------
    ParameterError
        Not an LTI system, continuous-time, not SISO (with ``siso``), or without states.
    """
    import control

    sys = model.build() if isinstance(model, SystemData) else model
    if isinstance(sys, control.TransferFunction):
        sys = state_space_form(sys)
    if not isinstance(sys, control.StateSpace):
        raise ParameterError(name, type(model).__name__, "a python-control LTI system (ss or tf) or its data form "
                                                        "(StateSpace, TransferFunction)")
    if not sys.isdtime(strict=True):
        raise ParameterError(f"{name}.dt", sys.dt, "a discrete-time system (dt True or > 0)")
    if siso and (sys.ninputs != 1 or sys.noutputs != 1):
        raise ParameterError(name, f"{sys.ninputs} inputs, {sys.noutputs} outputs", "a SISO system")
    if sys.nstates < 1:
        raise ParameterError(name, "a static gain", "a system with at least one state")
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))


def dc_gain(A, B, C, D) -> float:
    """The static gain ``C (I - A)^-1 B + D`` (inf for a pole at 1)."""
    n = A.shape[0]
    try:
        return float((C @ np.linalg.solve(np.eye(n) - A, B) + D)[0, 0])
    except np.linalg.LinAlgError:
        return math.inf


def step_response(A, B, C, D, steps: int) -> np.ndarray:
    """``y(0) ... y(steps)`` after ``u(t) = 1`` for ``t >= 0`` from rest (``y(0) = 0``)."""
    x = np.zeros(A.shape[0])
    y = np.zeros(steps + 1)
    b, c, d = B[:, 0], C[0], float(D[0, 0])
    for k in range(steps):
        x = A @ x + b
        y[k + 1] = c @ x + d
    return y


def first_order_fit(A, B, C, D, steps: int | None = None) -> tuple[float, float, float]:
    """``(K, T, L)``: gain, time constant and dead time of a first-order-plus-dead-time model
    ``K e^{-sL} / (1 + sT)`` fitted to the step response by the area method.

    Åström and Hägglund, *Advanced PID Control* (ISA 2006), Section 2.7: with the
    static gain ``K``, ``A0 = ∫ (K - y) dt`` gives ``T_ar = A0 / K = T + L`` and
    ``A1 = ∫_0^{T_ar} y dt`` gives ``T = e A1 / K``. The sampled response is read as
    held between samples (sample time 1), so the integrals are sums.

    Parameters
    ----------
    A, B, C, D : ndarray
        The model (see :func:`state_space`).
    steps : int, optional
        Length of the response used (default: until it is within 1e-9 of ``K``, at most
        100000 samples).

    Raises
    ------
    ParameterError
        The model is not stable or its static gain is 0.
    """
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        raise ParameterError("model", "poles on or outside the unit circle", "a stable model (the step response "
                                                                              "rule needs a settled response)")
    K = dc_gain(A, B, C, D)
    if K == 0.0 or not math.isfinite(K):
        raise ParameterError("model", f"static gain {K}", "a nonzero finite static gain")
    if steps is None:
        radius = float(np.max(np.abs(np.linalg.eigvals(A))))
        steps = 100000 if radius == 0 else int(min(100000, max(50, math.ceil(math.log(1e-12) / math.log(radius)))))
    y = step_response(A, B, C, D, steps)
    a0 = float(np.sum(K - y[:-1]))
    t_ar = a0 / K
    m = min(int(math.floor(t_ar)), steps - 1)
    a1 = float(np.sum(y[:m]) + (t_ar - m) * y[m])
    T = math.e * a1 / K
    return K, T, t_ar - T
