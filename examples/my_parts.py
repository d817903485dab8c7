"""A user's own parts: a plant, a control law and an attack model, registered for study files.
===========================================================================================

Import it before a study file names them::

    python -m toolbox run examples/my_study.toml --import examples/my_parts.py

or ``import my_parts`` in Python. Each part is a frozen dataclass derived from the
toolbox's base class of its role; ``@toolbox.register`` files it under its class name
in that role's slot, which is the ``kind`` a study file uses. Its ``fingerprint`` is a
version of what the part computes: change it whenever you change the part's code, so
that the results store never hands back results of the old code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import toolbox
from toolbox.controllers import Law, LawRun
from toolbox.errors import ParameterError
from toolbox.network import AttackModel
from toolbox.plants import HistoryPlant


@toolbox.register(fingerprint="tank-1")
@dataclasses.dataclass(frozen=True)
class TankPlant(HistoryPlant):
    """A leaky tank: ``y(t+1) = y(t) - leak * sqrt(max(y(t), 0)) + gain * u(t)``.

    Parameters
    ----------
    leak : float
        Outflow coefficient, >= 0.
    gain : float
        Inflow per unit input, > 0.
    """

    leak: float = 0.2
    gain: float = 0.5

    def __post_init__(self):
        if not self.leak >= 0:
            raise ParameterError("leak", self.leak, ">= 0")
        if not self.gain > 0:
            raise ParameterError("gain", self.gain, "> 0")

    def step(self, t, y, u):
        # y and u are time-major histories (index = time, one column per realization).
        # A history plant holds no state: it is its own run (start(batch) returns it).
        return y[t] - self.leak * np.sqrt(np.maximum(y[t], 0.0)) + self.gain * u[t]


@toolbox.register(fingerprint="pi-1")
@dataclasses.dataclass(frozen=True, kw_only=True)
class DiscretePI(Law):
    """A discrete PI law in velocity form: ``u(t) = u(t-1) + kp (e(t) - e(t-1)) + ki e(t)``.

    ``e(t) = y*(t) - y_hat(t)``: the error of what the receiver delivered.

    Parameters
    ----------
    kp : float
        Proportional gain.
    ki : float
        Integral gain, >= 0.
    """

    kp: float = 0.5
    ki: float = 0.2

    def __post_init__(self):
        super().__post_init__()
        if not math.isfinite(self.kp):
            raise ParameterError("kp", self.kp, "a finite number")
        if not (math.isfinite(self.ki) and self.ki >= 0):
            raise ParameterError("ki", self.ki, "a finite number >= 0")

    def start(self, batch, steps):
        return _PIRun(self, batch)


class _PIRun(LawRun):
    def __init__(self, law: DiscretePI, batch: int):
        self.law = law
        self.previous_error = np.zeros(batch)

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        error = y_star[t] - y_hat[t]
        u_t = u[t - 1] + self.law.kp * (error - self.previous_error) + self.law.ki * error
        self.previous_error = error
        return u_t


@toolbox.register(fingerprint="burst-1")
@dataclasses.dataclass(frozen=True)
class BurstDoS(AttackModel):
    """Bursts of attack: every ``every`` steps, with probability ``chance``, the next
    ``length`` packets are dropped.

    Parameters
    ----------
    every : int
        Steps between possible bursts, >= 1.
    length : int
        Packets lost per burst, >= 0.
    chance : float
        Probability that a burst starts, in [0, 1].
    """

    every: int = 50
    length: int = 10
    chance: float = 0.5

    def __post_init__(self):
        if not (isinstance(self.every, int) and self.every >= 1):
            raise ParameterError("every", self.every, "an integer >= 1")
        if not (isinstance(self.length, int) and self.length >= 0):
            raise ParameterError("length", self.length, "an integer >= 0")
        if not 0.0 <= self.chance <= 1.0:
            raise ParameterError("chance", self.chance, "in [0, 1]")

    def sample(self, rngs, steps):
        # One generator per realization (its attack stream): same seed, same bursts.
        h = np.ones((len(rngs), steps + 1), dtype=bool)
        starts = np.arange(0, steps + 1, self.every)
        for row, rng in zip(h, rngs):
            for start in starts[rng.random(starts.size) < self.chance]:
                row[start:start + self.length] = False
        return h
