"""The ODE plant's integration against a hand-written vectorized RK4 in NumPy.

For the quadruple tank (4 states, 4 RK4 substeps per sample), do-mpc's CSTR (4 states,
10 substeps) and a one-tank plant (1 state, 10 substeps), at B = 1 and B = 100
realizations: ``steps`` samples through ``ODERun.step`` (the plant as the simulation
loop calls it) against the same ODE function integrated by a hand-written loop of the
same RK4 (the same substeps, the same expressions: it computes the same bits, which
the script checks), both returning the measured outputs of every sample. Each
repeat times the two side by side (CPU time, ``time.process_time``); the script
prints the medians, in microseconds per sample, and their ratio (the plant over the
hand-written loop).

Usage, from the repository root: ``python comparisons/benchmarks/bench_ode.py [--steps N]
[--repeats R]``. A script's folder, not the working directory, starts ``sys.path``: it
times the installed ``toolbox`` (an uninstalled checkout: ``PYTHONPATH=.``); the first
line printed says which.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import toolbox
from toolbox.plants import CSTR, ODEPlant, QuadrupleTank

TANK = {"k": 3.3, "a": 0.07, "A": 28.0, "g": 981.0}


def tank(x, u, p, xp):
    """One tank: ``A dh/dt = k u - a sqrt(2 g h)``."""
    return [(p["k"] * u - p["a"] * xp.sqrt(2.0 * p["g"] * xp.fmax(x[0], 0.0))) / p["A"]]


def level(x, p, xp):
    return x[0]


def _plants():
    """``(name, plant, input history maker)``: inputs near each plant's operating point."""
    def tank_inputs(rng, steps, batch):
        return 3.0 + 0.5 * rng.standard_normal((steps + 2, batch))

    def quad_inputs(rng, steps, batch):
        return 3.0 + 0.3 * rng.standard_normal((steps + 2, batch, 2))

    def cstr_inputs(rng, steps, batch):
        base = np.array([18.8, -4500.0])
        return base * (1.0 + 0.1 * rng.standard_normal((steps + 2, batch, 2)))

    return [
        ("one tank (nx=1, 10 substeps)", ODEPlant(rhs=tank, output=level, x0=[12.0], dt=1.0, params=TANK),
         tank_inputs),
        ("quadruple tank (nx=4, 4 substeps)", QuadrupleTank(), quad_inputs),
        ("CSTR (nx=4, 10 substeps)", CSTR(), cstr_inputs),
    ]


def through_plant(plant, u, steps):
    """The plant's run, as the loop calls it: ``y(t + 1)`` for ``t = 1 ... steps``."""
    run = plant.start(u.shape[1])
    out = np.empty((steps, *u.shape[1:2], *((plant.ny,) if plant.ny > 1 else ())))
    for t in range(1, steps + 1):
        out[t - 1] = run.step(t, None, u)
    return out


def by_hand(plant, u, steps):
    """The same ODE function under a hand-written RK4 loop (the user's own integrator)."""
    rhs, output, p, n = plant.rhs, plant.output, plant.params, plant.substeps
    h = plant.dt / n
    batch = u.shape[1]
    x = np.tile(np.asarray(plant.x0).reshape(-1, 1), (1, batch))
    out = np.empty((steps, batch, *((plant.ny,) if plant.ny > 1 else ())))
    with np.errstate(all="ignore"):
        for t in range(1, steps + 1):
            u_t = u[t] if plant.nu == 1 else list(u[t].T)

            def f(x, u_t=u_t):
                return np.array(rhs(list(x), u_t, p, np))

            for _ in range(n):
                k1 = f(x)
                k2 = f(x + (0.5 * h) * k1)
                k3 = f(x + (0.5 * h) * k2)
                k4 = f(x + h * k3)
                x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            y = np.array(output(list(x), p, np))
            out[t - 1] = y if plant.ny == 1 else y.T
    return out


def _cpu(fn, *args):
    start = time.process_time()
    result = fn(*args)
    return time.process_time() - start, result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="samples per run (default 200)")
    ap.add_argument("--repeats", type=int, default=9, help="repeats of each side-by-side pair (default 9)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"toolbox from {toolbox.__file__}")
    print(f"{args.steps} samples, median of {args.repeats} repeats, CPU time (time.process_time)")
    print(f"{'plant':36s} {'B':>4s} {'plant us/sample':>16s} {'by hand us/sample':>18s} {'ratio':>6s}")
    for name, plant, inputs in _plants():
        for batch in (1, 100):
            u = inputs(rng, args.steps, batch)
            plant_times, hand_times = [], []
            for k in range(args.repeats):  # which one goes first alternates
                if k % 2:
                    th, yh = _cpu(by_hand, plant, u, args.steps)
                    tp, yp = _cpu(through_plant, plant, u, args.steps)
                else:
                    tp, yp = _cpu(through_plant, plant, u, args.steps)
                    th, yh = _cpu(by_hand, plant, u, args.steps)
                plant_times.append(tp)
                hand_times.append(th)
            if not np.array_equal(yp, yh):
                raise SystemExit(f"{name}, B = {batch}: the plant and the hand-written RK4 differ")
            mp, mh = statistics.median(plant_times), statistics.median(hand_times)
            scale = 1e6 / args.steps
            print(f"{name:36s} {batch:4d} {mp * scale:16.1f} {mh * scale:18.1f} {mp / mh:6.2f}")


if __name__ == "__main__":
    main()
