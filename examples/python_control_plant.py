"""Your own python-control plant: IMFAPC and MFAC on a second-order LTI system under DoS.
======================================================================================

    python examples/python_control_plant.py

Any discrete-time SISO python-control system (``control.tf``, ``control.ss`` with a
timebase, or a ``NonlinearIOSystem``) becomes a plant through ``ControlSystemPlant``;
LTI systems run vectorized over the batch of realizations.
"""

import control

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import ControlSystemPlant, SquareWave

# A second-order plant, sample time 1: poles 0.6 and 0.5, DC gain 1.5.
system = control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1)
scenario = toolbox.Scenario(
    plant=ControlSystemPlant(system),
    reference=SquareWave(amplitude=1.0, half_period=100),
    network=Network(attack=BernoulliDoS(0.7), quantizer=UniformQuantizer(step=0.05)),
    steps=400,
)

# The paper's lambda = 18 was tuned for its plant; this one wants its own (see tuning_mfac.py).
for controller in (IMFAPC.paper(mu=0.1, lam=5.0, phi0=0.2), MFAC.paper(mu=0.1, lam=5.0, phi0=0.2)):
    res = toolbox.simulate(scenario, controller, seeds=range(20))
    m = res.metrics()[["mae", "rmse", "bits"]].mean()
    print(f"{controller.label:8s} MAE {m['mae']:.4f}  RMSE {m['rmse']:.4f}  bits/sample {m['bits']:.1f}")
