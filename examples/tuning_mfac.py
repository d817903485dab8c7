"""Tuning the MFAC family on a new plant: what lambda, rho and phi0 do, measured.
==============================================================================

    python examples/tuning_mfac.py [--seeds K]

The plant is the second-order LTI system of python_control_plant.py (poles 0.6 and
0.5, first Markov parameter 0.2, DC gain 1.5) behind a DoS attack (70 % of packets
arrive) and a quantizer of step 0.05. Each row changes one parameter from a base
(mu = 0.1 so that Theorem 2's mu > eta^2/16 holds; lambda = 5; rho = 1; phi0 = 0.2)
and prints the mean MAE, the input's total variation and the diverged runs.
"""

import argparse

import control

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.network import BernoulliDoS, Network, UniformQuantizer
from toolbox.plants import ControlSystemPlant, SquareWave

BASE = dict(mu=0.1, lam=5.0, rho=1.0, phi0=0.2)
CHANGES = [
    {},
    {"lam": 0.5}, {"lam": 1.0}, {"lam": 20.0}, {"lam": 80.0},
    {"rho": 0.5}, {"rho": 0.2},
    {"phi0": 1.0}, {"phi0": 5.0}, {"phi0": -0.2},
]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=20)
    seeds = range(p.parse_args(argv).seeds)
    scenario = toolbox.Scenario(
        plant=ControlSystemPlant(control.tf([0.2, 0.1], [1.0, -1.1, 0.3], dt=1)),
        reference=SquareWave(amplitude=1.0, half_period=100),
        network=Network(attack=BernoulliDoS(0.7), quantizer=UniformQuantizer(step=0.05)),
        steps=400,
    )
    print(f"{'change':14s} {'MFAC MAE':>9s} {'tv_u':>7s} {'div':>4s}   {'IMFAPC MAE':>10s} {'tv_u':>7s} {'div':>4s}")
    for change in CHANGES:
        cells = []
        for preset in (MFAC, IMFAPC):
            m = toolbox.simulate(scenario, preset.paper(**(BASE | change)), seeds=seeds).metrics()
            ok = ~m["diverged"]
            cells.append(f"{m['mae'][ok].mean():9.3f} {m['tv_u'][ok].mean():7.1f} {int((~ok).sum()):4d}")
        name = ", ".join(f"{k}={v:g}" for k, v in change.items()) or "base"
        print(f"{name:14s} {cells[0]}   {cells[1]:>22s}")
    print("(means over the runs that did not diverge; 'div': diverged runs of", len(seeds), ")")
    return 0


if __name__ == "__main__":
    main()  # not SystemExit(main()): the docs' gallery runs this file in the Sphinx process
