"""A plant of two independent channels and an elementwise law, for the channel tests.

:class:`TwoFirstOrder` is two :class:`FirstOrder` plants side by side, and
:class:`Integral` a law that acts channel by channel, so a run of the pair is two
single-channel runs in one (:func:`mimo_scenario`, :func:`siso_scenario`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import toolbox
from toolbox.controllers import Law, LawRun
from toolbox.errors import ParameterError
from toolbox.network import BernoulliDoS, Network, ScheduleDoS, UniformQuantizer
from toolbox.plants import ChannelReference, HistoryPlant, NoDisturbance, Sinusoid, SquareWave

STEPS = 240
GAINS = (0.7, 1.6)
POLES = (0.5, -0.3)


@dataclasses.dataclass(frozen=True)
class FirstOrder(HistoryPlant):
    """``y(t+1) = a y(t) + b u(t) + 0.1 sin(y(t))``: one channel, written for any channel count."""

    a: float = 0.5
    b: float = 1.0

    channel_axis = True

    def step(self, t, y, u):
        return self.a * y[t] + self.b * u[t] + 0.1 * np.sin(y[t])


@dataclasses.dataclass(frozen=True)
class TwoFirstOrder(HistoryPlant):
    """Two :class:`FirstOrder` channels side by side (output c driven by input c only)."""

    channel_axis = True

    @property
    def ny(self):
        return 2

    @property
    def nu(self):
        return 2

    def step(self, t, y, u):
        return np.asarray(POLES) * y[t] + np.asarray(GAINS) * u[t] + 0.1 * np.sin(y[t])


@dataclasses.dataclass(frozen=True, kw_only=True)
class Integral(Law):
    """``u(t) = u(t-1) + k (y*(t+1) - y_hat(t))`` channel by channel: a law for any channel count."""

    k: float = 0.3

    def check_channels(self, ny, nu):
        if ny != nu:
            raise ParameterError("plant channels", (ny, nu), "a square plant")

    def start(self, batch, steps, ny=1, nu=1):
        return IntegralRun(self.k)


class IntegralRun(LawRun):
    channel_axis = True

    def __init__(self, k):
        self.k = k

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return u[t - 1] + self.k * (y_star[t + 1] - y_hat[t])


REFERENCES = (SquareWave(2.0, 60.0), Sinusoid(1.0, 80.0))


def mimo_scenario(packets="independent", quantizer=None, disturbance=None):
    """The pair through a quantizer step per channel (default 0.25, 0.5) and DoS at 0.6."""
    quantizer = UniformQuantizer(step=(0.25, 0.5)) if quantizer is None else quantizer
    disturbance = NoDisturbance() if disturbance is None else disturbance
    return toolbox.Scenario(plant=TwoFirstOrder(), reference=ChannelReference(REFERENCES), disturbance=disturbance,
                            network=Network(BernoulliDoS(0.6), quantizer, packets=packets), steps=STEPS)


def siso_scenario(c, mask, step, disturbance=None):
    """Channel ``c`` of the pair alone, its packets arriving as ``mask`` says."""
    disturbance = NoDisturbance() if disturbance is None else disturbance
    return toolbox.Scenario(plant=FirstOrder(POLES[c], GAINS[c]), reference=REFERENCES[c], disturbance=disturbance,
                            network=Network(ScheduleDoS(mask), UniformQuantizer(step=step)), steps=STEPS)


@dataclasses.dataclass(frozen=True)
class CoupledPair(HistoryPlant):
    """A coupled, diagonally dominant 2 × 2 plant:

    ``y1(t+1) = 0.6 y1 + 0.1 f(y2) + u1 + 0.3 u2 + lag u1(t-1)``,
    ``y2(t+1) = 0.5 y2 + cross y1 + 0.2 u1 + 0.8 u2``,

    with ``f`` the named NumPy function (``None``: the linear plant); a term whose
    coefficient is 0 is left out, not added as zero.
    """

    nonlinearity: str | None = "tanh"
    lag: float = 0.0
    cross: float = 0.0

    @property
    def ny(self):
        return 2

    @property
    def nu(self):
        return 2

    def step(self, t, y, u):
        y1, y2, u1, u2 = y[t, :, 0], y[t, :, 1], u[t, :, 0], u[t, :, 1]
        first = 0.6 * y1
        if self.nonlinearity is not None:
            first = first + 0.1 * getattr(np, self.nonlinearity)(y2)
        first = first + u1 + 0.3 * u2
        if self.lag:
            first = first + self.lag * u[t - 1, :, 0]
        second = 0.5 * y2
        if self.cross:
            second = second + self.cross * y1
        return np.stack([first, second + 0.2 * u1 + 0.8 * u2], axis=1)


#: The pair with ``sin``, an input lag on channel 0 and a cross term into output 2.
COUPLED_LAGGED = CoupledPair(nonlinearity="sin", lag=0.2, cross=-0.1)
