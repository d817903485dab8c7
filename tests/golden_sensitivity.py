"""How far the golden runs move under last-bit perturbations, and the tolerances that follow.

A golden fixture made on one machine is compared on another, whose CPU, libm and BLAS
kernels may round some operations differently: the comparison must allow what such
differences can grow into over the run, and no more. This module measures it. Each
golden case (and each paper table) is run again with its inputs or its per-step
arithmetic perturbed by a relative ``RELATIVE = 1e-15`` (about 5 ulps), and the largest
deviation of each signal from the unperturbed run *on this machine* is its
**sensitivity**. The tolerance is ``FACTOR`` times the sensitivity, and never below
``FLOOR_ULPS`` ulps of the signal's largest magnitude.

The perturbations (:func:`perturbations`), each in both signs or with a few seeds:

``phi0±``
    The initial PPD estimate; the estimator's resets bring it back at every reset.
``theta0±``
    The AR predictor's initial parameters (only where the predictor runs, ``Nu > 1``).
``lam±``
    The weight on the input change, which enters every step's increment.
``y0±``
    The output before the first step, by ``RELATIVE`` absolute (about one ulp of the
    reference's amplitude 5; the initial output is 0, which a relative change leaves).
``received~s``, ``increment~s``, ``input~s``, ``plant~s``
    At every step, the law's inputs ``y_hat(t)`` and ``Δy_hat(t)``, its increment
    ``u(t) - u(t-1)``, its output ``u(t)``, or the plant's output ``y(t+1)``, times
    ``1 + RELATIVE r`` with ``r`` uniform in ``[-1, 1]`` (seed ``s``): a rounding
    difference at each step, where another machine's would be.

Why ``FACTOR = 100``: the perturbations stand for rounding differences they do not
reproduce exactly. Another machine may round differently in more operations per step
than the places perturbed here (a step of law (22) is some tens of operations), and a
few seeds sample the largest response of a random accumulation from below (over the
seeds the largest deviation of a signal varies by up to ten times). The ``Nu > 1``
solve's condition number (up to about 5e4 at single steps of the ``Nu = 3`` run) needs
no factor of its own: ``received~s`` perturbs what the solve is fed, and moves the runs
less than ``input~s``. The golden cases respond linearly (their largest responses, to
``input~s``, scale with the perturbation's size from 1e-15 to 1e-13 within a factor
2): their tolerance is their response to a hundred times the perturbation.

Where a run branches, the deviation is the size of the branch, not proportional to
the perturbation: the disturbed QDDMFAPC row of Table 2 has realizations that jump by
up to 9 after a step's rounding changes by one ulp. The factor then allows about a
hundred times the branching measured, and that row is pinned loosely because it is
not reproducible more tightly. The margin left to wrong math is checked by the tests:
deliberate changes of the law move every golden case thousands of times past its
tolerance.

Run it through ``python tests/make_golden.py --tolerances-only``, which writes
``tests/fixtures/golden_tolerances.json``.
"""

from __future__ import annotations

import dataclasses
import datetime
import platform
import re
import shutil
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import golden_cases  # noqa: E402

import toolbox  # noqa: E402
from toolbox.controllers import Controller, Law, LawRun  # noqa: E402
from toolbox.errors import TheoremConditionWarning  # noqa: E402
from toolbox.metrics import summarize  # noqa: E402
from toolbox.plants import Plant, PlantRun, start_plant  # noqa: E402
from toolbox.studies import paper as paper_study  # noqa: E402

#: Relative size of every perturbation (about 5 ulps of a number in [1, 2)).
RELATIVE = 1e-15
#: The tolerance is this many times the measured sensitivity ...
FACTOR = 100.0
#: ... and at least this many ulps of the signal's largest magnitude.
FLOOR_ULPS = 4
#: Seeds of the per-step perturbations.
JITTER_SEEDS = tuple(range(8))
#: Seeds of the paper tables (as ``make_golden.PAPER_SEEDS``).
PAPER_SEEDS = 100
TOLERANCES_FILE = HERE / "fixtures" / "golden_tolerances.json"
#: The Octave comparisons' tolerances are at least this times max(1, the signal's scale):
#: the bound they had, which the Octave-against-toolbox differences (another evaluation
#: order at every step, another BLAS) use at most 2.3 % of on this machine.
OCTAVE_FLOOR = 1e-12
OCTAVE_TOLERANCES_FILE = HERE / "fixtures" / "octave_tolerances.json"


@dataclasses.dataclass(frozen=True, kw_only=True)
class JitteredLaw(Law):
    """``inner`` with, at every step, its inputs, increment or output times ``1 + size * r``.

    ``r`` is drawn uniform in ``[-1, 1]`` per realization and step.

    Parameters
    ----------
    inner : Law
        The law perturbed.
    seed : int
        Seed of the ``r`` sequence.
    size : float
        Relative size of the perturbation.
    on : {"received", "increment", "input"}
        What is perturbed: the law's inputs ``y_hat(t)`` and ``Δy_hat(t)``, its
        increment ``u(t) - u(t-1)`` or its output ``u(t)``.
    """

    inner: Law
    seed: int = 0
    size: float = RELATIVE
    on: str = "increment"

    @property
    def horizon(self) -> int:
        return self.inner.horizon

    def start(self, batch: int, steps: int) -> LawRun:
        return _JitteredRun(self.inner.start(batch, steps), np.random.default_rng(self.seed), self.size, self.on)


class _JitteredRun(LawRun):
    def __init__(self, inner: LawRun, rng: np.random.Generator, size: float, on: str):
        self.inner, self.rng, self.size, self.on = inner, rng, size, on

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        if self.on == "received":
            # In place: the law reads the rows of the loop's histories (whose record of
            # y_received then carries the perturbation too; it is not a golden signal).
            y_hat[t] *= 1.0 + self.size * self.rng.uniform(-1.0, 1.0, y_hat[t].shape)
            dy_hat[t] *= 1.0 + self.size * self.rng.uniform(-1.0, 1.0, dy_hat[t].shape)
        u_t = self.inner.step(t, y_hat, dy_hat, u, y_star, arrived)
        if self.on == "received":
            return u_t
        factor = 1.0 + self.size * self.rng.uniform(-1.0, 1.0, u_t.shape)
        if self.on == "input":
            return u_t * factor
        return u[t - 1] + (u_t - u[t - 1]) * factor

    def signals(self):
        return self.inner.signals()


@dataclasses.dataclass(frozen=True)
class PerturbedPlant(Plant):
    """``inner`` with an offset on the initial output and/or every output times ``1 + size * r``.

    Parameters
    ----------
    inner : Plant
        The plant perturbed.
    offset : float
        Added to the initial output ``y(0) ... y(first_step)``.
    size : float
        Relative size of the per-step perturbation of ``y(t+1)`` (0: none).
    seed : int
        Seed of the ``r`` sequence, r uniform in [-1, 1].
    """

    inner: Plant
    offset: float = 0.0
    size: float = 0.0
    seed: int = 0

    @property
    def sample_time(self) -> float:
        return self.inner.sample_time

    def start(self, batch):
        return _PerturbedRun(start_plant(self.inner, batch), self.offset, self.size, np.random.default_rng(self.seed))


class _PerturbedRun(PlantRun):
    def __init__(self, inner: PlantRun, offset: float, size: float, rng: np.random.Generator):
        self.inner, self.offset, self.size, self.rng = inner, offset, size, rng

    def initial_output(self, t):
        return np.asarray(self.inner.initial_output(t), dtype=float) + self.offset

    def step(self, t, y, u):
        y_next = self.inner.step(t, y, u)
        if self.size:
            y_next = y_next * (1.0 + self.size * self.rng.uniform(-1.0, 1.0, y_next.shape))
        return y_next


Perturbation = Callable[[Any, Controller], tuple[Any, Controller]]


def perturbations(controller: Controller) -> dict[str, Perturbation]:
    """The perturbations that apply to ``controller``: ``{name: (scenario, controller) -> both}``.

    Parameters
    ----------
    controller : Controller
        A data-driven controller (its law has ``phi0`` and ``lam``; ``theta0`` is
        perturbed where ``Nu > 1``).

    Returns
    -------
    dict
        Names as in the module docs; each value maps an unperturbed scenario and
        controller to the perturbed pair.
    """
    law = controller.law
    out: dict[str, Perturbation] = {}
    for sign, mark in ((1.0, "+"), (-1.0, "-")):
        scale = 1.0 + sign * RELATIVE
        out[f"phi0{mark}"] = lambda s, c, k=scale: (s, c.replace(phi0=_scaled(c.law.phi0, k)))
        if getattr(law, "Nu", 1) > 1:
            out[f"theta0{mark}"] = lambda s, c, k=scale: (s, c.replace(theta0=_scaled(c.law.theta0, k)))
        out[f"lam{mark}"] = lambda s, c, k=scale: (s, c.replace(lam=c.law.lam * k))
        out[f"y0{mark}"] = lambda s, c, k=sign: (
            dataclasses.replace(s, plant=PerturbedPlant(s.plant, offset=k * RELATIVE)), c)
    for seed in JITTER_SEEDS:
        for on in ("received", "increment", "input"):
            out[f"{on}~{seed}"] = lambda s, c, seed=seed, on=on: (
                s, dataclasses.replace(c, law=JitteredLaw(inner=c.law, seed=seed, on=on)))
        out[f"plant~{seed}"] = lambda s, c, seed=seed: (
            dataclasses.replace(s, plant=PerturbedPlant(s.plant, size=RELATIVE, seed=seed)), c)
    return out


def _scaled(value, k: float):
    """``value * k`` for a number, element by element (as a tuple) for a vector."""
    return value * k if np.ndim(value) == 0 else tuple(float(v) * k for v in np.ravel(value))


def tolerance(sensitivity: float, scale: float, floor: float | None = None) -> tuple[float, float]:
    """``(floor, tolerance)``: ``FACTOR * sensitivity``, at least ``floor`` (default
    ``FLOOR_ULPS`` ulps of ``scale``)."""
    floor = FLOOR_ULPS * float(np.spacing(scale)) if floor is None else floor
    return floor, max(FACTOR * sensitivity, floor)


def _deviation(perturbed: np.ndarray, base: np.ndarray, where: str) -> float:
    """Largest ``|perturbed - base|``; the NaN pattern (steps before the law acts,
    diverged realizations) must be the same, or no finite tolerance follows."""
    if not np.array_equal(np.isnan(perturbed), np.isnan(base)):
        raise RuntimeError(f"{where}: the perturbation changed which entries are NaN (a divergence flipped)")
    diff = np.abs(perturbed - base)
    return float(np.nanmax(diff)) if np.isfinite(diff).any() else 0.0


def _entry(by_perturbation: dict[str, float], scale: float, detail: bool = True,
           floor: float | None = None) -> dict[str, Any]:
    sensitivity = max(by_perturbation.values())
    floor, tol = tolerance(sensitivity, scale, floor)
    entry = {
        "sensitivity": sensitivity,
        "scale": scale,
        "relative_sensitivity": sensitivity / scale if scale else 0.0,
        "factor": FACTOR,
        "floor": floor,
        "tolerance": tol,
        "worst_perturbation": max(by_perturbation, key=by_perturbation.get),
    }
    if detail:
        entry["by_perturbation"] = by_perturbation
    return entry


def case_sensitivity(case) -> dict[str, dict[str, Any]]:
    """Per signal of one golden case: the sensitivity, the tolerance and how they were found.

    Parameters
    ----------
    case : tuple
        ``(scenario, controller, seeds)`` as in :func:`golden_cases.cases`.

    Returns
    -------
    dict
        ``{signal: entry}``; an entry holds ``sensitivity`` (largest deviation over the
        perturbations), ``scale`` (largest magnitude of the signal), ``factor``,
        ``floor``, ``tolerance`` and the deviation of each perturbation.
    """
    scenario, controller, seeds = case
    base = golden_cases.run(case)
    deviations: dict[str, dict[str, float]] = {signal: {} for signal in golden_cases.SIGNALS}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        for name, perturb in perturbations(controller).items():
            got = golden_cases.run((*perturb(scenario, controller), seeds))
            for signal in golden_cases.SIGNALS:
                deviations[signal][name] = _deviation(got[signal], base[signal], f"{name} on {signal}")
    return {signal: _entry(deviations[signal], float(np.nanmax(np.abs(base[signal]))))
            for signal in golden_cases.SIGNALS}


def paper_summaries(perturb: Perturbation | None = None, seeds: int = PAPER_SEEDS) -> dict[str, pd.DataFrame]:
    """Tables 1-2 as ``reproduce`` summarizes them, every run perturbed by ``perturb``.

    The rows are :func:`toolbox.studies.paper.paper_runs`' own (its ``simulate`` is
    wrapped to perturb each scenario and controller); the summary is computed as
    :func:`toolbox.studies.paper.reproduce` does, without the paper's constant column.
    """
    simulate = paper_study.simulate

    def perturbed(scenario, controller, seeds):
        if perturb is not None:
            scenario, controller = perturb(scenario, controller)
        return simulate(scenario, controller, seeds=seeds)

    out = {}
    with mock.patch.object(paper_study, "simulate", perturbed):
        for name, disturbance in (("table1", False), ("table2", True)):
            runs = paper_study.paper_runs(disturbance, np.arange(seeds))
            table = pd.concat([r.metrics() for r in runs.values()], ignore_index=True)
            out[name] = summarize(table, by=("controller",))
    return out


def table_sensitivity(seeds: int = PAPER_SEEDS) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """Per paper table, row (controller) and numeric column: sensitivity and tolerance.

    Every controller of the tables is data-driven; the perturbations are those of
    :func:`perturbations` for IMFAPC (``Nu = 1``: no ``theta0``), applied to every row.
    Each row has its own tolerances: the rows' sensitivities differ by orders of
    magnitude (QDDMFAPC's realizations under the disturbance branch where the others
    do not), and one row's must not loosen another's.

    Returns
    -------
    dict
        ``{table: {controller: {column: entry}}}``, entries as in :func:`case_sensitivity`
        without the deviation of each perturbation.
    """
    base = paper_summaries(seeds=seeds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TheoremConditionWarning)
        table_perturbations = perturbations(toolbox.controllers.IMFAPC.paper())
    deviations: dict[tuple[str, str, str], dict[str, float]] = {}
    for pname, perturb in table_perturbations.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TheoremConditionWarning)
            got = paper_summaries(perturb, seeds=seeds)
        for table, summary in base.items():
            assert list(got[table]["controller"]) == list(summary["controller"])
            for i, row in enumerate(summary["controller"]):
                for column in _numeric(summary):
                    deviations.setdefault((table, row, column), {})[pname] = _deviation(
                        got[table][column].to_numpy(float)[i:i + 1], summary[column].to_numpy(float)[i:i + 1],
                        f"{pname} on {table}, {row}, {column}")
    out: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for table, summary in base.items():
        for i, row in enumerate(summary["controller"]):
            out.setdefault(table, {})[row] = {
                column: _entry(deviations[table, row, column], abs(float(summary[column].iloc[i])), detail=False)
                for column in _numeric(summary)}
    return out


def _numeric(summary: pd.DataFrame) -> list[str]:
    return [c for c in summary.columns if c != "controller"]


def provenance(measured=("golden_cases.py",)) -> dict[str, Any]:
    """Where the tolerances were measured: machine, versions, date and commit (marked if
    the library, this module or the ``measured`` test files have uncommitted changes)."""
    import scipy

    cpu = platform.processor()
    if shutil.which("lscpu"):
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                cpu = line.split(":", 1)[1].strip()
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    # What the measurement depends on: the library, the cases and this module.
    measured = ["../toolbox", "golden_sensitivity.py", *measured]
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", *measured], capture_output=True,
                                text=True, cwd=HERE).stdout.strip())
    return {
        "made_by": "tests/make_golden.py --tolerances-only (tests/golden_sensitivity.py)",
        "machine": cpu,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": f"{blas.get('name', '?')} {blas.get('version', '?')}",
        "toolbox": toolbox.__version__,
        "date": datetime.date.today().isoformat(),
        "commit": commit + (" (with uncommitted changes to what it measures)" if dirty else ""),
    }


def octave_sensitivity(scenario, controller) -> dict[str, dict[str, Any]]:
    """Per signal (``y``, ``u``, ``phi`` or ``phi_1 ... phi_L``) of one Octave closed-loop case.

    As :func:`case_sensitivity`, with the floor ``OCTAVE_FLOOR * max(1, scale)``.

    Parameters
    ----------
    scenario, controller
        The case as the test builds it (``closed_loop_cases()`` of
        ``test_reference_code`` and ``test_reference_forms``), run for seed 0.
    """
    base = toolbox.simulate(scenario, controller, seeds=[0]).signals
    names = [name for name in base if re.fullmatch(r"y|u|phi(_\d+)?", name)]
    deviations: dict[str, dict[str, float]] = {name: {} for name in names}
    for pname, perturb in perturbations(controller).items():
        got = toolbox.simulate(*perturb(scenario, controller), seeds=[0]).signals
        for name in names:
            deviations[name][pname] = _deviation(got[name], base[name], f"{pname} on {name}")
    out = {}
    for name in names:
        scale = float(np.nanmax(np.abs(base[name])))
        out[name] = _entry(deviations[name], scale, detail=False, floor=OCTAVE_FLOOR * max(1.0, scale))
    return out


def measure_octave() -> dict[str, Any]:
    """Everything ``octave_tolerances.json`` holds: method, provenance and cases."""
    sys.path.insert(0, str(HERE / "reference"))
    import test_reference_code
    import test_reference_forms

    cases = test_reference_code.closed_loop_cases() | test_reference_forms.closed_loop_cases()
    return {
        "method": {
            "relative_perturbation": RELATIVE,
            "factor": FACTOR,
            "floor": f"{OCTAVE_FLOOR:g} * max(1, scale)",
            "jitter_seeds": list(JITTER_SEEDS),
            "sensitivity": "largest |perturbed - unperturbed| over the run and the perturbations, on this machine",
            "tolerance": "max(factor * sensitivity, floor), absolute, scale = largest |value| of the run",
        },
        "provenance": provenance(("reference/test_reference_code.py", "reference/test_reference_forms.py")),
        "cases": {name: octave_sensitivity(*case) for name, case in cases.items()},
    }


def measure(seeds: int = PAPER_SEEDS) -> dict[str, Any]:
    """Everything ``golden_tolerances.json`` holds: method, provenance, cases and paper tables."""
    return {
        "method": {
            "relative_perturbation": RELATIVE,
            "factor": FACTOR,
            "floor_ulps": FLOOR_ULPS,
            "jitter_seeds": list(JITTER_SEEDS),
            "paper_seeds": seeds,
            "sensitivity": "largest |perturbed - unperturbed| over the run and the perturbations, on this machine",
            "tolerance": "max(factor * sensitivity, floor_ulps * ulp(scale)), absolute, scale = largest |value|",
        },
        "provenance": provenance(),
        "cases": {name: case_sensitivity(case) for name, case in golden_cases.cases().items()},
        "paper_tables": table_sensitivity(seeds),
    }
