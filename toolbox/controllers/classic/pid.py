"""A discrete PID law with a derivative filter and anti-windup, its gains given or tuned.

Per step, with ``r(t) = y*(t+1)`` (the value the output should take next, as the
MFAC laws aim at) and the received ``y_hat(t)``, the law is Åström and Hägglund's
computer code (*Advanced PID Control*, ISA 2006, Section 13.4) with sample time 1:

.. math::

    P(t) &= k_p (b\\, r(t) - \\hat y(t)), \\\\
    D(t) &= \\frac{T_f}{T_f + 1} D(t-1) - \\frac{k_d}{T_f + 1} (\\hat y(t) - \\hat y(t-1)), \\\\
    v(t) &= P(t) + I(t) + D(t), \\qquad u(t) = \\mathrm{sat}(v(t)), \\\\
    I(t+1) &= I(t) + k_i (r(t) - \\hat y(t)) + k_t (u(t) - v(t)).

The derivative acts on the measurement (no kick at a reference step) through a
first-order filter of time constant ``T_f``; the back-calculation term ``k_t (u - v)``
unwinds the integrator while the output saturates.

The gains are given (``kp``, ``ki``, ``kd``) or tuned from a python-control LTI
``model`` by the AMIGO rules (Åström and Hägglund 2006, Section 7.6) applied to the
first-order-plus-dead-time fit of the model's step response
(:func:`~toolbox.controllers.classic.lti.first_order_fit`); see :func:`amigo_gains`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from ...errors import ParameterError
from ...registry import register
from ...validation import check_choice, check_real, set_field
from ..base import Law, LawRun
from .lti import first_order_fit, state_space

__all__ = ["RULES", "amigo_gains", "PIDLaw", "PIDRun"]

#: Tuning rules of :func:`amigo_gains`.
RULES = ("amigo_pid", "amigo_pi")
#: ``T_f = T_d / N``: the derivative filter's usual ``N`` (Åström and Hägglund 2006, Section 3.4).
FILTER_N = 10.0


def amigo_gains(model: Any, rule: str = "amigo_pid") -> dict[str, float]:
    """PID (or PI) gains from an LTI model by the AMIGO rules.

    The model's step response is fitted by ``K e^{-sL} / (1 + sT)`` (area method); then

    * ``"amigo_pid"``: ``K_c = (0.2 + 0.45 T / L) / K``,
      ``T_i = L (0.4 L + 0.8 T) / (L + 0.1 T)``, ``T_d = 0.5 L T / (0.3 L + T)``;
    * ``"amigo_pi"``: ``K_c = 0.15 / K + (0.35 - L T / (L + T)^2) T / (K L)``,
      ``T_i = 0.35 L + 13 L T^2 / (T^2 + 12 L T + 7 L^2)``, ``T_d = 0``;

    and ``kp = K_c``, ``ki = K_c / T_i``, ``kd = K_c T_d``, ``tf = T_d / 10`` (sample time 1).

    Parameters
    ----------
    model : python-control LTI system or its data form
        Stable, discrete-time, SISO (see :func:`~toolbox.controllers.classic.lti.state_space`).
    rule : {"amigo_pid", "amigo_pi"}

    Returns
    -------
    dict
        ``kp``, ``ki``, ``kd``, ``tf`` and the fit ``K``, ``T``, ``L``.

    Raises
    ------
    ParameterError
        An unstable model, a zero gain, or a fit without dead time (``L <= 0``).
    """
    check_choice("rule", rule, RULES)
    K, T, L = first_order_fit(*state_space(model))
    if not L > 0:
        raise ParameterError("model", f"fitted dead time L = {L:.3g}", "a response the rule can fit with L > 0")
    if rule == "amigo_pid":
        kc = (0.2 + 0.45 * T / L) / K
        ti = L * (0.4 * L + 0.8 * T) / (L + 0.1 * T)
        td = 0.5 * L * T / (0.3 * L + T)
    else:
        kc = 0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L)
        ti = 0.35 * L + 13 * L * T**2 / (T**2 + 12 * L * T + 7 * L**2)
        td = 0.0
    return {"kp": kc, "ki": kc / ti, "kd": kc * td, "tf": td / FILTER_N, "K": K, "T": T, "L": L}


@register
@dataclasses.dataclass(frozen=True, kw_only=True)
class PIDLaw(Law):
    """Discrete PID with derivative filter and back-calculation anti-windup (see the module docs).

    Parameters
    ----------
    kp, ki, kd : float, optional
        Proportional, integral and derivative gains (sample time 1; ``ki``, ``kd``
        default 0). Give them, or give ``model`` and leave them out.
    tf : float, optional
        Time constant of the derivative filter, >= 0 samples (0: a plain backward
        difference); default ``kd / (kp N)`` with ``N = 10``, i.e. ``T_d / 10``.
    b : float, default 1.0
        Set-point weight of the proportional term, in [0, 1].
    kt : float, optional
        Back-calculation gain ``1 / T_t``, >= 0 (0: no anti-windup); default
        ``1 / sqrt(T_i T_d)``, or ``1 / T_i`` without derivative action
        (``T_i = kp / ki``, ``T_d = kd / kp``); required for pure integral action
        (``kp = 0 < ki``, where ``T_i = 0``).
    u_min, u_max : float, default -inf, inf
        Saturation of the output (what the anti-windup tracks).
    model : python-control LTI system, StateSpace or TransferFunction, optional
        Tune the gains from this model by ``rule`` (:func:`amigo_gains`).
    rule : {"amigo_pid", "amigo_pi"}, default "amigo_pid"
        The tuning rule, used with ``model``.

    Raises
    ------
    ParameterError
        Gains together with ``model`` (or neither), negative gains, a bad model, pure
        integral action (``kp = 0 < ki``) without ``kt``.
    """

    kp: float | None = None
    ki: float | None = None
    kd: float | None = None
    tf: float | None = None
    b: float = 1.0
    kt: float | None = None
    u_min: float = -math.inf
    u_max: float = math.inf
    model: Any = None
    rule: str = "amigo_pid"

    config_slots: ClassVar[dict[str, str]] = {"model": "system"}

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "rule", check_choice("rule", self.rule, RULES))
        if self.model is not None:
            for name in ("kp", "ki", "kd"):
                if getattr(self, name) is not None:
                    raise ParameterError(name, getattr(self, name), "None when model is given (the gains are tuned "
                                                                    "from it)")
            tuned = amigo_gains(self.model, self.rule)
            kp, ki, kd, tf_default = tuned["kp"], tuned["ki"], tuned["kd"], tuned["tf"]
        else:
            if self.kp is None:
                raise ParameterError("kp", None, "a proportional gain (or a model to tune the gains from)")
            kp = check_real("kp", self.kp, low=0.0)
            ki = check_real("ki", 0.0 if self.ki is None else self.ki, low=0.0)
            kd = check_real("kd", 0.0 if self.kd is None else self.kd, low=0.0)
            for name, value in (("kp", kp), ("ki", ki), ("kd", kd)):
                if getattr(self, name) is not None:
                    set_field(self, name, value)
            tf_default = kd / (kp * FILTER_N) if kp > 0 else 0.0
        tf = tf_default if self.tf is None else check_real("tf", self.tf, low=0.0)
        if self.tf is not None:
            set_field(self, "tf", tf)
        set_field(self, "b", check_real("b", self.b, low=0.0, high=1.0))
        if self.kt is None:
            ti = kp / ki if ki > 0 else math.inf
            td = kd / kp if kp > 0 else 0.0
            if ti == 0.0:  # kp = 0 < ki: pure integral action, where 1 / T_i is infinite
                raise ParameterError("kt", None, "a back-calculation gain >= 0 when kp = 0 and ki > 0 (the default "
                                                 "1 / T_i is infinite there, T_i = kp / ki = 0)")
            kt = 0.0 if not math.isfinite(ti) else 1.0 / (math.sqrt(ti * td) if td > 0 else ti)
        else:
            kt = check_real("kt", self.kt, low=0.0)
            set_field(self, "kt", kt)
        set_field(self, "u_min", check_real("u_min", self.u_min, allow_inf=True))
        set_field(self, "u_max", check_real("u_max", self.u_max, allow_inf=True))
        if not self.u_min < self.u_max:
            raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}")
        object.__setattr__(self, "_gains", {"kp": kp, "ki": ki, "kd": kd, "tf": tf, "b": self.b, "kt": kt})

    @property
    def gains(self) -> dict[str, float]:
        """The gains the law runs with: ``kp, ki, kd, tf, b, kt`` (tuned or given, defaults filled)."""
        return dict(self._gains)

    @property
    def lookback(self) -> int:
        """1: the derivative reads ``y_hat(t-1)``."""
        return 1

    def start(self, batch: int, steps: int) -> PIDRun:
        return PIDRun(self, batch, steps)


class PIDRun(LawRun):
    """One batched PID run; records the integral state ``pid_integral`` ``(steps + 1, B)``."""

    #: The integral and the filtered derivative.
    carried = ("integral", "derivative")

    def __init__(self, law: PIDLaw, batch: int, steps: int):
        g = law.gains
        self.kp, self.ki, self.b, self.kt = g["kp"], g["ki"], g["b"], g["kt"]
        self.ad = g["tf"] / (g["tf"] + 1.0)
        self.bd = g["kd"] / (g["tf"] + 1.0)
        self.low, self.high = law.u_min, law.u_max
        self.integral = np.zeros(batch)
        self.derivative = np.zeros(batch)
        self.integral_log = np.full((steps + 1, batch), np.nan)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        y, r = y_hat[t], y_star[t + 1]
        self.derivative = self.ad * self.derivative - self.bd * (y - y_hat[t - 1])
        v = self.kp * (self.b * r - y) + self.integral + self.derivative
        u_t = np.clip(v, self.low, self.high)
        self.integral_log[t] = self.integral
        self.integral = self.integral + self.ki * (r - y) + self.kt * (u_t - v)
        return u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"pid_integral": self.integral_log}
