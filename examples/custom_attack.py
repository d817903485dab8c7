"""Your own attack model: bursts of lost packets, compared with i.i.d. losses of the same rate.
============================================================================================

    python examples/custom_attack.py

An attack model is a frozen dataclass derived from ``toolbox.network.AttackModel``
whose ``sample(rngs, steps)`` returns the arrival mask ``h[b, t]`` (True: the packet
arrives), drawing only from the generator it is given for each realization, so the
same seed gives the same attack whatever else changes.
"""

import dataclasses

from my_parts import BurstDoS  # examples/my_parts.py, beside this script (on sys.path when it runs)

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.network import BernoulliDoS

base = toolbox.scenarios.paper()
bursts = BurstDoS(every=50, length=10, chance=0.5)
res = toolbox.simulate(dataclasses.replace(base, network=dataclasses.replace(base.network, attack=bursts)),
                       IMFAPC.paper(), seeds=range(20))
rate = float(res.h.mean())  # the fraction of packets that arrived
iid = dataclasses.replace(base, network=dataclasses.replace(base.network, attack=BernoulliDoS(rate)))
res_iid = toolbox.simulate(iid, IMFAPC.paper(), seeds=range(20))
print(f"arrival rate {rate:.3f}")
print(f"bursts: IMFAPC MAE {res.metrics()['mae'].mean():.3f}")
print(f"i.i.d.: IMFAPC MAE {res_iid.metrics()['mae'].mean():.3f}")
