"""Results in xarray, pandas and python-control forms, on small results written by hand
(toolbox/export.py): the dimension names of every kind of signal, the coordinates and attributes
with their types, the long table's columns, the response's labels and index checks, a comparison's
missing signals and refused mixtures, and every message. No simulation runs here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from toolbox.errors import ConfigurationError, ParameterError
from toolbox.export import comparison_to_dataframe, comparison_to_xarray, config_json, results_to_xarray
from toolbox.results import Results

xr = pytest.importorskip("xarray")

B, T1, NY, NU = 2, 4, 2, 3  # realizations, steps + 1, output and input channels


def _siso(controller="L", seeds=(5, 7), fingerprint="abc", **signals):
    """A one-channel result: y = 10 b + k, u = -y, y* = k / 2, h alternating; ``signals`` added."""
    y = 10.0 * np.arange(B)[:, None] + np.arange(T1)
    base = {"y": y, "u": -y, "y_star": np.arange(T1) / 2, "h": (np.arange(T1) % 2 == 0)[None].repeat(B, 0)}
    meta = {"versions": {"toolbox": "1.2.3"}, "seeds": list(seeds)}
    if fingerprint is not None:
        meta["fingerprint"] = fingerprint
    return Results(controller, list(seeds), base | signals, [8.0, 9.0], [-1, 2], meta, dt=0.5)


def _channels():
    """Two outputs and three inputs, with a matrix record, an output-shaped record, a record of
    another length and a record of the input's length but not named as an input signal."""
    rng = np.random.default_rng(3)
    signals = {"y": rng.normal(size=(B, T1, NY)), "u": rng.normal(size=(B, T1, NU)),
               "y_star": rng.normal(size=(T1, NY)), "h": rng.random((B, T1, NY)) < 0.5,
               "phi": rng.normal(size=(B, T1, NY, NU)),
               "w": rng.normal(size=(B, T1, 4)), "v": rng.normal(size=(B, T1, NU)), "z": rng.normal(size=(B, T1, NY))}
    return Results("M", [1, 2], signals, [1.0, 2.0], [-1, -1], {}, dt=1.0)


def test_config_json_turns_numpy_values_into_numbers_and_lists_and_anything_else_into_its_text():
    """netCDF attributes hold strings: numpy scalars become numbers, arrays lists, other objects their str."""
    text = config_json({"a": np.float64(0.5), "b": np.arange(3), "c": Path("x/y"), "d": np.int64(2), "e": [1.5]})
    assert text == '{"a": 0.5, "b": [0, 1, 2], "c": "x/y", "d": 2, "e": [1.5]}'
    assert json.loads(config_json(np.bool_(True))) is True


def test_every_kind_of_signal_gets_its_dimension_names():
    """Output signals over ``output``, ``u`` over ``input``, a (ny, nu) record over both, any
    other channel axis ``<name>_axis<k>`` (also one of the outputs' or inputs' length that is not
    a standard signal of that kind)."""
    ds = results_to_xarray(_channels())
    dims = {name: ds[name].dims for name in ("y", "u", "y_star", "h", "phi", "w", "v", "z")}
    assert dims == {"y": ("realization", "time", "output"), "u": ("realization", "time", "input"),
                    "y_star": ("realization", "time", "output"), "h": ("realization", "time", "output"),
                    "phi": ("realization", "time", "output", "input"), "w": ("realization", "time", "w_axis2"),
                    "v": ("realization", "time", "v_axis2"), "z": ("realization", "time", "z_axis2")}
    res = _channels()
    np.testing.assert_array_equal(ds["y_star"].to_numpy(), np.broadcast_to(res.signals["y_star"], (B, T1, NY)))
    np.testing.assert_array_equal(ds["phi"].to_numpy(), res.signals["phi"])


def test_a_signal_of_higher_rank_names_each_axis_after_time():
    res = _siso(q=np.zeros((B, T1, 2, 5)), r=np.zeros((B, T1, 1, 1)))
    ds = results_to_xarray(res)
    assert ds["q"].dims == ("realization", "time", "q_axis2", "q_axis3")
    assert ds["r"].dims == ("realization", "time", "output", "input")  # (ny, nu) = (1, 1)


def test_a_signal_without_a_time_axis_is_refused_by_name():
    with pytest.raises(ParameterError) as err:
        results_to_xarray(_siso(bad=np.zeros(B)))
    assert str(err.value) == "invalid signal 'bad' shape=(2,): expected (realizations, steps + 1, ...)"


def test_the_dataset_coordinates_variables_and_attributes_of_one_result():
    """Seeds as int64 over realization, time k dt (float) and k (int64) over time with their
    attributes, each signal's long name (its own name for a law's record), bits and the
    divergence step over realization, and the plain attributes."""
    ds = results_to_xarray(_siso(phi=np.ones((B, T1)), rec=np.ones((B, T1))))
    assert ds["seed"].dtype == np.int64 and ds["seed"].dims == ("realization",)
    np.testing.assert_array_equal(ds["seed"], [5, 7])
    assert ds["time"].dtype == np.float64 and ds["k"].dtype == np.int64
    np.testing.assert_array_equal(ds["time"], [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(ds["k"], [0, 1, 2, 3])
    assert ds["k"].dims == ("time",)
    assert ds["time"].attrs == {"long_name": "time k * dt", "units": "the plant's time unit", "sample_time": 0.5}
    assert ds["k"].attrs == {"long_name": "step index"}
    assert ds["seed"].attrs == {"long_name": "seed of the realization"}
    names = {name: ds[name].attrs["long_name"] for name in ("y", "u", "y_star", "h", "phi", "rec")}
    assert names == {"y": "plant output y", "u": "applied input u", "y_star": "reference y*",
                     "h": "packet arrived (1) or lost (0)", "phi": "PPD estimate phi_hat", "rec": "rec"}
    np.testing.assert_array_equal(ds["bits"], [8.0, 9.0])
    np.testing.assert_array_equal(ds["diverged_at"], [-1, 2])
    assert ds["bits"].dims == ("realization",) and ds["diverged_at"].dims == ("realization",)
    assert ds["bits"].attrs == {"long_name": "bits per sample on the network"}
    assert ds["diverged_at"].attrs == {"long_name": "step at which the realization diverged (-1: never)"}
    assert ds.attrs == {"controller": "L", "sample_time": 0.5, "toolbox_version": "1.2.3", "fingerprint": "abc",
                        "config": '{"versions": {"toolbox": "1.2.3"}, "seeds": [5, 7], "fingerprint": "abc"}'}


def test_without_a_fingerprint_the_attributes_say_why():
    """netCDF has no None: ``fingerprint_error`` holds the recorded reason, or "not recorded";
    without recorded versions the toolbox version is empty."""
    res = _siso(fingerprint=None)
    res.metadata = {"fingerprint": None, "fingerprint_error": "a user class"}
    attrs = results_to_xarray(res).attrs
    assert "fingerprint" not in attrs and attrs["fingerprint_error"] == "a user class"
    assert attrs["toolbox_version"] == ""
    res.metadata = {}
    assert results_to_xarray(res).attrs["fingerprint_error"] == "not recorded"


def test_the_long_table_of_a_run_with_channels():
    """Index columns with their types, then one column per channel ``name[c]`` and per matrix
    element ``name[i,j]``, realization-major rows."""
    res = _channels()
    table = res.to_dataframe()
    assert list(table.columns[:4]) == ["controller", "seed", "k", "time"]
    assert table["seed"].dtype == np.int64 and table["k"].dtype == np.int64 and table["time"].dtype == np.float64
    assert table["controller"].tolist() == ["M"] * (B * T1)
    assert table["seed"].tolist() == [1] * T1 + [2] * T1 and table["k"].tolist() == [0, 1, 2, 3] * B
    assert [c for c in table.columns if c.startswith(("y[", "phi["))] == [
        "y[0]", "y[1]", "phi[0,0]", "phi[0,1]", "phi[0,2]", "phi[1,0]", "phi[1,1]", "phi[1,2]"]
    np.testing.assert_array_equal(table["phi[1,2]"].to_numpy(), res.signals["phi"][:, :, 1, 2].reshape(-1))
    np.testing.assert_array_equal(table["y_star[1]"].to_numpy(), np.tile(res.signals["y_star"][:, 1], B))


def test_the_response_of_a_run_with_channels_labels_each_row():
    res = _channels()
    r = res.response(-2, outputs="y", inputs=["u", "phi"])
    assert not r.issiso and r.sysname == "M" and r.title == "M, seed 1"
    assert r.output_labels == ["y[0]", "y[1]"]
    assert r.input_labels == ["u[0]", "u[1]", "u[2]"] + [f"phi[{i},{j}]" for i in range(NY) for j in range(NU)]
    np.testing.assert_array_equal(r.inputs[3 + 1], res.signals["phi"][0, :, 0, 1])
    np.testing.assert_array_equal(r.outputs[1], res.signals["y"][0, :, 1])


def test_a_siso_response_of_a_numpy_index():
    res = _siso()
    r = res.response(np.int64(1))
    assert r.issiso and r.title == "L, seed 7" and r.sysname == "L"
    np.testing.assert_array_equal(r.outputs, res.y[1])
    np.testing.assert_array_equal(r.time, [0.0, 0.5, 1.0, 1.5])
    two = res.response(0, outputs=("y", "y_star"))
    assert not two.issiso and two.output_labels == ["y", "y_star"] and two.outputs.shape == (2, T1)


@pytest.mark.parametrize("realization", [True, 2, -3, 1.0, "0"])
def test_the_response_refuses_anything_but_an_index_of_a_realization(realization):
    """The indexes are -B ... B - 1; a bool is not an index."""
    with pytest.raises(ParameterError) as err:
        _siso().response(realization)
    assert str(err.value) == (f"invalid realization={realization!r}: expected an index of one of the 2 "
                              "realizations, 0 ... 1")


@pytest.mark.parametrize("kwargs, message", [
    (dict(outputs=("y", "nope")), "invalid outputs=['y', 'nope']: expected a non-empty list of signal names: "
                                  "y, u, y_star, h"),
    (dict(inputs=()), "invalid inputs=[]: expected a non-empty list of signal names: y, u, y_star, h"),
    (dict(inputs="nope"), "invalid inputs=['nope']: expected a non-empty list of signal names: y, u, y_star, h"),
])
def test_the_response_names_the_signals_there_are(kwargs, message):
    with pytest.raises(ParameterError) as err:
        _siso().response(0, **kwargs)
    assert str(err.value) == message


def test_a_comparison_fills_a_missing_signal_with_nan_and_keeps_shared_types():
    """A record only one controller has is NaN (as floats) for the other; a boolean signal both
    have stays boolean; per-controller bits and divergence steps; the comparison's attributes."""
    a = _siso("A", fingerprint="fa", pid=np.full((B, T1), 3, dtype=np.int64))
    b = _siso("B", fingerprint=None)
    b.metadata["versions"] = {"toolbox": "9"}
    b.bits = np.array([1.0, 2.0])
    ds = comparison_to_xarray({"first": a, "second": b})
    assert ds["pid"].dims == ("controller", "realization", "time") and ds["pid"].dtype == np.float64
    np.testing.assert_array_equal(ds["pid"][0], np.full((B, T1), 3.0))
    assert np.isnan(ds["pid"][1]).all()
    assert ds["h"].dtype == bool and ds["y"].dtype == np.float64
    assert ds["pid"].attrs == {"long_name": "pid"} and ds["y"].attrs == {"long_name": "plant output y"}
    np.testing.assert_array_equal(ds["bits"], [[8.0, 9.0], [1.0, 2.0]])
    assert ds["bits"].dims == ("controller", "realization") and ds["diverged_at"].dims == ("controller", "realization")
    np.testing.assert_array_equal(ds["diverged_at"], [[-1, 2], [-1, 2]])
    assert ds["bits"].attrs == {"long_name": "bits per sample on the network"}
    assert ds["diverged_at"].attrs == {"long_name": "step at which the realization diverged (-1: never)"}
    assert ds["controller"].values.tolist() == ["first", "second"]
    assert ds["controller"].attrs == {"long_name": "controller label"}
    assert ds["k"].attrs == {"long_name": "step index"} and ds["time"].attrs["sample_time"] == 0.5
    assert ds.attrs == {
        "controllers": '["first", "second"]', "sample_time": 0.5, "toolbox_version": "1.2.3",
        "fingerprints": '{"first": "fa", "second": null}',
        "config": json.dumps({"first": a.metadata, "second": b.metadata})}


def test_a_comparison_of_channels_names_the_channel_dimensions():
    ds = comparison_to_xarray({"a": _channels(), "b": _channels()})
    assert ds["phi"].dims == ("controller", "realization", "time", "output", "input")
    assert ds["u"].dims == ("controller", "realization", "time", "input")


def test_a_comparison_keeps_an_integer_signal_all_controllers_have():
    ds = comparison_to_xarray({"a": _siso(n=np.ones((B, T1), dtype=np.int64)),
                               "b": _siso(n=np.zeros((B, T1), dtype=np.int64))})
    assert ds["n"].dtype == np.int64
    np.testing.assert_array_equal(ds["n"], [np.ones((B, T1)), np.zeros((B, T1))])


def test_a_comparison_long_table_is_each_controllers_table_in_turn():
    a, b = _siso("A", pid=np.full((B, T1), 3.0)), _siso("B")
    table = comparison_to_dataframe({"a": a, "b": b})
    assert list(table.index) == list(range(2 * B * T1))
    assert table["controller"].tolist() == ["A"] * (B * T1) + ["B"] * (B * T1)
    assert table["pid"].iloc[: B * T1].tolist() == [3.0] * (B * T1) and table["pid"].iloc[B * T1:].isna().all()


@pytest.mark.parametrize("export", [comparison_to_xarray, comparison_to_dataframe])
def test_a_comparison_refuses_results_of_other_realizations_or_none(export):
    """Nothing kept, other seeds, or other steps: each named."""
    with pytest.raises(ConfigurationError) as err:
        export({})
    assert str(err.value) == "this comparison kept no results (keep_results=False): nothing to export"
    message = ("controller 'b': other realizations or steps than 'A'; the controllers of one dataset share seeds "
               "and steps")
    for other in (_siso("B", seeds=(5, 8)), _siso("B", seeds=(7, 5))):
        with pytest.raises(ConfigurationError) as err:
            export({"a": _siso("A"), "b": other})
        assert str(err.value) == message
    short = _siso("B")
    short.signals = {k: v[..., :3] for k, v in short.signals.items()}
    with pytest.raises(ConfigurationError) as err:
        export({"a": _siso("A"), "b": short})
    assert str(err.value) == message


def test_a_comparison_refuses_a_signal_of_other_shapes():
    with pytest.raises(ConfigurationError) as err:
        comparison_to_xarray({"a": _siso(rec=np.zeros((B, T1))), "b": _siso(rec=np.zeros((B, T1, 2)))})
    assert str(err.value) == "signal 'rec' has different shapes across the controllers"


def test_the_response_rows_are_floats_even_for_the_arrival_flags():
    """python-control keeps the dtype it is handed: the rows are converted to floats first."""
    r = _siso().response(1, outputs=("h",), inputs=("h", "u"))
    assert r.outputs.dtype == np.float64 and r.inputs.dtype == np.float64
    assert np.ravel(r.outputs).tolist() == [1.0, 0.0, 1.0, 0.0] and r.inputs[0].tolist() == [1.0, 0.0, 1.0, 0.0]


def test_seeds_of_any_integer_type_become_int64_and_labels_objects():
    """A result built with 32-bit seeds exports 64-bit ones (the coordinate and the table's
    column); a comparison's controller labels are Python strings (an object coordinate)."""
    res = _siso(seeds=np.array([5, 7], dtype=np.uint32))
    assert res.seeds.dtype == np.uint32
    assert results_to_xarray(res)["seed"].dtype == np.int64
    assert res.to_dataframe()["seed"].dtype == np.int64
    ds = comparison_to_xarray({"first": res, "second": res})
    assert ds["controller"].dtype == object and ds["seed"].dtype == np.int64


def test_a_missing_complex_record_is_filled_with_nan_and_stays_complex():
    """The fill is NaN promoted with the record's own type (at least float): a complex record of
    one controller keeps its imaginary part, the other controller's entries are NaN."""
    ds = comparison_to_xarray({"a": _siso(z=np.full((B, T1), 1.0 + 2.0j)), "b": _siso()})
    assert ds["z"].dtype == np.complex128
    assert ds["z"].values[0, 0, 0] == 1.0 + 2.0j and np.isnan(ds["z"].values[1]).all()
