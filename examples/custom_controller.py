"""Your own controller against the public base class: a discrete PI law beside IMFAPC.
===================================================================================

    python examples/custom_controller.py

A control law is a frozen dataclass derived from ``toolbox.controllers.Law`` (its
parameters) whose ``start`` returns a ``LawRun`` (its state over one batch); its
``step`` gets the received outputs ``y_hat`` and the applied inputs ``u`` as
time-major arrays and returns ``u(t)`` for every realization at once. Wrapped in a
``Controller`` with a receiver and a label, it meets the same plant, attack and
quantizer as every other controller.

``HoldingPI`` shows a law that reads the arrival flags ``arrived`` (``h(k)`` for
``k <= t``), the last argument every run's ``step`` is handed.
"""

import dataclasses

import numpy as np
from my_parts import DiscretePI, _PIRun  # beside this script; the law is registered for study files too

import toolbox
from toolbox.controllers import IMFAPC, Controller
from toolbox.network import Receiver


@dataclasses.dataclass(frozen=True, kw_only=True)
class HoldingPI(DiscretePI):
    """The PI law, holding its input while no new packet arrives.

    Parameters
    ----------
    kp, ki : float
        As :class:`DiscretePI`.
    """

    def start(self, batch, steps):
        return _HoldingPIRun(self, batch)


class _HoldingPIRun(_PIRun):
    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        u_t = super().step(t, y_hat, dy_hat, u, y_star, arrived)
        return np.where(arrived[t], u_t, u[t - 1])  # no new input without new data


scenario = toolbox.scenarios.paper()
controllers = [
    IMFAPC.paper(),
    # The PI law behind IMFAPC's own receiver (hold-last + encoder/decoder): a fair pairing.
    Controller(law=DiscretePI(kp=0.05, ki=0.1), receiver=Receiver("hold", "encoder"), label="PI"),
    Controller(law=HoldingPI(kp=0.05, ki=0.1), receiver=Receiver("hold", "encoder"), label="PI, holding"),
]
for controller in controllers:
    res = toolbox.simulate(scenario, controller, seeds=range(20))
    m = res.metrics()
    print(f"{controller.label:11s} MAE {m['mae'].mean():.3f}  diverged {int(m['diverged'].sum())}/20")
