"""The MFAC book's MISO and MIMO plants against the published example code (GNU Octave runs).

The fixtures and their provenance are described in ``tests/fixtures/octave/README.md``
and the programs in docs/mimo_reference.md. Each plant of :mod:`toolbox.plants.book`
is driven open-loop with a run's inputs and must give the run's outputs:

* **Time.** Hou and Jin's chapter-5 runs: toolbox time ``t = k`` (row k), first step 2
  (3 for Examples 5.4 and 5.6), the steps before it given by ``y0``, ``y_before`` and
  ``u_before`` (``x0`` for Example 5.2). The chap8 runs: ``t = k + 1``, first step 2,
  every signal 0 before (row k is toolbox time k + 1).
* **Free run** over the 300 steps of a fixture, the plant fed back its own outputs.
  The tolerance is derived as for the closed loops of ``test_reference_code.py``
  (``fixtures/octave_tolerances.json``): the same batch carries the run's inputs
  perturbed by a relative 1e-15 (about 5 ulps) both ways, the largest deviation from
  the unperturbed row is the run's sensitivity, and the bound is 100 times it, at least
  1e-12 of the signal's scale (at least 1). A step is a few tens of float operations,
  each rounded where another libm or compiler may round differently.
* **One step at a time** (the plant fed the run's own past outputs, so nothing carries
  forward): 1e-13 of the scale, as the single-step replays of ``test_reference_code.py``.

Measured on the machine that made the fixtures (numpy's float64 ``sin``/``cos``, the C
library's, and ``x * x`` for Octave's ``x^2``): every output of every run equal to the
last bit, free run and single steps alike.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest
from test_reference_code import FIXTURES, fixture

import toolbox
from toolbox.controllers import Controller, Law, LawRun
from toolbox.errors import ParameterError
from toolbox.plants import (
    BookExample51Plant,
    BookExample52Plant,
    BookExample53Plant,
    BookExample54Plant,
    ChannelReference,
    Chap8MIMOPlant,
    Constant,
)
from toolbox.serialization import from_dict, to_dict

RELATIVE, FACTOR, FLOOR, SINGLE_STEP = 1e-15, 100.0, 1e-12, 1e-13
HOU_53 = BookExample53Plant(y0=1, y_before=(0.1,), u_before=((0.1, 0.2),))
HOU_54 = BookExample54Plant(y0=0, y_before=((0, 0), (1, 1)))

# fixture: (the plant that reproduces it, toolbox time minus the row's k, first step)
CASES = {
    "hou_ex5_1_cfdl_miso": (BookExample51Plant(y0=0.5), 0, 2),
    "hou_ex5_2_cfdl_mimo": (BookExample52Plant(x0=(0.5, 0, 0.5, 0)), 0, 2),
    "hou_ex5_3_pfdl_miso_L3": (HOU_53, 0, 2),
    "hou_ex5_4_pfdl_mimo_L3": (HOU_54, 0, 3),
    "hou_ex5_5_ffdl_miso_Ly1_Lu1": (HOU_53, 0, 2),
    "hou_ex5_6_ffdl_mimo_Ly1_Lu3": (HOU_54, 0, 3),
    "pang_chap8_04_cfdl_mimo": (BookExample52Plant(), 1, 2),
    "pang_chap8_05_pfdl_mimo_L2": (Chap8MIMOPlant(), 1, 2),
    "pang_chap8_06_ffdl_mimo_Ly1_Lu1": (Chap8MIMOPlant(), 1, 2),
}


def signals(name):
    """The run in toolbox time: outputs ``(T + 1, ny)`` (NaN where the run has none),
    inputs ``(T + 1, nu)`` (0 before row 1) and the hidden states ``x2``, ``x4`` if any."""
    plant, offset, _ = CASES[name]
    fx = fixture(name)
    rows = len(fx["k"]) - 1
    time = rows + offset + 1

    def stack(prefix, count):
        out = np.zeros((time, count)) if prefix == "u" else np.full((time, count), np.nan)
        out[offset + 1:] = np.stack([fx[f"{prefix}{i + 1}"][1:] for i in range(count)], axis=1)
        if offset and prefix == "y":
            out[: offset + 1] = 0.0  # the chap8 programs' "before k = 1"
        return out

    states = None
    if "x2" in fx:
        states = np.full((time, 2), np.nan)
        states[offset + 1:] = np.stack([fx["x2"][1:], fx["x4"][1:]], axis=1)
    return stack("y", plant.ny), stack("u", plant.nu), states


def drive(plant, first, u, y_past=None):
    """Run ``plant`` from ``first`` over the inputs ``u`` (``(T + 1, B, nu)``): the outputs
    ``(T + 1, B, ny)`` and, for the state plant, its states ``x2``, ``x4``. ``y_past``
    (``(T + 1, ny)``): the outputs to feed back instead of the plant's own (single steps)."""
    steps, batch = u.shape[0] - 1, u.shape[1]
    run = plant.start(batch)
    y = np.zeros((steps + 2, batch, plant.ny))
    hist_u = np.zeros((steps + 2, batch, plant.nu))
    hist_u[first: steps + 1] = u[first:]
    y[: first + 1] = run.initial_output(first)
    x = np.full((steps + 1, batch, 2), np.nan)
    for t in range(first, steps):
        if y_past is not None:
            y[first + 1: t + 1] = y_past[first + 1: t + 1, None, :]
        y[t + 1] = run.step(t, y, hist_u)
        if hasattr(run, "x"):
            x[t + 1] = run.x[:, [1, 3]]
    return y[: steps + 1], x


def scale(a):
    return max(1.0, float(np.nanmax(np.abs(a))))


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_json_names_the_plant_and_the_fixture_is_the_recorded_one(name):
    plant, offset, first = CASES[name]
    meta = json.loads((FIXTURES / f"{name}.json").read_text())
    data = (FIXTURES / f"{name}.csv").read_bytes()
    assert hashlib.sha256(data).hexdigest() == meta["sha256_fixture"]
    assert data.decode().splitlines()[0].split(",") == meta["columns"]
    assert set(meta["columns"][1:]) == set(meta["octave_variables"])
    assert meta["toolbox"]["plant"].startswith(f"toolbox.plants.{type(plant).__name__}(")
    assert meta["toolbox"]["first_step"] == first
    assert meta["toolbox"]["time"].startswith("t = k + 1" if offset else "t = k ")


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_plant_reproduces_the_run_open_loop(name):
    plant, _, first = CASES[name]
    y_run, u_run, x_run = signals(name)
    # rows: the run's inputs, and the same inputs perturbed both ways (the sensitivity)
    u = np.stack([u_run, u_run * (1 + RELATIVE), u_run * (1 - RELATIVE)], axis=1)
    y, x = drive(plant, first, u)
    assert np.array_equal(y[first, 0], y_run[first]), "the initial output"
    for got, want, what in [(y, y_run, "y")] + ([(x, x_run, "x2, x4")] if x_run is not None else []):
        got, want = got[first + 1:], want[first + 1:]
        sensitivity = np.abs(got[:, 1:] - got[:, :1]).max()
        tolerance = max(FACTOR * sensitivity, FLOOR * scale(want))
        diff = np.abs(got[:, 0] - want)
        assert np.all(np.isfinite(got[:, 0])), what
        assert diff.max() <= tolerance, f"{what}: max |diff| {diff.max():.3g} > {tolerance:.3g}"


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_step_of_the_plant_is_the_scripts(name):
    plant, _, first = CASES[name]
    y_run, u_run, _ = signals(name)
    y, _ = drive(plant, first, u_run[:, None, :], y_past=y_run)
    diff = np.abs(y[first + 1:, 0] - y_run[first + 1:])
    assert diff.max() <= SINGLE_STEP * scale(y_run[first + 1:])


@dataclasses.dataclass(frozen=True, kw_only=True)
class Replay(Law):
    """A law that applies given inputs, ``u(t) = inputs[t]`` (the fixture's, in toolbox time)."""

    inputs: np.ndarray

    def check_channels(self, ny, nu):
        if nu != self.inputs.shape[1]:
            raise ParameterError("plant channels", nu, f"{self.inputs.shape[1]} inputs")

    def start(self, batch, steps, ny=1, nu=1):
        return ReplayRun(self.inputs, batch)


class ReplayRun(LawRun):
    channel_axis = True

    def __init__(self, inputs, batch):
        self.inputs, self.batch = inputs, batch

    def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
        return np.tile(self.inputs[t], (self.batch, 1))


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_run_through_simulate(name):
    """The simulation loop, its first step and the plant's given past together give the run."""
    plant, _, first = CASES[name]
    y_run, u_run, _ = signals(name)
    steps = y_run.shape[0] - 2
    reference = Constant(0.0) if plant.ny == 1 else ChannelReference((Constant(0.0), Constant(0.0)))
    scenario = toolbox.Scenario(plant=plant, reference=reference, steps=steps, first_step=first)
    res = toolbox.simulate(scenario, Controller(Replay(inputs=u_run)), seeds=2)
    got = res.y.reshape(2, steps + 1, plant.ny)
    want = y_run[first: steps + 1]
    assert np.array_equal(got[0], got[1])
    assert np.abs(got[0, first:] - want).max() <= FLOOR * scale(want)


PLANTS = [BookExample51Plant(y0=0.5), BookExample52Plant(x0=(0.5, 0, 0.5, 0)), HOU_53, HOU_54, Chap8MIMOPlant()]


@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: type(p).__name__)
def test_a_realization_does_not_depend_on_its_batch(plant):
    rng = np.random.default_rng(7)
    u = rng.uniform(0.0, 0.3, (40, 5, plant.nu))
    together, _ = drive(plant, 3, u)
    for b in range(u.shape[1]):
        alone, _ = drive(plant, 3, u[:, b: b + 1])
        assert np.array_equal(together[:, b], alone[:, 0])
    assert together.shape == (40, 5, plant.ny) and np.all(np.isfinite(together[3:]))


def test_a_past_not_given_is_the_loops_history():
    u = np.random.default_rng(3).uniform(0.0, 0.3, (20, 2, 2))
    plain, _ = drive(BookExample54Plant(y0=(0.2, 0.4)), 3, u)
    given, _ = drive(BookExample54Plant(y0=(0.2, 0.4), y_before=((0.2, 0.4), (0.2, 0.4))), 3, u)
    other, _ = drive(BookExample54Plant(y0=(0.2, 0.4), y_before=((0.2, 0.5),)), 3, u)
    assert np.array_equal(plain, given)
    assert not np.array_equal(plain[4:6], other[4:6])  # y(2) is read at t = 3 and 4


def test_the_plants_are_registered_and_declare_their_channels():
    for plant in PLANTS:
        assert toolbox.registry.lookup("plant", type(plant).__name__, "plant") is type(plant)
        assert from_dict(to_dict(plant)) == plant  # a study file can name it, past values included
    assert [(p.ny, p.nu) for p in PLANTS] == [(1, 2), (2, 2), (1, 2), (2, 2), (2, 2)]
    assert BookExample53Plant().coefficients(25) == (1.0, np.sin(0.25))  # MATLAB's round: 0.5 -> 1


@pytest.mark.parametrize("make, parameter", [
    (lambda: BookExample51Plant(y0=(0.5, 0.5)), "y0"),
    (lambda: BookExample54Plant(y0=(0.0, 0.0, 0.0)), "y0"),
    (lambda: BookExample54Plant(y0=(0.0, float("nan"))), "y0"),
    (lambda: BookExample51Plant(y_before=(1.0,)), "y_before"),
    (lambda: BookExample53Plant(y_before=(0.1, 0.2)), "y_before"),
    (lambda: BookExample54Plant(y_before=((0, 0), (1, 1), (2, 2))), "y_before"),
    (lambda: BookExample54Plant(y_before=((0, 0, 0),)), "y_before"),
    (lambda: BookExample54Plant(y_before="ab"), "y_before"),
    (lambda: BookExample53Plant(u_before=(0.1, 0.2)), "u_before"),
    (lambda: Chap8MIMOPlant(u_before=((0.0, float("inf")),)), "u_before"),
    (lambda: BookExample53Plant(a_step=0), "a_step"),
    (lambda: BookExample53Plant(b_scale=0.0), "b_scale"),
    (lambda: BookExample52Plant(x0=(0.5, 0.0, 0.5)), "x0"),
    (lambda: BookExample52Plant(period=-1.0), "period"),
    (lambda: BookExample52Plant(amplitude=float("nan")), "amplitude"),
])
def test_bad_parameters_are_refused_by_name(make, parameter):
    with pytest.raises(ParameterError) as err:
        make()
    assert err.value.name == parameter


def test_a_law_for_other_channels_is_refused_before_the_first_step():
    scenario = toolbox.Scenario(plant=HOU_54, reference=ChannelReference((Constant(0.0), Constant(0.0))), steps=10)
    # a CFDL law set up for one output and two inputs (Example 5.1's phi0) on the 2 x 2 plant
    with pytest.raises(ParameterError, match=r"phi0.*2 × 2"):
        toolbox.simulate(scenario, toolbox.controllers.MFAC.hou_5_1(), seeds=1)
