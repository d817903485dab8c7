"""Results and comparisons in other libraries' forms: xarray, long pandas tables, python-control responses."""

import dataclasses
import json
import sys

import control
import matplotlib
import numpy as np
import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, PID
from toolbox.errors import ConfigurationError, ParameterError
from toolbox.results import Results

xr = pytest.importorskip("xarray")
matplotlib.use("Agg")


@pytest.fixture(scope="module")
def scenario():
    return dataclasses.replace(toolbox.scenarios.paper(), steps=60)


@pytest.fixture(scope="module")
def res(scenario):
    return toolbox.simulate(scenario, IMFAPC.paper(), seeds=[3, 8, 11])


@pytest.fixture(scope="module")
def cmp(scenario):
    return toolbox.compare(scenario, {"IMFAPC": IMFAPC.paper(), "PID": PID.paper()}, seeds=[3, 8])


def test_to_xarray_holds_every_signal_over_realization_and_time(res):
    ds = res.to_xarray()
    assert dict(ds.sizes) == {"realization": 3, "time": 61}
    assert set(res.signals) <= set(ds.data_vars)
    for name in res.signals:
        assert ds[name].dims == ("realization", "time")
        np.testing.assert_array_equal(ds[name].to_numpy(), getattr(res, name))  # y_star broadcast
    assert ds["h"].dtype == bool
    np.testing.assert_array_equal(ds["seed"], [3, 8, 11])
    np.testing.assert_array_equal(ds["time"], res.t)
    np.testing.assert_array_equal(ds["k"], np.arange(61))
    np.testing.assert_array_equal(ds["bits"], res.bits)
    np.testing.assert_array_equal(ds["diverged_at"], res.diverged_at)
    np.testing.assert_array_equal(ds["diverged_time"], res.diverged_time)  # NaN: none diverged
    assert ds["diverged_time"].attrs["units"] == "the plant's time unit"
    assert ds["seed"].dims == ("realization",) and ds["k"].dims == ("time",)


def test_to_xarray_attributes_are_plain_and_carry_config_and_fingerprint(res):
    ds = res.to_xarray()
    assert all(isinstance(v, (str, int, float)) for v in ds.attrs.values())
    assert ds.attrs["fingerprint"] == res.fingerprint and len(res.fingerprint) == 64
    config = json.loads(ds.attrs["config"])
    assert config["controller"] == res.metadata["controller"]
    assert config["scenario"] == json.loads(json.dumps(res.metadata["scenario"]))
    assert config["seeds"] == [3, 8, 11]
    assert ds.attrs["controller"] == "IMFAPC" and ds.attrs["sample_time"] == 1.0


def test_to_xarray_writes_netcdf_and_reads_back(res, tmp_path):
    pytest.importorskip("scipy.io")
    ds = res.to_xarray()
    path = tmp_path / "run.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as back:
        for name in ("y", "u", "h", "phi"):
            np.testing.assert_array_equal(back[name].to_numpy(), ds[name].to_numpy())
        assert back.attrs["fingerprint"] == res.fingerprint
        assert json.loads(back.attrs["config"])["seeds"] == [3, 8, 11]


def test_time_is_in_the_plant_time_unit():
    plant = toolbox.plants.ControlSystemPlant(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1))
    scenario = toolbox.Scenario(plant, toolbox.plants.SquareWave(1.0, 20.0), steps=30)
    ds = toolbox.simulate(scenario, PID.paper(), seeds=1).to_xarray()
    np.testing.assert_allclose(ds["time"], 0.1 * np.arange(31), rtol=0, atol=0)
    assert ds.attrs["sample_time"] == 0.1 and ds["time"].attrs["sample_time"] == 0.1


def test_a_loaded_result_exports_its_recorded_fingerprint(res, tmp_path):
    back = Results.load(res.save(tmp_path / "run"))
    ds = back.to_xarray()
    assert ds.attrs["fingerprint"] == res.fingerprint
    np.testing.assert_array_equal(ds["y"], res.y)


def test_without_xarray_the_error_names_the_extra(res, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)  # makes `import xarray` raise ImportError
    with pytest.raises(ImportError, match=r'mfapc-toolbox\[xarray\]'):
        res.to_xarray()


def test_to_dataframe_is_long_one_row_per_realization_and_step(res):
    df = res.to_dataframe()
    assert list(df.columns[:4]) == ["controller", "seed", "k", "time"]
    assert set(res.signals) <= set(df.columns)
    assert len(df) == 3 * 61
    for i, seed in enumerate(res.seeds):
        rows = df[df["seed"] == seed]
        np.testing.assert_array_equal(rows["k"], np.arange(61))
        for name in res.signals:
            np.testing.assert_array_equal(rows[name].to_numpy(), getattr(res, name)[i])
    wide = df.pivot(index="seed", columns="k", values="u")
    np.testing.assert_array_equal(wide.to_numpy(), res.u)


def test_response_is_a_siso_python_control_response(res):
    r = res.response(1)
    assert isinstance(r, control.TimeResponseData) and r.issiso
    np.testing.assert_array_equal(r.time, res.t)
    np.testing.assert_array_equal(r.outputs, res.y[1])
    np.testing.assert_array_equal(r.inputs, res.u[1])
    assert r.output_labels == ["y"] and r.input_labels == ["u"] and "seed 8" in r.title
    np.testing.assert_array_equal(res.response(-1).outputs, res.y[2])


def test_response_with_extra_signals_plots_and_analyses(res):
    r = res.response(0, outputs=("y", "y_star"), inputs=("u",))
    assert r.outputs.shape == (2, 61) and r.output_labels == ["y", "y_star"]
    np.testing.assert_array_equal(r.outputs[1], res.y_star[0])
    plot = control.time_response_plot(r)
    assert plot.figure is not None
    matplotlib.pyplot.close(plot.figure)
    info = control.step_info(res.response(0).outputs, res.t)  # python-control's analysis on the same data
    assert info["Peak"] == pytest.approx(np.max(np.abs(res.y[0])))


@pytest.mark.parametrize("kwargs, match", [(dict(realization=3), "realization"), (dict(realization=1.0), "realization"),
                                           (dict(outputs=("nope",)), "outputs"), (dict(inputs=()), "inputs")])
def test_response_refuses_a_bad_index_or_signal(res, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        res.response(**kwargs)


def test_comparison_to_xarray_has_a_controller_dimension(cmp):
    ds = cmp.to_xarray()
    assert dict(ds.sizes) == {"controller": 2, "realization": 2, "time": 61}
    assert list(ds["controller"].to_numpy()) == ["IMFAPC", "PID"]
    for j, label in enumerate(("IMFAPC", "PID")):
        np.testing.assert_array_equal(ds["y"][j], cmp.results[label].y)
        np.testing.assert_array_equal(ds["bits"][j], cmp.results[label].bits)
        np.testing.assert_array_equal(ds["diverged_time"][j], cmp.results[label].diverged_time)
    assert np.isnan(ds["pid_integral"].sel(controller="IMFAPC")).all()
    np.testing.assert_array_equal(ds["pid_integral"].sel(controller="PID"), cmp.results["PID"].pid_integral)
    assert np.isnan(ds["phi"].sel(controller="PID")).all()
    assert ds["h"].dtype == bool  # recorded by both: its type is kept
    assert json.loads(ds.attrs["fingerprints"]) == {k: r.fingerprint for k, r in cmp.results.items()}
    assert set(json.loads(ds.attrs["config"])) == {"IMFAPC", "PID"}


def test_comparison_to_dataframe_stacks_the_controllers(cmp):
    df = cmp.to_dataframe()
    assert len(df) == 2 * 2 * 61
    assert list(pd.unique(df["controller"])) == ["IMFAPC", "PID"]
    pid = df[df["controller"] == "PID"]
    np.testing.assert_array_equal(pid["u"].to_numpy(), cmp.results["PID"].u.reshape(-1))
    assert pid["phi"].isna().all()


def test_a_comparison_without_results_cannot_export(scenario):
    cmp = toolbox.compare(scenario, [IMFAPC.paper()], seeds=1, keep_results=False)
    for method in (cmp.to_xarray, cmp.to_dataframe):
        with pytest.raises(ConfigurationError, match="keep_results"):
            method()


def test_a_run_with_channels_names_its_output_and_input_dimensions():
    from channel_parts import Integral, mimo_scenario

    res = toolbox.simulate(mimo_scenario(), toolbox.controllers.Controller(Integral()), seeds=[4, 9])
    ds = res.to_xarray()
    assert ds["y"].dims == ("realization", "time", "output") and ds["u"].dims == ("realization", "time", "input")
    assert ds["h"].dims == ("realization", "time", "output") and ds.sizes["output"] == 2
    np.testing.assert_array_equal(ds["y_star"].values[1], res.signals["y_star"])
    table = res.to_dataframe()
    np.testing.assert_array_equal(table["u[1]"].to_numpy().reshape(2, -1), res.u[:, :, 1])
    response = res.response(1, outputs=("y", "y_star"))
    assert response.output_labels == ["y[0]", "y[1]", "y_star[0]", "y_star[1]"]
    assert response.input_labels == ["u[0]", "u[1]"]
    np.testing.assert_array_equal(response.outputs[1], res.y[1, :, 1])
