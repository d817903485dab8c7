"""The MISO and MIMO plants of the MFAC book's chapter-5 examples and of the chap8 programs.

Hou Zhongsheng and Jin Shangtai, *Model Free Adaptive Control: Theory and Applications*
(Science Press / CRC 2013), chapter 5, illustrate the compact, partial and full forms
on one-output two-input (MISO) and two-input two-output (MIMO) plants; the chapter-8
programs of *System identification and adaptive control: MATLAB simulation* (3rd ed.)
reuse one of them and add another. Each plant here is one of those, with the
equations in the published code's order of operations, so that driven with a
published run's inputs it reproduces the run's outputs (the *MIMO example code* page
lists each program's plant, initial values and the places its controller departs from
the textbook formulas).

The published programs do not start at rest: the steps before the loop hold given
outputs and inputs that the plant's first steps read. The history plants take them as
``y0`` (the output up to the first step, what the loop's history holds) and
``y_before`` / ``u_before`` (the outputs and inputs of the last steps *before* the
first step, oldest first), read where the equation reaches back past the first step;
the state-space plant of Example 5.2 takes its initial state ``x0``. All run a whole
batch of realizations at once, with channel-last histories (``channel_axis``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from ..channels import channel_values
from ..errors import ParameterError
from ..registry import register
from ..validation import check_int, check_real, check_vector, set_field
from .base import Plant, PlantRun

__all__ = ["BookExample51Plant", "BookExample52Plant", "BookExample53Plant", "BookExample54Plant",
           "Chap8MIMOPlant"]


def _before(name: str, value, count: int, lags: int) -> tuple[tuple[float, ...], ...]:
    """``value`` as at most ``lags`` rows of ``count`` floats (a number per row with one channel)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.size == 0:
        return ()
    if arr is not None and count == 1 and arr.ndim == 1:
        arr = arr[:, None]
    shape = f"shape (n, {count}) with n <= {lags}" + (f" (or ({lags},) of numbers)" if count == 1 else "")
    if arr is None or arr.ndim != 2 or arr.shape[1] != count or not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, f"finite values of the steps before the first, oldest first, {shape}")
    if arr.shape[0] > lags:
        raise ParameterError(name, value, f"at most {lags} step(s): the plant reads {lags} step(s) back, {shape}")
    return tuple(tuple(float(v) for v in row) for row in arr)


def _matlab_round(x: float) -> float:
    """MATLAB's ``round``: half away from zero (numpy's rounds half to even)."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


@dataclasses.dataclass(frozen=True)
class _BookHistoryPlant(Plant):
    """A history plant that may read given outputs and inputs from before its first step.

    Parameters
    ----------
    y0 : float or sequence of float
        The output up to and at the first step (one number, or one per output).
    y_before, u_before : sequence
        The outputs and inputs of the last steps before the first step, oldest first
        (rows of ``ny`` / ``nu`` values; a number per step with one channel). The
        equation reads them where it reaches back past the first step; where it reaches
        further back it reads the loop's history (``y0``, and inputs 0).
    """

    y0: float | tuple[float, ...] = 0.0
    y_before: tuple = ()
    u_before: tuple = ()

    #: Channel counts and how many steps back the equation reads ``y`` and ``u``.
    _ny: ClassVar[int] = 1
    _nu: ClassVar[int] = 1
    _y_lags: ClassVar[int] = 0
    _u_lags: ClassVar[int] = 0

    def __post_init__(self):
        set_field(self, "y0", tuple(float(v) for v in channel_values("y0", self.y0, self._ny, what="output")))
        if not np.all(np.isfinite(self.y0)):
            raise ParameterError("y0", self.y0, f"finite real numbers, one or {self._ny} (one per output)")
        set_field(self, "y_before", _before("y_before", self.y_before, self._ny, self._y_lags))
        set_field(self, "u_before", _before("u_before", self.u_before, self._nu, self._u_lags))

    @property
    def ny(self) -> int:
        return self._ny

    @property
    def nu(self) -> int:
        return self._nu

    def start(self, batch: int) -> PlantRun:
        return _HistoryRun(self)

    def equation(self, t: int, y, u) -> tuple:
        """``y(t+1)``, one array per output, from ``y(lag)`` and ``u(lag)`` (the values at ``t - lag``)."""
        raise NotImplementedError


class _HistoryRun(PlantRun):
    """One batch of a :class:`_BookHistoryPlant`: the loop's histories, and the given past
    before the first step (the time of the first :meth:`step` call)."""

    channel_axis = True

    def __init__(self, plant: _BookHistoryPlant):
        self.plant = plant
        self.first: int | None = None
        self._y_before = [np.array(row) for row in plant.y_before]
        self._u_before = [np.array(row) for row in plant.u_before]

    def initial_output(self, t: int) -> np.ndarray:
        return np.array(self.plant.y0)

    def step(self, t: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        if self.first is None:
            self.first = t
        first = self.first

        def past(history, before):
            def at(lag):
                back = first - (t - lag)  # steps before the first step (<= 0: in the loop's history)
                if 0 < back <= len(before):
                    return before[len(before) - back]
                return history[max(t - lag, 0)]
            return at

        outputs = self.plant.equation(t, past(y, self._y_before), past(u, self._u_before))
        out = np.empty((y.shape[1], len(outputs)))
        for i, value in enumerate(outputs):
            out[:, i] = value
        return out


@register
@dataclasses.dataclass(frozen=True)
class BookExample51Plant(_BookHistoryPlant):
    """Hou and Jin, Example 5.1 (CFDL-MFAC, one output, two inputs), a static rational plant.

    ``y(k+1) = (5 y(k) + 2 u1(k) - 3 u2(k)^2 + 2 u1(k)^2) / (5 + u1(k) + 5 u2(k))``.

    The published run starts its loop at k = 2 from ``y(2) = 0.5`` (``y0=0.5``); its
    ``y(1) = 1`` and ``u(1) = [1, 1]`` enter only the controller.

    Parameters
    ----------
    y0 : float
        The output up to the first step (the example's is 0.5).
    """

    _ny, _nu = 1, 2

    def equation(self, t, y, u) -> tuple:
        y0, u0 = y(0), u(0)
        u1, u2 = u0[..., 0], u0[..., 1]
        return ((5.0 * y0[..., 0] + 2.0 * u1 - 3.0 * (u2 * u2) + 2.0 * (u1 * u1)) / (5.0 + u1 + 5.0 * u2),)


@register
@dataclasses.dataclass(frozen=True)
class BookExample53Plant(_BookHistoryPlant):
    """Hou and Jin, Examples 5.3 (PFDL-MFAC) and 5.5 (FFDL-MFAC): one output, two inputs,
    time-varying coefficients.

    ``y(k+1) = y(k) u1(k)^2 + a(k) u2(k) - b(k) u1(k-1) y(k-1)^2 + u2(k-1)^2`` with
    ``a(k) = round(k / a_step)`` (half away from zero, as MATLAB's) and
    ``b(k) = sin(k / b_scale)``.

    The published runs start their loops at k = 2 from ``y(1) = 0.1``, ``y(2) = 1``,
    ``u(1) = [0.1, 0.2]``: ``BookExample53Plant(y0=1, y_before=(0.1,), u_before=((0.1, 0.2),))``.

    Parameters
    ----------
    a_step : int
        ``a(k) = round(k / a_step)``, >= 1 (the example's is 50).
    b_scale : float
        ``b(k) = sin(k / b_scale)``, > 0 (the example's is 100).
    y0, y_before, u_before
        As for every history plant of this module; the equation reads one step back.
    """

    a_step: int = 50
    b_scale: float = 100.0

    _ny, _nu, _y_lags, _u_lags = 1, 2, 1, 1

    def __post_init__(self):
        super().__post_init__()
        set_field(self, "a_step", check_int("a_step", self.a_step, low=1))
        set_field(self, "b_scale", check_real("b_scale", self.b_scale, low=0.0, low_open=True))

    def coefficients(self, t: int) -> tuple[float, float]:
        """``a(t)``, ``b(t)``."""
        return _matlab_round(t / self.a_step), math.sin(t / self.b_scale)

    def equation(self, t, y, u) -> tuple:
        a, b = self.coefficients(t)
        y0, y1, u0, u1 = y(0)[..., 0], y(1)[..., 0], u(0), u(1)
        return (y0 * (u0[..., 0] * u0[..., 0]) + a * u0[..., 1] - b * u1[..., 0] * (y1 * y1)
                + u1[..., 1] * u1[..., 1],)


@register
@dataclasses.dataclass(frozen=True)
class BookExample54Plant(_BookHistoryPlant):
    """Hou and Jin, Examples 5.4 (PFDL-MFAC) and 5.6 (FFDL-MFAC): two inputs, two outputs,
    coupled through the outputs and the inputs.

    ``y1(k+1) = 2.5 y1(k) y1(k-1) / (1 + y1(k)^2 + y2(k-1)^2 + y1(k-2)^2)
    + 0.7 sin(s) cos(s) + 0.09 u1(k) u2(k-1) + 1.2 u1(k) + 1.6 u1(k-2) + 0.5 u2(k)``,
    ``s = 0.5 (y1(k) + y1(k-1))``;

    ``y2(k+1) = 5 y2(k) y2(k-1) / (1 + y2(k)^2 + y1(k-1)^2 + y2(k-2)^2)
    + u2(k) + 1.1 u2(k-1) + 1.4 u2(k-2) + 0.5 u1(k)``.

    The published runs start their loops at k = 3 from ``y(1..3) = [0, 1, 0]`` on both
    outputs and ``u(1) = u(2) = 0``: ``BookExample54Plant(y0=0, y_before=((0, 0), (1, 1)))``.

    Parameters
    ----------
    y0, y_before, u_before
        As for every history plant of this module; the equation reads two steps back.
    """

    _ny, _nu, _y_lags, _u_lags = 2, 2, 2, 2

    def equation(self, t, y, u) -> tuple:
        y0, y1, y2 = y(0), y(1), y(2)
        u0, u1, u2 = u(0), u(1), u(2)
        s = 0.5 * (y0[..., 0] + y1[..., 0])
        first = (2.5 * y0[..., 0] * y1[..., 0]
                 / (1.0 + y0[..., 0] * y0[..., 0] + y1[..., 1] * y1[..., 1] + y2[..., 0] * y2[..., 0])
                 + 0.7 * np.sin(s) * np.cos(s) + 0.09 * u0[..., 0] * u1[..., 1] + 1.2 * u0[..., 0]
                 + 1.6 * u2[..., 0] + 0.5 * u0[..., 1])
        second = (5.0 * y0[..., 1] * y1[..., 1]
                  / (1.0 + y0[..., 1] * y0[..., 1] + y1[..., 0] * y1[..., 0] + y2[..., 1] * y2[..., 1])
                  + u0[..., 1] + 1.1 * u1[..., 1] + 1.4 * u2[..., 1] + 0.5 * u0[..., 0])
        return first, second


@register
@dataclasses.dataclass(frozen=True)
class Chap8MIMOPlant(_BookHistoryPlant):
    """The two-input two-output plant of the chap8 PFDL and FFDL programs (``chap8_05``,
    ``chap8_06``), second order, coupled through the inputs.

    ``y1(t+1) = -0.8 sin(y1(t)) - 0.16 y1(t-1) + u1(t) + 1.7 u1(t-1) - 0.5 u2(t-1)
    + u2(t-1) / (1 + u2(t-1)^2)``;

    ``y2(t+1) = -0.8 y2(t) - 0.16 y2(t-1) + u2(t) + 2 u2(t-1) + 0.3 u1(t-1)
    + u1(t-1) / (1 + u1(t-1)^2)``.

    The programs start at rest (the defaults); their step k, which computes ``y(k)``, is
    the toolbox's time ``t = k + 1``.

    Parameters
    ----------
    y0, y_before, u_before
        As for every history plant of this module; the equation reads one step back.
    """

    _ny, _nu, _y_lags, _u_lags = 2, 2, 1, 1

    def equation(self, t, y, u) -> tuple:
        y0, y1, u0, u1 = y(0), y(1), u(0), u(1)
        first = (-0.8 * np.sin(y0[..., 0]) - 0.16 * y1[..., 0] + u0[..., 0] + 1.7 * u1[..., 0] - 0.5 * u1[..., 1]
                 + u1[..., 1] / (1.0 + u1[..., 1] * u1[..., 1]))
        second = (-0.8 * y0[..., 1] - 0.16 * y1[..., 1] + u0[..., 1] + 2.0 * u1[..., 1] + 0.3 * u1[..., 0]
                  + u1[..., 0] / (1.0 + u1[..., 0] * u1[..., 0]))
        return first, second


@register
@dataclasses.dataclass(frozen=True)
class BookExample52Plant(Plant):
    """Hou and Jin, Example 5.2 (CFDL-MFAC, two inputs, two outputs), and the chap8 CFDL
    program ``chap8_04``: four states, time-varying input gains, ``y = [x1, x3]``.

    ``x1(k+1) = x1(k)^2 / (1 + x1(k)^2) + 0.3 x2(k)``,
    ``x2(k+1) = x1(k)^2 / (1 + x2(k)^2 + x3(k)^2 + x4(k)^2) + a(k) u1(k)``,
    ``x3(k+1) = x3(k)^2 / (1 + x3(k)^2) + 0.2 x4(k)``,
    ``x4(k+1) = x3(k)^2 / (1 + x1(k)^2 + x2(k)^2 + x4(k)^2) + b(k) u2(k)``, with
    ``a(k) = 1 + amplitude sin(2 pi k / period)``, ``b(k) = 1 + amplitude cos(2 pi k / period)``.

    Example 5.2 starts its loop at k = 2 from ``x(2) = [0.5, 0, 0.5, 0]``
    (``x0=(0.5, 0, 0.5, 0)``); ``chap8_04`` starts from the zero state, and its step k,
    which computes ``x(k)`` with ``a(k)``, is the toolbox's time ``t = k + 1`` (the same
    ``a(t)`` at the step from ``u(t)`` to ``x(t+1)``).

    Parameters
    ----------
    x0 : sequence of 4 float
        The state at the first step (the output up to it is ``[x0[0], x0[2]]``).
    period : float
        The period ``N`` of the input gains, > 0 (the examples' is 1500).
    amplitude : float
        Their amplitude (the examples' is 0.1).
    """

    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    period: float = 1500.0
    amplitude: float = 0.1

    def __post_init__(self):
        set_field(self, "x0", check_vector("x0", self.x0, length=4))
        set_field(self, "period", check_real("period", self.period, low=0.0, low_open=True))
        set_field(self, "amplitude", check_real("amplitude", self.amplitude))

    @property
    def ny(self) -> int:
        return 2

    @property
    def nu(self) -> int:
        return 2

    def coefficients(self, t: int) -> tuple[float, float]:
        """``a(t)``, ``b(t)``, as the programs compute them."""
        phase = 2.0 * math.pi * t / self.period
        return 1.0 + self.amplitude * math.sin(phase), 1.0 + self.amplitude * math.cos(phase)

    def start(self, batch: int) -> PlantRun:
        return _StateRun(self, batch)


class _StateRun(PlantRun):
    """One batch of :class:`BookExample52Plant`: the state ``x``, shape ``(B, 4)``."""

    channel_axis = True

    def __init__(self, plant: BookExample52Plant, batch: int):
        self.plant = plant
        self.x = np.tile(np.array(plant.x0), (batch, 1))

    def initial_output(self, t: int) -> np.ndarray:
        return np.array([self.plant.x0[0], self.plant.x0[2]])

    def step(self, t: int, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        a, b = self.plant.coefficients(t)
        x1, x2, x3, x4 = self.x.T
        s1, s2, s3, s4 = x1 * x1, x2 * x2, x3 * x3, x4 * x4
        new = np.empty_like(self.x)
        new[:, 0] = s1 / (1.0 + s1) + 0.3 * x2
        new[:, 1] = s1 / (1.0 + s2 + s3 + s4) + a * u[t, :, 0]
        new[:, 2] = s3 / (1.0 + s3) + 0.2 * x4
        new[:, 3] = s3 / (1.0 + s1 + s2 + s4) + b * u[t, :, 1]
        self.x = new
        return new[:, [0, 2]]
