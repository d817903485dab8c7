"""Studies never differ quietly from what was asked.

Each of these runs without an error unless it is checked: two grid keys naming one
parameter (one would be dropped); seeds = [3, 3, 3, 3] (4 runs with a ± 0 interval); a
plant returning shape (1,) for a batch of 2 (broadcast); simulate(seeds=5), which runs
seeds 0-4 as seeds = 5 in a file does, not seed 5; a study named by an absolute path
(it would write outside results/); the python-control adapter, which must show x0's
output before the first step and call a time-varying system with t * dt, not the step
index.
"""

import dataclasses

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.plants import Constant, ControlSystemPlant, HistoryPlant
from toolbox.studies import Study, StudyEntry, study_from_mapping


def short(steps=40):
    return dataclasses.replace(toolbox.scenarios.paper(), steps=steps)


def study(**kw):
    kw.setdefault("seeds", (0, 1))
    return Study(kw.pop("name", "s"), {"a": short()}, (StudyEntry(MFAC.paper(), ("a",)),), **kw)


@pytest.mark.parametrize("grid", [
    {"network.attack.arrival_prob": [0.1], "scenario.network.attack.arrival_prob": [0.9]},
    {"controller.lam": [1.0], "controller.law.lam": [2.0]},
    {"network.attack": [toolbox.network.BernoulliDoS(0.2)], "network.attack.arrival_prob": [0.9]},
])
def test_two_grid_keys_naming_one_parameter_are_an_error(grid):
    a, b = grid
    with pytest.raises(ConfigurationError, match=rf"grid keys '{a}' and '{b}'"):
        study(grid=grid)


def test_a_grid_key_given_quoted_and_dotted_in_a_file_is_an_error():
    doc = {"scenarios": {"a": {"preset": "paper", "steps": 30}}, "controllers": [{"kind": "MFAC"}],
           "grid": {"network.attack.arrival_prob": [0.1], "network": {"attack": {"arrival_prob": [0.9]}}}}
    with pytest.raises(ConfigurationError, match="given twice"):
        study_from_mapping(doc)


def test_distinct_grid_keys_still_work():
    s = study(grid={"network.attack.arrival_prob": [0.1, 0.9], "controller.lam": [1.0, 2.0]})
    assert len(s.point_values()) == 4


@pytest.mark.parametrize("seeds", [[3, 3, 3, 3], (0, 1, 0)])
def test_repeated_seeds_are_an_error(seeds):
    with pytest.raises(ParameterError, match="repeated"):
        study(seeds=seeds)
    with pytest.raises(ParameterError, match="repeated"):
        toolbox.simulate(short(), MFAC.paper(), seeds=seeds)


def test_an_integer_means_the_same_number_of_realizations_everywhere():
    res = toolbox.simulate(short(), MFAC.paper(), seeds=5)
    assert res.seeds.tolist() == [0, 1, 2, 3, 4]
    assert study(seeds=5).seeds == (0, 1, 2, 3, 4)
    doc = {"study": {"seeds": 5}, "scenarios": {"a": {"preset": "paper", "steps": 30}},
           "controllers": [{"kind": "MFAC"}]}
    assert study_from_mapping(doc).seeds == (0, 1, 2, 3, 4)
    assert toolbox.simulate(short(), MFAC.paper(), seeds=[5]).seeds.tolist() == [5]
    with pytest.raises(ParameterError, match="seeds"):
        toolbox.simulate(short(), MFAC.paper(), seeds=0)


@dataclasses.dataclass(frozen=True)
class ShapeOne(HistoryPlant):
    def step(self, t, y, u):
        return 0.5 * y[t, :1] + u[t, :1]  # one value for the whole batch


@dataclasses.dataclass(frozen=True)
class Scalar(HistoryPlant):
    def step(self, t, y, u):
        return float(u[t, 0])


@pytest.mark.parametrize("plant", [ShapeOne(), Scalar()])
def test_a_plant_result_of_the_wrong_shape_is_an_error_not_broadcast(plant):
    sc = toolbox.Scenario(plant=plant, reference=Constant(1.0), steps=20)
    with pytest.raises(ParameterError, match=r"plant.step result shape.*\(2,\)"):
        toolbox.simulate(sc, MFAC(), seeds=2)
    if isinstance(plant, ShapeOne):
        toolbox.simulate(sc, MFAC(), seeds=1)  # one realization: one value of shape (1,) is right


@pytest.mark.parametrize("name", ["/tmp/escaped", "../up", "a/b", "..", " padded"])
def test_a_study_name_is_a_name_not_a_path(name):
    with pytest.raises(ConfigurationError, match="study.name"):
        study(name=name)


def test_the_cli_never_writes_outside_results_for_a_study_named_by_a_path(tmp_path, monkeypatch, capsys):
    from toolbox.cli import main

    monkeypatch.chdir(tmp_path)
    target = tmp_path / "elsewhere"
    path = tmp_path / "s.toml"
    path.write_text(f'[study]\nname = "{target}"\nseeds = 1\n[scenarios.a]\npreset = "paper"\nsteps = 20\n'
                    '[[controllers]]\nkind = "MFAC"\n')
    assert main(["run", str(path), "--quiet", "--no-figures"]) == 2
    assert "study.name" in capsys.readouterr().err and not target.exists()


def test_the_output_of_x0_is_there_before_the_first_step():
    sys = control.ss([[0.5]], [[1.0]], [[2.0]], [[0.0]], True)
    sc = toolbox.Scenario(plant=ControlSystemPlant(sys, x0=[1.5]), reference=Constant(3.0), steps=12)
    res = toolbox.simulate(sc, MFAC(), seeds=1)
    first = sc.first_step
    np.testing.assert_array_equal(res.y[0, : first + 1], 3.0)  # C x0, held until the controller acts
    assert res.y[0, first + 1] == pytest.approx(2.0 * (0.5 * 1.5 + res.u[0, first]))


def test_a_time_varying_nonlinear_system_sees_t_times_dt():
    seen = []

    def update(t, x, u, params):
        seen.append(t)
        return x + t * u

    nl = control.NonlinearIOSystem(update, lambda t, x, u, params: x, inputs=1, outputs=1, states=1, dt=0.25)
    sc = toolbox.Scenario(plant=ControlSystemPlant(nl), reference=Constant(1.0), steps=8)
    res = toolbox.simulate(sc, MFAC(), seeds=1)
    assert seen == pytest.approx([0.25 * t for t in range(sc.first_step, 9)])
    assert res.dt == 0.25 and res.t[-1] == pytest.approx(2.0)


def test_a_law_result_of_the_wrong_shape_is_an_error():
    from toolbox.controllers import Controller, Law, LawRun

    class _Run(LawRun):
        def step(self, t, y_hat, dy_hat, u, y_star, arrived=None):
            return np.zeros(1)

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class OneValue(Law):
        def start(self, batch, steps):
            return _Run()

    with pytest.raises(ParameterError, match=r"law.step result shape"):
        toolbox.simulate(short(), Controller(OneValue()), seeds=3)


def test_imfapc_batch_runs_are_unchanged_by_the_checks():
    a = toolbox.simulate(short(200), IMFAPC.paper(), seeds=[0, 1])
    b = toolbox.simulate(short(200), IMFAPC.paper(), seeds=[1])
    np.testing.assert_array_equal(a.y[1], b.y[0])
