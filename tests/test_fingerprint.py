"""Fingerprints: a stored result is reused only when everything that made it is the same.

Two studies with different python-control plants, two NMPC model functions or two user
plant classes must hash differently: with one fingerprint the second study would compute
nothing and return the first one's rows, with no error. A results file carries the
plant and the fingerprint too.
"""

import dataclasses
import importlib.util
import sys

import control
import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ConfigurationError, FingerprintError
from toolbox.network import Network, ScheduleDoS
from toolbox.plants import Constant, ControlSystemPlant, HistoryPlant
from toolbox.serialization import from_dict, to_dict
from toolbox.studies import Study, StudyEntry, run_study

PLANT_SOURCE = '''
import dataclasses
from toolbox.plants import HistoryPlant

@dataclasses.dataclass(frozen=True)
class LeakyPlant(HistoryPlant):
    gain: float = 0.5
    __fingerprint__ = "{fingerprint}"

    def step(self, t, y, u):
        return {a} * y[t] + self.gain * u[t]
'''


def load_module(tmp_path, name, a, fingerprint="v1"):
    path = tmp_path / f"{name}.py"
    path.write_text(PLANT_SOURCE.format(a=a, fingerprint=fingerprint))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def scenario_with(plant, steps=60):
    return toolbox.Scenario(plant=plant, reference=Constant(1.0), steps=steps)


def one_study(plant, name="s"):
    entries = (StudyEntry(MFAC(mu=0.1, lam=5.0, phi0=0.5), ("a",)),)
    return Study(name, {"a": scenario_with(plant)}, entries, (0, 1), chunk_seeds=2)


def test_two_python_control_plants_never_share_a_stored_result(tmp_path):
    first = run_study(one_study(ControlSystemPlant(control.tf([1.0], [1.0, -0.5], True))), store=tmp_path)
    second = run_study(one_study(ControlSystemPlant(control.tf([3.0], [1.0, 0.9], True))), store=tmp_path)
    assert second.computed == 1 and second.reused == 0 and first.store != second.store
    assert not np.allclose(first.runs["mae"], second.runs["mae"])


def test_two_user_plant_classes_of_one_name_in_two_modules_never_share_a_stored_result(tmp_path):
    a = load_module(tmp_path, "plants_a", 0.5).LeakyPlant
    b = load_module(tmp_path, "plants_b", -0.8).LeakyPlant
    assert a.__qualname__ == b.__qualname__
    first = run_study(one_study(a()), store=tmp_path / "store")
    second = run_study(one_study(b()), store=tmp_path / "store")
    assert second.computed == 1 and second.reused == 0
    assert not np.allclose(first.runs["mae"], second.runs["mae"])
    assert to_dict(a())["module"] == "plants_a" and to_dict(b())["module"] == "plants_b"


def test_a_changed_declared_fingerprint_recomputes(tmp_path):
    old = load_module(tmp_path, "plants_v", 0.5, fingerprint="v1").LeakyPlant
    run_study(one_study(old()), store=tmp_path / "store")
    new = load_module(tmp_path, "plants_v", 0.5, fingerprint="v2").LeakyPlant
    again = run_study(one_study(new()), store=tmp_path / "store")
    assert again.computed == 1 and again.reused == 0


@dataclasses.dataclass(frozen=True)
class Undeclared(HistoryPlant):
    def step(self, t, y, u):
        return 0.5 * y[t] + u[t]


def test_a_user_class_without_a_fingerprint_is_refused_by_the_store_and_runs_without_it(tmp_path):
    study = one_study(Undeclared())
    with pytest.raises(FingerprintError) as info:
        run_study(study, store=tmp_path)
    message = str(info.value)
    assert "scenarios.a.plant" in message and "test_fingerprint.Undeclared" in message
    assert "fingerprint=" in message and "__fingerprint__" in message and "store=False" in message
    assert not any(tmp_path.iterdir())  # nothing written
    assert len(run_study(study, store=False).runs) == 2


def test_an_inherited_fingerprint_does_not_count():
    @dataclasses.dataclass(frozen=True)
    class Base(HistoryPlant):
        __fingerprint__ = "base-1"

        def step(self, t, y, u):
            return y[t] + u[t]

    @dataclasses.dataclass(frozen=True)
    class Child(Base):
        def step(self, t, y, u):
            return 2 * y[t] + u[t]

    toolbox.fingerprint.fingerprint(Base())
    with pytest.raises(FingerprintError, match="Child"):
        toolbox.fingerprint.fingerprint(Child())


def _model_a(y, u, xp):
    return 0.5 * y[0] + u[0]


def _model_b(y, u, xp):
    return -0.5 * y[0] + 2 * u[0]


def test_nmpc_model_functions_are_known_by_their_declared_fingerprint():
    from toolbox.controllers import NMPC
    from toolbox.controllers.nmpc.models import FunctionModel
    from toolbox.fingerprint import fingerprint

    with pytest.raises(FingerprintError, match=r"controller.law.model.function.*_model_a"):
        fingerprint(NMPC(model=FunctionModel(_model_a)), "controller")
    try:
        toolbox.register(_model_a, fingerprint="a-1")
        toolbox.register(_model_b, fingerprint="b-1")
        fa = fingerprint(NMPC(model=FunctionModel(_model_a)))
        fb = fingerprint(NMPC(model=FunctionModel(_model_b)))
        assert fa != fb and fa == fingerprint(NMPC(model=FunctionModel(_model_a)))
    finally:
        toolbox.registry.unregister("function", "_model_a")
        toolbox.registry.unregister("function", "_model_b")


def test_a_function_declares_its_fingerprint_as_an_attribute_and_partials_carry_their_arguments():
    from functools import partial

    from toolbox.fingerprint import fingerprint_data

    def f(y, u, xp, k=1.0):
        return k * u[0]

    with pytest.raises(FingerprintError):
        fingerprint_data(f)
    f.__fingerprint__ = "f-1"
    data = fingerprint_data(f)
    assert data["fingerprint"] == "f-1" and data["module"] == __name__
    assert fingerprint_data(partial(f, k=2.0)) != fingerprint_data(partial(f, k=3.0))


def _upd(t, x, u, params):
    return params["a"] * x + u


def _out(t, x, u, params):
    return x


def test_nonlinear_io_systems_by_functions_and_parameters():
    from toolbox.fingerprint import fingerprint

    def plant(a):
        return ControlSystemPlant(control.NonlinearIOSystem(_upd, _out, params={"a": a}, inputs=1, outputs=1,
                                                            states=1, dt=True))

    with pytest.raises(FingerprintError, match="updfcn"):
        fingerprint(plant(0.5))
    _upd.__fingerprint__ = _out.__fingerprint__ = "1"
    try:
        assert fingerprint(plant(0.5)) != fingerprint(plant(0.6))
        assert fingerprint(plant(0.5)) == fingerprint(plant(0.5))
        assert to_dict(plant(0.5))["system"]["params"] == {"a": 0.5}
    finally:
        del _upd.__fingerprint__, _out.__fingerprint__


def test_arrays_are_known_by_content():
    from toolbox.fingerprint import fingerprint

    def with_mask(mask):
        return dataclasses.replace(scenario_with(toolbox.plants.PaperPlant(), steps=len(mask) - 1),
                                   network=Network(attack=ScheduleDoS(mask)))

    a, b = [1, 0, 1, 1, 1, 1, 1], [1, 1, 0, 1, 1, 1, 1]
    assert fingerprint(with_mask(a)) != fingerprint(with_mask(b))
    assert fingerprint(with_mask(a)) == fingerprint(with_mask(np.array(a)))


def test_results_files_carry_the_plant_and_the_fingerprint(tmp_path):
    a = toolbox.simulate(scenario_with(ControlSystemPlant(control.tf([1.0], [1.0, -0.5], True))), IMFAPC(), seeds=2)
    b = toolbox.simulate(scenario_with(ControlSystemPlant(control.tf([3.0], [1.0, 0.9], True))), IMFAPC(), seeds=2)
    assert a.fingerprint != b.fingerprint and len(a.fingerprint) == 64
    back_a = toolbox.Results.load(a.save(tmp_path / "a"))
    back_b = toolbox.Results.load(b.save(tmp_path / "b"))
    assert back_a.fingerprint == a.fingerprint and back_b.fingerprint == b.fingerprint
    assert back_a.metadata["scenario"]["plant"] != back_b.metadata["scenario"]["plant"]
    assert back_a.metadata["scenario"]["plant"]["system"]["kind"] == "StateSpace"


def test_a_results_file_of_an_unfingerprinted_run_says_why(tmp_path):
    res = toolbox.simulate(scenario_with(Undeclared()), IMFAPC(), seeds=1)
    back = toolbox.Results.load(res.save(tmp_path / "u"))
    assert back.fingerprint is None and "Undeclared" in back.metadata["fingerprint_error"]
    assert back.metadata["scenario"]["plant"] == {"kind": "Undeclared", "module": __name__}


def test_from_dict_checks_the_module_and_fingerprint_of_a_users_class(tmp_path):
    cls = load_module(tmp_path, "plants_reg", 0.5).LeakyPlant
    toolbox.register(cls)
    try:
        data = to_dict(cls())
        assert data == {"kind": "LeakyPlant", "module": "plants_reg", "fingerprint": "v1", "gain": 0.5}
        assert from_dict(data) == cls()
        with pytest.raises(ConfigurationError, match="module 'elsewhere'"):
            from_dict(data | {"module": "elsewhere"})
        with pytest.raises(ConfigurationError, match="fingerprint 'v0'"):
            from_dict(data | {"fingerprint": "v0"})
    finally:
        toolbox.registry.unregister("plant", "LeakyPlant")


def test_register_takes_a_fingerprint_and_refuses_bad_ones_and_reserved_field_names():
    @dataclasses.dataclass(frozen=True)
    class Gain(HistoryPlant):
        k: float = 1.0

        def step(self, t, y, u):
            return self.k * u[t]

    with pytest.raises(ConfigurationError, match="non-empty string"):
        toolbox.register(Gain, name="GainX", fingerprint="")

    @dataclasses.dataclass(frozen=True)
    class Clash(HistoryPlant):
        module: str = "x"

        def step(self, t, y, u):
            return u[t]

    with pytest.raises(ConfigurationError, match="field named 'module'"):
        toolbox.register(Clash)
    toolbox.register(Gain, name="GainX", fingerprint="g-1")
    try:
        assert toolbox.registry.declared_fingerprint(Gain) == "g-1"
        assert toolbox.fingerprint.fingerprint_data(Gain(2.0))["fingerprint"] == "g-1"
    finally:
        toolbox.registry.unregister("plant", "GainX")


def test_the_toolbox_version_is_part_of_the_fingerprint(monkeypatch):
    from toolbox import fingerprint as fp

    sc = scenario_with(toolbox.plants.PaperPlant())
    before = fp.fingerprint(sc)
    monkeypatch.setattr(fp, "__version__", "99.0")
    assert fp.fingerprint(sc) != before
