"""LQI: LQR with integral action on a python-control LTI model, with a Kalman observer.

The model ``x(t+1) = A x(t) + B u(t)``, ``y(t) = C x(t)`` (strictly proper, the time
convention of :class:`~toolbox.plants.ControlSystemPlant`) is augmented with the
integral of the tracking error, ``z(t+1) = z(t) + r(t) - y(t)`` with
``r(t) = y*(t+1)`` (the value the output should take next, as the MFAC laws aim at).
``control.dlqr`` gives the gain of ``u(t) = -K_x x(t) - K_z z(t)`` that minimizes

.. math::

    \\sum_t \\; q_y\\, y(t)^2 + q_i\\, z(t)^2 + r\\, u(t)^2

for the augmented model (deviations from the operating point: the integral state
removes the offset, so no set-point feedforward is needed). Only ``y`` crosses the
network, so the state is estimated from what the receiver delivers, ``y_hat(t)``,
by the steady-state Kalman filter of ``control.dlqe`` (input noise of variance
``process_noise`` through ``B``, measurement noise of variance ``measurement_noise``),
in its current-estimate form:

.. math::

    \\hat x(t|t) &= \\hat x(t|t-1) + M (\\hat y(t) - C \\hat x(t|t-1)), \\quad
    M = P C^T (C P C^T + R_n)^{-1}, \\\\
    \\hat x(t+1|t) &= A \\hat x(t|t) + B u(t)

(``P`` is ``dlqe``'s Riccati solution; its predictor gain is ``L = A M``). With
bounds the output is saturated, and the integrator is held (conditional
integration) while the saturated input pushes the same way as the error.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...registry import register
from ...rowwise import rows_dot, rows_times
from ...validation import check_real, set_field
from ..base import Law, LawRun
from .lti import PAPER_LINEARIZATION, state_space

__all__ = ["LQILaw", "LQIRun", "lqi_design", "PAPER_LINEARIZATION"]


def lqi_design(A, B, C, *, q_y: float, q_i: float, r: float, process_noise: float,
               measurement_noise: float) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """The LQI gains and the observer gain of a model ``(A, B, C)``.

    Returns
    -------
    K_x : ndarray, shape (n,)
    K_z : float
    M : ndarray, shape (n,)
        The current-estimate observer gain (see the module docs).
    L : ndarray, shape (n,)
        ``control.dlqe``'s predictor gain (``A M``).
    """
    import control

    n = A.shape[0]
    A_a = np.block([[A, np.zeros((n, 1))], [-C, np.ones((1, 1))]])
    B_a = np.vstack([B, np.zeros((1, 1))])
    Q_a = np.block([[q_y * C.T @ C, np.zeros((n, 1))], [np.zeros((1, n)), np.full((1, 1), q_i)]])
    try:
        K, _, _ = control.dlqr(A_a, B_a, Q_a, np.array([[r]]))
        L, P, _ = control.dlqe(A, B, C, np.array([[process_noise]]), np.array([[measurement_noise]]))
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ParameterError("model", "(A, B, C)", f"a stabilizable, detectable model ({exc})") from None
    K = np.asarray(K, dtype=float).reshape(-1)
    M = (P @ C.T / (C @ P @ C.T + measurement_noise)).reshape(-1)
    return K[:n], float(K[n]), M, np.asarray(L, dtype=float).reshape(-1)


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class LQILaw(Law):
    """LQR with integral action and a Kalman observer on an LTI model (see the module docs).

    Parameters
    ----------
    model : python-control LTI system, StateSpace or TransferFunction
        Discrete-time, SISO, strictly proper (``D = 0``); default the paper plant's
        first regime linearized at the origin
        (:data:`~toolbox.controllers.classic.lti.PAPER_LINEARIZATION`).
    q_y : float, default 1.0
        Weight on ``y^2``, >= 0.
    q_i : float, default 0.1
        Weight on the integral state ``z^2``, > 0.
    r : float, default 1.0
        Weight on ``u^2``, > 0.
    process_noise : float, default 1.0
        Variance of the input noise the observer assumes, > 0.
    measurement_noise : float, default 1.0
        Variance of the measurement noise the observer assumes, > 0.
    u_min, u_max : float, default -inf, inf
        Saturation of the output (with conditional integration).

    Raises
    ------
    ParameterError
        A bad weight, a model that is not a strictly proper discrete SISO LTI system,
        or one ``dlqr`` / ``dlqe`` cannot design for.
    """

    model: Any = PAPER_LINEARIZATION
    q_y: float = 1.0
    q_i: float = 0.1
    r: float = 1.0
    process_noise: float = 1.0
    measurement_noise: float = 1.0
    u_min: float = -math.inf
    u_max: float = math.inf

    config_slots: ClassVar[dict[str, str]] = {"model": "system"}
    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "q_y", check_real("q_y", self.q_y, low=0.0))
        for name in ("q_i", "r", "process_noise", "measurement_noise"):
            set_field(self, name, check_real(name, getattr(self, name), low=0.0, low_open=True))
        set_field(self, "u_min", check_real("u_min", self.u_min, allow_inf=True))
        set_field(self, "u_max", check_real("u_max", self.u_max, allow_inf=True))
        if not self.u_min < self.u_max:
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}")
        A, B, C, D = state_space(self.model)
        if D[0, 0] != 0.0:
            raise ParameterError("model.D", float(D[0, 0]), "0 (a strictly proper model)")
        K_x, K_z, M, L = lqi_design(A, B, C, q_y=self.q_y, q_i=self.q_i, r=self.r,
                                    process_noise=self.process_noise, measurement_noise=self.measurement_noise)
        object.__setattr__(self, "_design", {"A": A, "B": B[:, 0], "C": C[0], "K_x": K_x, "K_z": K_z, "M": M,
                                             "L": L})

    @property
    def design(self) -> dict[str, Any]:
        """The model's ``A``, ``B``, ``C`` and the gains ``K_x``, ``K_z``, ``M``, ``L`` (copies)."""
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._design.items()}

    @property
    def lookback(self) -> int:
        """0: the law reads ``y_hat(t)`` and its own state only."""
        return 0

    def start(self, batch: int, steps: int) -> LQIRun:
        return LQIRun(self, batch, steps)


class LQIRun(LawRun):
    """One batched LQI run; records ``lqi_integral`` (``z(t)``), ``(steps + 1, B)``."""

    #: The observer's prediction ``x_hat(t|t-1)`` and the integral ``z``.
    carried = ("x", "z")

    def __init__(self, law: LQILaw, batch: int, steps: int):
        d = law._design
        self.A_T, self.b, self.c = d["A"].T, d["B"], d["C"]
        self.K_x, self.K_z, self.M = d["K_x"], d["K_z"], d["M"]
        self.low, self.high = law.u_min, law.u_max
        self.x = np.zeros((batch, d["A"].shape[0]))  # x_hat(t|t-1)
        self.z = np.zeros(batch)
        self.z_log = np.full((steps + 1, batch), np.nan)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        y = y_hat[t]
        x = self.x + (y - rows_dot(self.x, self.c))[:, None] * self.M  # x_hat(t|t)
        v = -rows_dot(x, self.K_x) - self.K_z * self.z
        u_t = np.clip(v, self.low, self.high)
        error = y_star[t + 1] - y
        # Conditional integration: hold z where the input saturated and the error would push it further.
        # u = -K_z z, so the error moves u by -K_z * error.
        push = -self.K_z * error
        held = ((u_t >= self.high) & (push > 0)) | ((u_t <= self.low) & (push < 0))
        self.z_log[t] = self.z
        self.z = np.where(held, self.z, self.z + error)
        self.x = rows_times(x, self.A_T) + u_t[:, None] * self.b
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"lqi_integral": self.z_log}
