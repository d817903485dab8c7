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

**Several channels: one loop per pairing.** On a plant with ``ny`` outputs and ``nu``
inputs the law is decentralized: loop ``k`` reads output ``o_k`` and drives input
``i_k`` by the equations above, alone (``pairing`` lists the pairs; by default output
``k`` with input ``k`` on a square plant). Every parameter is a number, the same in
every loop, or one value per loop; an input no loop drives is held at 0. From a model
of several channels each loop is tuned on its own element, the response of output
``o_k`` to input ``i_k`` (the interaction between loops is left to the pairing, as in
decentralized tuning). With one loop this is the single-channel law, operation for
operation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from ...channels import channel_values, loop_pairs, per_channel_field
from ...errors import ParameterError
from ...registry import register
from ...validation import check_choice, set_field
from ..base import Law, LawRun
from .lti import first_order_fit, state_space

__all__ = ["RULES", "amigo_gains", "PIDLaw", "PIDRun"]

#: The parameters of a loop, in the order :attr:`PIDLaw.gains` lists them.
LOOP_GAINS = ("kp", "ki", "kd", "tf", "b", "kt")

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
    return _amigo(*first_order_fit(*state_space(model)), rule)


def _amigo(K: float, T: float, L: float, rule: str) -> dict[str, float]:
    """The AMIGO gains of a first-order-plus-dead-time fit (see :func:`amigo_gains`)."""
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

    Every gain and bound is a number (the same in every loop) or one value per loop
    (a sequence, in loop order; see ``pairing``).

    Parameters
    ----------
    kp, ki, kd : float or sequence of float, optional
        Proportional, integral and derivative gains (sample time 1; ``ki``, ``kd``
        default 0). Give them, or give ``model`` and leave them out.
    tf : float or sequence of float, optional
        Time constant of the derivative filter, >= 0 samples (0: a plain backward
        difference); default ``kd / (kp N)`` with ``N = 10``, i.e. ``T_d / 10``.
    b : float or sequence of float, default 1.0
        Set-point weight of the proportional term, in [0, 1].
    kt : float or sequence of float, optional
        Back-calculation gain ``1 / T_t``, >= 0 (0: no anti-windup); default
        ``1 / sqrt(T_i T_d)``, or ``1 / T_i`` without derivative action
        (``T_i = kp / ki``, ``T_d = kd / kp``); required for pure integral action
        (``kp = 0 < ki``, where ``T_i = 0``).
    u_min, u_max : float or sequence of float, default -inf, inf
        Saturation of each loop's input (what the anti-windup tracks).
    model : python-control LTI system, StateSpace or TransferFunction, optional
        Tune the gains from this model by ``rule`` (:func:`amigo_gains`), each loop on
        its element of a model with several channels; the plant must then have the
        model's channels.
    rule : {"amigo_pid", "amigo_pi"}, default "amigo_pid"
        The tuning rule, used with ``model``.
    pairing : sequence, optional
        Which output each loop reads and which input it drives: one input index per
        output (``pairing = (1, 0)``: output 0 through input 1, output 1 through
        input 0), or ``(output, input)`` pairs, one per loop (``((0, 1), (1, 0))``;
        fewer loops than outputs leave the other outputs uncontrolled). Each output
        and each input is in at most one loop. Default: output ``k`` with input
        ``k``, which needs a square plant.

    Raises
    ------
    ParameterError
        Gains together with ``model`` (or neither), negative gains, a bad model, a
        malformed pairing, per-loop values of different lengths, pure integral action
        (``kp = 0 < ki``) without ``kt``; at the start of a run, a pairing or per-loop
        values that do not fit the plant's channels.
    """

    kp: float | tuple[float, ...] | None = None
    ki: float | tuple[float, ...] | None = None
    kd: float | tuple[float, ...] | None = None
    tf: float | tuple[float, ...] | None = None
    b: float | tuple[float, ...] = 1.0
    kt: float | tuple[float, ...] | None = None
    u_min: float | tuple[float, ...] = -math.inf
    u_max: float | tuple[float, ...] = math.inf
    model: Any = None
    rule: str = "amigo_pid"
    pairing: tuple | None = None

    config_slots: ClassVar[dict[str, str]] = {"model": "system"}
    batch_independent = True  # elementwise over the batch (Law.batch_independent)

    def __post_init__(self) -> None:
        super().__post_init__()
        set_field(self, "rule", check_choice("rule", self.rule, RULES))
        pairs = loop_pairs(self.pairing)
        if pairs is not None:
            set_field(self, "pairing", pairs[1])
            pairs = pairs[0]
        values: dict[str, Any] = {}
        if self.model is not None:
            for name in ("kp", "ki", "kd"):
                if getattr(self, name) is not None:
                    raise ParameterError(name, getattr(self, name), "None when model is given (the gains are tuned "
                                                                    "from it)")
            channels, tuned = _tuned(self.model, self.rule, pairs)
        else:
            channels, tuned = None, None
            if self.kp is None:
                raise ParameterError("kp", None, "a proportional gain (or a model to tune the gains from)")
            for name in ("kp", "ki", "kd"):
                given = getattr(self, name)
                values[name] = per_channel_field(name, 0.0 if given is None else given, low=0.0)
                if given is not None:
                    set_field(self, name, values[name])
        for name, bounds in (("tf", dict(low=0.0)), ("b", dict(low=0.0, high=1.0)), ("kt", dict(low=0.0)),
                             ("u_min", dict(allow_inf=True)), ("u_max", dict(allow_inf=True))):
            if getattr(self, name) is not None:
                values[name] = per_channel_field(name, getattr(self, name), **bounds)
                set_field(self, name, values[name])
        # How many loops the parameters fix: the model's pairs, the pairing, or the per-loop values.
        # A SISO model without a pairing tunes the one loop of the single-channel law.
        loops = len(pairs) if pairs is not None else None if channels in (None, (1, 1)) else len(tuned)
        for name, v in values.items():
            if not isinstance(v, tuple):
                continue
            if channels == (1, 1) and len(v) != 1:
                raise ParameterError(name, v, "a number or one value: the model has one output and one input")
            if loops is None:
                loops = len(v)
            elif len(v) != loops:
                raise ParameterError(name, v, f"a number or {loops} values, one per loop (as the pairing, the "
                                              "model or the other per-loop values have)")
        gains = [_loop_gains(k, values, None if tuned is None else tuned[k]) for k in range(loops or 1)]
        for k, g in enumerate(gains):
            if not g["u_min"] < g["u_max"]:
                where = f" (in every loop; not in loop {k})" if len(gains) > 1 else ""
                raise ParameterError("u_min", self.u_min, f"< u_max = {self.u_max}{where}")
        object.__setattr__(self, "_loops", loops)
        object.__setattr__(self, "_pairs", pairs)
        object.__setattr__(self, "_channels", channels)
        object.__setattr__(self, "_gain_list", gains)

    @property
    def gains(self) -> dict[str, float | tuple[float, ...]]:
        """The gains the law runs with: ``kp, ki, kd, tf, b, kt`` (tuned or given, defaults filled):
        floats when the parameters hold for every loop, else tuples of one per loop."""
        if self._loops is None:
            return {name: self._gain_list[0][name] for name in LOOP_GAINS}
        return {name: tuple(g[name] for g in self._gain_list) for name in LOOP_GAINS}

    @property
    def lookback(self) -> int | None:
        """1: the derivative reads ``y_hat(t-1)``; None for a law that fixes several loops
        (its I/O system would need one input per channel, see :attr:`iosys_missing`)."""
        return 1 if (self._loops or 1) == 1 else None

    @property
    def iosys_missing(self) -> str:
        """Why :meth:`~toolbox.controllers.Controller.to_iosys` refuses a law of several loops."""
        return (f"PIDLaw with {self._loops} loops: Controller.to_iosys builds a system of one measurement and one "
                "input; a PID whose parameters hold for every loop becomes one (the single-loop law), and a "
                "multi-loop system is a set of those (one per pairing), or the toolbox's simulate")

    def check_channels(self, ny: int, nu: int) -> None:
        """Refuse a plant the pairing, the per-loop values or the model do not fit.

        Raises
        ------
        ParameterError
            Naming ``pairing`` (out of range, or missing for a non-square plant), the
            first per-loop parameter of another length than the loops, or the plant's
            channels when they are not the model's.
        """
        self._loop_setup(ny, nu)

    def _loop_setup(self, ny: int, nu: int) -> tuple[list[tuple[int, int]], dict[str, np.ndarray]]:
        """The pairs and each parameter as an array of one value per loop, for a plant of ``ny`` × ``nu``."""
        if self._channels is not None and self._channels != (ny, nu):
            raise ParameterError("plant channels", f"{ny} output(s), {nu} input(s)",
                                 f"the model's {self._channels[0]} output(s) and {self._channels[1]} input(s): "
                                 "the gains were tuned on it")
        pairs = self._pairs
        if pairs is None:
            if ny != nu:
                raise ParameterError("pairing", None, f"the loops of this plant of {ny} outputs and {nu} inputs: one "
                                     "input per output, or (output, input) pairs, e.g. pairing = [[0, 0], [1, 1]] "
                                     "(without one, output k goes with input k, which needs a square plant)")
            pairs = [(k, k) for k in range(ny)]
        bad = [(o, i) for o, i in pairs if o >= ny or i >= nu]
        if bad:
            raise ParameterError("pairing", self.pairing, f"outputs in 0 ... {ny - 1} and inputs in 0 ... {nu - 1} "
                                 f"(the plant's); {bad[0]} is not")
        loops = len(pairs)
        if self._loops is None:
            gains = {name: channel_values(name, self._gain_list[0][name], loops, what="loop")
                     for name in (*LOOP_GAINS, "u_min", "u_max")}
        else:
            if self._loops != loops:  # the per-loop values without a pairing, against a square plant's outputs
                name = next(n for n in (*LOOP_GAINS, "u_min", "u_max") if isinstance(getattr(self, n), tuple))
                channel_values(name, getattr(self, name), loops, what="loop: output k with input k")
            gains = {name: np.array([g[name] for g in self._gain_list]) for name in (*LOOP_GAINS, "u_min", "u_max")}
        return pairs, gains

    def start(self, batch: int, steps: int, *, ny: int = 1, nu: int = 1) -> PIDRun:
        pairs, gains = self._loop_setup(ny, nu)
        return PIDRun(self, batch, steps, pairs=pairs, gains=gains, ny=ny, nu=nu)


def _tuned(model: Any, rule: str, pairs: list[tuple[int, int]] | None) -> tuple[tuple[int, int], list[dict]]:
    """The model's channels and the AMIGO gains of each loop, tuned on its element (a SISO model
    without a pairing: its one set of gains, :func:`amigo_gains` as the single-channel law has it)."""
    A, B, C, D = state_space(model, siso=False)
    ny, nu = C.shape[0], B.shape[1]
    if (ny, nu) == (1, 1) and pairs is None:
        return (1, 1), [amigo_gains(model, rule)]
    if pairs is None:
        if ny != nu:
            raise ParameterError("pairing", None, f"the loops of the model's {ny} outputs and {nu} inputs (one input "
                                 "per output, or (output, input) pairs): without one it must be square")
        pairs = [(k, k) for k in range(ny)]
    tuned = []
    for o, i in pairs:
        if o >= ny or i >= nu:
            raise ParameterError("pairing", pairs, f"outputs in 0 ... {ny - 1} and inputs in 0 ... {nu - 1} (the "
                                 f"model's); {(o, i)} is not")
        try:
            fit = first_order_fit(A, B[:, i : i + 1], C[o : o + 1], D[o : o + 1, i : i + 1])
        except ParameterError as err:
            raise ParameterError("model", f"the element output {o} / input {i}: {err.value}", err.allowed) from None
        tuned.append(_amigo(*fit, rule))
    return (ny, nu), tuned


def _loop_gains(k: int, values: dict[str, Any], tuned: dict[str, float] | None) -> dict[str, float]:
    """Loop ``k``'s parameters as floats, the defaults filled in (the single-channel rules)."""

    def value(name: str, default: float) -> float:
        v = values.get(name, default)
        return v[k] if isinstance(v, tuple) else v

    if tuned is not None:
        kp, ki, kd, tf_default = tuned["kp"], tuned["ki"], tuned["kd"], tuned["tf"]
    else:
        kp, ki, kd = value("kp", 0.0), value("ki", 0.0), value("kd", 0.0)
        tf_default = kd / (kp * FILTER_N) if kp * kd > 0 else 0.0
    tf = value("tf", tf_default)
    if "kt" in values:
        kt = value("kt", 0.0)
    else:
        # T_i and T_d are positive for a reverse-acting loop too (kp, ki, kd all < 0, tuned on a
        # negative gain); the back-calculation term acts on I in input units, so kt > 0 either way.
        ti = kp / ki if kp * ki > 0 or (kp == 0 and ki != 0) else math.inf
        td = kd / kp if kp * kd > 0 else 0.0
        if ti == 0.0:  # kp = 0 < ki: pure integral action, where 1 / T_i is infinite
            raise ParameterError("kt", None, "a back-calculation gain >= 0 when kp = 0 and ki > 0 (the default "
                                             "1 / T_i is infinite there, T_i = kp / ki = 0)")
        kt = 0.0 if not math.isfinite(ti) else 1.0 / (math.sqrt(ti * td) if td > 0 else ti)
    return {"kp": kp, "ki": ki, "kd": kd, "tf": tf, "b": value("b", 1.0), "kt": kt,
            "u_min": value("u_min", -math.inf), "u_max": value("u_max", math.inf)}


class PIDRun(LawRun):
    """One batched PID run, one loop per pair; records the integral states ``pid_integral``,
    ``(steps + 1, B)`` for one loop on a single-channel plant, else ``(steps + 1, B, loops)``.

    The run takes channel-last histories (:attr:`~toolbox.controllers.LawRun.channel_axis`);
    a direct call with single-channel histories, ``(steps + 1, B)``, gets ``(B,)`` back.
    """

    #: The integral and the filtered derivative.
    carried = ("integral", "derivative")
    channel_axis = True

    def __init__(self, law: PIDLaw, batch: int, steps: int, *, pairs: list[tuple[int, int]] | None = None,
                 gains: dict[str, np.ndarray] | None = None, ny: int = 1, nu: int = 1):
        if pairs is None or gains is None:
            pairs, gains = law._loop_setup(ny, nu)
        loops = len(pairs)

        def per_loop(values):  # one loop: a float (a number times an array is cheaper than a broadcast)
            return float(values[0]) if loops == 1 else np.asarray(values, dtype=float)

        self.kp, self.ki, self.b, self.kt = (per_loop(gains[k]) for k in ("kp", "ki", "b", "kt"))
        self.ad = per_loop([tf / (tf + 1.0) for tf in gains["tf"]])
        self.bd = per_loop([kd / (tf + 1.0) for kd, tf in zip(gains["kd"], gains["tf"], strict=True)])
        self.low, self.high = per_loop(gains["u_min"]), per_loop(gains["u_max"])
        self._bounded = bool(np.isfinite(gains["u_min"]).any() or np.isfinite(gains["u_max"]).any())
        self.outputs = [o for o, _ in pairs]
        self.inputs = [i for _, i in pairs]
        # Output k with input k on every channel: the histories are read and u returned as they are.
        self._direct = self.outputs == self.inputs == list(range(nu)) and loops == ny
        self._batch, self._nu, self._single = batch, nu, (ny, nu) == (1, 1)
        self.integral = np.zeros((batch, loops))
        self.derivative = np.zeros((batch, loops))
        self._log = np.full((steps + 1, batch, loops), np.nan)
        #: ``I(t)`` by step: ``(steps + 1, B)`` for a single-channel plant, else ``(steps + 1, B, loops)``.
        self.integral_log = self._log[..., 0] if self._single else self._log

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None) -> np.ndarray:
        squeezed = y_hat.ndim == 2  # single-channel histories without their channel axis (a direct call)
        if squeezed:
            y_hat, y_star = y_hat[..., None], np.asarray(y_star)[..., None]
        y, y_prev, r = y_hat[t], y_hat[t - 1], y_star[t + 1]
        if not self._direct:
            y, y_prev, r = y[:, self.outputs], y_prev[:, self.outputs], r[self.outputs]
        self.derivative = self.ad * self.derivative - self.bd * (y - y_prev)
        v = self.kp * (self.b * r - y) + self.integral + self.derivative
        u_loops = np.clip(v, self.low, self.high) if self._bounded else v  # unbounded: clip is the identity
        self._log[t] = self.integral
        self.integral = self.integral + self.ki * (r - y) + self.kt * (u_loops - v)
        if self._direct:
            u_t = u_loops
        else:
            u_t = np.zeros((u_loops.shape[0], self._nu))  # an input no loop drives stays at 0
            u_t[:, self.inputs] = u_loops
        return u_t[:, 0] if squeezed else u_t

    def signals(self) -> dict[str, np.ndarray]:
        return {"pid_integral": self.integral_log}
