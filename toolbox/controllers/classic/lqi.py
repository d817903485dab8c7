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

**Several channels.** A model of ``ny`` outputs and ``nu >= ny`` inputs gets one
integrator per output, ``z(t+1) = z(t) + r(t) - y(t)`` with ``z, r, y`` in ``R^ny``:
``u(t) = -K_x x(t) - K_z z(t)`` with ``K_x`` ``nu × n`` and ``K_z`` ``nu × ny`` from
``control.dlqr`` on the augmented model, the cost
``sum_t y^T Q_y y + z^T Q_i z + u^T R u`` with diagonal weights (``q_y``, ``q_i`` one
per output, ``r`` one per input, a number meaning the same on every channel), and the
observer gain ``M = P C^T (C P C^T + R_n)^{-1}`` with diagonal noise variances (input
noise one per input, measurement noise one per output). Integrator ``z_l`` is held
while some saturated input ``j`` would be pushed further by it (``-K_z[j, l]`` times
the error ``l`` pushing ``u_j`` beyond its bound). With one input and one output these
are the single-channel equations, operation for operation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from ...channels import channel_values, per_channel_field
from ...errors import ParameterError
from ...registry import register
from ...rowwise import ordered_sum
from ...validation import set_field
from ..base import Law, LawRun
from .lti import PAPER_LINEARIZATION, state_space

__all__ = ["LQILaw", "LQIRun", "lqi_design", "PAPER_LINEARIZATION"]


def lqi_design(A, B, C, *, q_y, q_i, r, process_noise, measurement_noise
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The LQI gains and the observer gain of a model ``(A, B, C)`` of ``ny`` outputs and ``nu`` inputs.

    Parameters
    ----------
    A, B, C : ndarray
        ``n × n``, ``n × nu``, ``ny × n``.
    q_y, q_i, measurement_noise : float or array_like
        One per output (a number: the same on every output).
    r, process_noise : float or array_like
        One per input.

    Returns
    -------
    K_x : ndarray, shape (nu, n)
    K_z : ndarray, shape (nu, ny)
    M : ndarray, shape (n, ny)
        The current-estimate observer gain (see the module docs).
    L : ndarray, shape (n, ny)
        ``control.dlqe``'s predictor gain (``A M``).
    """
    import control

    n, ny, nu = A.shape[0], C.shape[0], B.shape[1]
    q_y, q_i, noise_y = (channel_values(k, v, ny, what="output") for k, v in
                         (("q_y", q_y), ("q_i", q_i), ("measurement_noise", measurement_noise)))
    r, noise_u = (channel_values(k, v, nu, what="input") for k, v in (("r", r), ("process_noise", process_noise)))
    A_a = np.block([[A, np.zeros((n, ny))], [-C, np.eye(ny)]])
    B_a = np.vstack([B, np.zeros((ny, nu))])
    Q_a = np.block([[(C.T * q_y) @ C, np.zeros((n, ny))], [np.zeros((ny, n)), np.diag(q_i)]])
    R_n = np.diag(noise_y)
    try:
        K, _, _ = control.dlqr(A_a, B_a, Q_a, np.diag(r))
        L, P, _ = control.dlqe(A, B, C, np.diag(noise_u), R_n)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ParameterError("model", "(A, B, C)", f"a stabilizable, detectable model ({exc})") from None
    K = np.asarray(K, dtype=float).reshape(nu, n + ny)
    S, PC = C @ P @ C.T + R_n, P @ C.T
    # S is symmetric: M = P C^T S^-1 = (S^-1 C P)^T; with one output S is a number, divided by.
    M = PC / S if ny == 1 else np.linalg.solve(S, PC.T).T
    return K[:, :n], K[:, n:], M, np.asarray(L, dtype=float).reshape(n, ny)


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class LQILaw(Law):
    """LQR with integral action and a Kalman observer on an LTI model (see the module docs).

    The plant must have the model's inputs and outputs. A weight, a noise variance or
    a bound is a number (the same on every channel) or one value per channel.

    Parameters
    ----------
    model : python-control LTI system, StateSpace or TransferFunction
        Discrete-time, strictly proper (``D = 0``), with at least as many inputs as
        outputs; default the paper plant's first regime linearized at the origin
        (:data:`~toolbox.controllers.classic.lti.PAPER_LINEARIZATION`).
    q_y : float or sequence of float, default 1.0
        Weight on ``y^2``, >= 0, per output.
    q_i : float or sequence of float, default 0.1
        Weight on the integral state ``z^2``, > 0, per output.
    r : float or sequence of float, default 1.0
        Weight on ``u^2``, > 0, per input.
    process_noise : float or sequence of float, default 1.0
        Variance of the input noise the observer assumes, > 0, per input.
    measurement_noise : float or sequence of float, default 1.0
        Variance of the measurement noise the observer assumes, > 0, per output.
    u_min, u_max : float or sequence of float, default -inf, inf
        Saturation of each input (with conditional integration).

    Raises
    ------
    ParameterError
        A bad weight, one of the wrong length, a model that is not a strictly proper
        discrete LTI system with ``nu >= ny``, or one ``dlqr`` / ``dlqe`` cannot
        design for; at the start of a run, a plant of other channels than the model's.
    """

    model: Any = PAPER_LINEARIZATION
    q_y: float | tuple[float, ...] = 1.0
    q_i: float | tuple[float, ...] = 0.1
    r: float | tuple[float, ...] = 1.0
    process_noise: float | tuple[float, ...] = 1.0
    measurement_noise: float | tuple[float, ...] = 1.0
    u_min: float | tuple[float, ...] = -math.inf
    u_max: float | tuple[float, ...] = math.inf

    config_slots: ClassVar[dict[str, str]] = {"model": "system"}
    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "q_y", per_channel_field("q_y", self.q_y, low=0.0))
        for name in ("q_i", "r", "process_noise", "measurement_noise"):
            set_field(self, name, per_channel_field(name, getattr(self, name), low=0.0, low_open=True))
        for name in ("u_min", "u_max"):
            set_field(self, name, per_channel_field(name, getattr(self, name), allow_inf=True))
        A, B, C, D = state_space(self.model, siso=False)
        ny, nu = C.shape[0], B.shape[1]
        low, high = (channel_values(k, getattr(self, k), nu, what="input") for k in ("u_min", "u_max"))
        if not np.all(low < high):
            where = " (on every input)" if nu > 1 else ""
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}{where}")
        if np.any(D != 0.0):
            raise ParameterError("model.D", float(D[0, 0]) if D.size == 1 else D.tolist(),
                                 "0 (a strictly proper model)")
        if ny > nu:
            raise ParameterError("model", f"{ny} outputs, {nu} inputs", "at least as many inputs as outputs (an "
                                 "integrator per output, each driven to 0)")
        K_x, K_z, M, L = lqi_design(A, B, C, q_y=self.q_y, q_i=self.q_i, r=self.r,
                                    process_noise=self.process_noise, measurement_noise=self.measurement_noise)
        object.__setattr__(self, "_design", {"A": A, "B": B, "C": C, "K_x": K_x, "K_z": K_z, "M": M, "L": L,
                                             "u_min": low, "u_max": high})

    @property
    def channels(self) -> tuple[int, int]:
        """``(ny, nu)``: the model's outputs and inputs (the plant's must be the same)."""
        return self._design["C"].shape[0], self._design["B"].shape[1]

    @property
    def design(self) -> dict[str, Any]:
        """The model's ``A``, ``B``, ``C`` and the gains ``K_x``, ``K_z``, ``M``, ``L`` (copies).

        Matrices as :func:`lqi_design` gives them; for a SISO model in single-channel
        form: ``B``, ``C``, ``K_x``, ``M``, ``L`` vectors and ``K_z`` a float.
        """
        d = {k: v.copy() for k, v in self._design.items() if k not in ("u_min", "u_max")}
        if self.channels == (1, 1):
            d.update(B=d["B"][:, 0], C=d["C"][0], K_x=d["K_x"][0], K_z=float(d["K_z"][0, 0]), M=d["M"][:, 0],
                     L=d["L"][:, 0])
        return d

    @property
    def lookback(self) -> int | None:
        """0: the law reads ``y_hat(t)`` and its own state only; None with several channels
        (see :attr:`iosys_missing`)."""
        return 0 if self.channels == (1, 1) else None

    @property
    def iosys_missing(self) -> str:
        """Why :meth:`~toolbox.controllers.Controller.to_iosys` refuses a model of several channels."""
        ny, nu = self.channels
        return (f"LQILaw on a model of {ny} outputs and {nu} inputs: Controller.to_iosys builds a system of one "
                "measurement and one input (the law of a SISO model); simulate runs this one")

    def check_channels(self, ny: int, nu: int) -> None:
        """Refuse a plant whose channels are not the model's.

        Raises
        ------
        ParameterError
            Naming the plant's channels and the model's.
        """
        if (ny, nu) != self.channels:
            raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                                 f"the model's {self.channels[0]} output(s) and {self.channels[1]} input(s): LQI is "
                                 "designed on it")

    def start(self, batch: int, steps: int, *, ny: int = 1, nu: int = 1) -> LQIRun:
        self.check_channels(ny, nu)
        return LQIRun(self, batch, steps)


class LQIRun(LawRun):
    """One batched LQI run; records ``lqi_integral`` (``z(t)``), ``(steps + 1, B)`` for a SISO
    model, else ``(steps + 1, B, ny)``.

    The run takes channel-last histories (:attr:`~toolbox.controllers.LawRun.channel_axis`);
    a direct call with single-channel histories, ``(steps + 1, B)``, gets ``(B,)`` back.
    Every product over states, outputs or inputs is an ordered row-wise sum
    (:mod:`toolbox.rowwise`): a realization's numbers do not depend on its batch.
    """

    #: The observer's prediction ``x_hat(t|t-1)`` and the integrals ``z``.
    carried = ("x", "z")
    channel_axis = True

    def __init__(self, law: LQILaw, batch: int, steps: int):
        d = law._design
        n, ny, nu = d["A"].shape[0], d["C"].shape[0], d["B"].shape[1]
        self._n, self._ny, self._nu = n, ny, nu
        # The coefficient rows of each ordered sum (row i of a matrix transposed: what multiplies state,
        # output or input i), held in lists, read once per term.
        self._A_rows, self._B_rows, self._C_rows = list(d["A"].T), list(d["B"].T), list(d["C"].T)
        self._M_rows, self._K_x_rows, self._K_z_rows = list(d["M"].T), list(d["K_x"].T), list(d["K_z"].T)
        self._push_rows = list(-d["K_z"])  # how the errors move input j: -K_z[j, l] per output l
        self.low, self.high = d["u_min"], d["u_max"]
        self._bounded = bool(np.isfinite(self.low).any() or np.isfinite(self.high).any())
        self._single = law.channels == (1, 1)
        self.x = np.zeros((batch, n))  # x_hat(t|t-1)
        self.z = np.zeros((batch, ny))
        self._log = np.full((steps + 1, batch, ny), np.nan)
        #: ``z(t)`` by step: ``(steps + 1, B)`` for a SISO model, else ``(steps + 1, B, ny)``.
        self.z_log = self._log[..., 0] if self._single else self._log

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        squeezed = y_hat.ndim == 2  # single-channel histories without their channel axis (a direct call)
        if squeezed:
            y_hat, y_star = y_hat[..., None], np.asarray(y_star)[..., None]
        y, x_prior, z = y_hat[t], self.x, self.z
        innovation = y - ordered_sum(x_prior[:, i : i + 1] * c for i, c in enumerate(self._C_rows))
        x = ordered_sum([x_prior, *(innovation[:, k : k + 1] * m for k, m in enumerate(self._M_rows))])  # x_hat(t|t)
        # u = -K_x x - K_z z (not -(K_x x + K_z z), which differs in the sign of a zero)
        v = (-ordered_sum(x[:, i : i + 1] * k for i, k in enumerate(self._K_x_rows))
             - ordered_sum(z[:, k : k + 1] * g for k, g in enumerate(self._K_z_rows)))
        error = y_star[t + 1] - y
        self._log[t] = z
        if self._bounded:
            u_t = np.clip(v, self.low, self.high)
            # Conditional integration: hold z_l where a saturated input u_j would be pushed further by it.
            held = None
            for j, gain in enumerate(self._push_rows):
                push, u_j = gain * error, u_t[:, j : j + 1]  # (B, ny): error l moves u_j by -K_z[j, l] error_l
                at_bound = ((u_j >= self.high[j]) & (push > 0)) | ((u_j <= self.low[j]) & (push < 0))
                held = at_bound if held is None else held | at_bound
            self.z = np.where(held, z, z + error)
        else:  # no bound: nothing saturates, nothing is held
            u_t = v
            self.z = z + error
        # x_hat(t+1|t) = A x_hat(t|t) + B u(t), the products over states, then inputs, added in order
        self.x = ordered_sum([*(x[:, i : i + 1] * a for i, a in enumerate(self._A_rows)),
                              *(u_t[:, j : j + 1] * b for j, b in enumerate(self._B_rows))])
        return u_t[:, 0] if squeezed else u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"lqi_integral": self.z_log}
