"""Results and their files, on results written by hand (toolbox/results.py,
toolbox/results_io.py): what the constructor and ``from_run`` keep, the signal views,
the metrics table of one channel and of several (its numbers worked by hand), the
fingerprint made on demand, the header a file carries, and every check of a file read
back, with its whole message. One closed loop of a few steps makes a real run where
the metadata need one.
"""

from __future__ import annotations

import dataclasses
import json
import re
import sys
import types

import numpy as np
import pytest

import toolbox
from toolbox import fingerprint as fingerprint_module
from toolbox import results as results_module
from toolbox.errors import FingerprintError, ParameterError, ResultsFileError
from toolbox.results import RESULTS_FORMAT, Results, package_versions
from toolbox.results_io import read_results, write_results


def _res(**kw):
    """Two realizations of three steps: y* = 1, y = (0, 0.5, 1, 2) and (0, 1, 1, 1), u = (0, 1, 3, 2)."""
    signals = {
        "y": np.array([[0.0, 0.5, 1.0, 2.0], [0.0, 1.0, 1.0, 1.0]]),
        "u": np.array([[0.0, 1.0, 3.0, 2.0], [0.0, 0.0, 0.0, 0.0]]),
        "y_star": np.ones(4),
        "h": np.array([[True, True, False, True], [True, True, True, True]]),
    }
    args = dict(controller="ctl", seeds=[4, 9], signals=signals, bits=[8, 6], diverged_at=[-1, 3],
                metadata={"scenario": {"kind": "S"}, "controller": {"kind": "C"}}, dt=0.5)
    args.update(kw)
    return Results(**args)


def _channels():
    """One realization, two outputs and two inputs, three steps; channel bits (3, 5)."""
    y = np.zeros((1, 4, 2))
    y[0, :, 0] = [0.0, 1.0, 2.0, 3.0]
    y[0, :, 1] = [0.0, 0.0, 2.0, 2.0]
    u = np.zeros((1, 4, 2))
    u[0, :, 0] = [0.0, 1.0, 0.0, 1.0]
    u[0, :, 1] = [0.0, 2.0, 2.0, 2.0]
    y_star = np.array([[1.0, 2.0]] * 4)
    return Results("mimo", [7], {"y": y, "u": u, "y_star": y_star}, [8], [-1], {}, channel_bits=[[3, 5]])


# --- construction and views ----------------------------------------------------------------

def test_the_constructor_keeps_typed_copies():
    """seeds as an array, bits and channel bits as floats, diverged_at as int64, dt as a float,
    the signals in a dict of its own; no fingerprint without what made the run."""
    signals = {"y": np.zeros((1, 3)), "u": np.zeros((1, 3)), "y_star": np.zeros(3)}
    r = Results("c", (5,), signals, [3], [2], {}, dt=2, channel_bits=[[1, 2]])
    signals["extra"] = np.zeros((1, 3))
    assert "extra" not in r.signals
    assert r.seeds.tolist() == [5] and r.bits.dtype == np.float64 and r.diverged_at.dtype == np.int64
    assert r.channel_bits.dtype == np.float64 and r.channel_bits.tolist() == [[1.0, 2.0]]
    assert type(r.dt) is float and r.dt == 2.0
    assert Results("c", [5], signals, [3], [2], {}).dt == 1.0
    assert Results("c", [5], signals, [3], [2], {}).channel_bits is None
    assert Results("c", [5], signals, [3], np.array([2], dtype=np.int32), {}).diverged_at.dtype == np.int64
    assert r.fingerprint is None


def test_signals_read_as_attributes_with_the_reference_broadcast():
    """A signal is an attribute; y_star is stored once and read (B, T + 1); an unknown name
    lists the signals; a results object without signals yet raises a plain AttributeError."""
    r = _res()
    assert r.y is r.signals["y"]
    assert r.y_star.shape == (2, 4) and (r.y_star == 1.0).all()
    with pytest.raises(AttributeError) as err:
        r.phi  # noqa: B018
    assert str(err.value) == "Results has no signal 'phi'; signals: y, u, y_star, h"
    empty = object.__new__(Results)
    with pytest.raises(AttributeError) as err:
        empty.y  # noqa: B018
    assert str(err.value) == "Results has no signal 'y'; signals: "


def test_the_time_axes_the_error_and_the_counts():
    """k = 0 ... T, t = k dt, e = y* - y, diverged where diverged_at >= 0, len the realizations,
    and the repr with the diverged count; one channel each."""
    r = _res()
    assert r.k.tolist() == [0, 1, 2, 3] and r.t.tolist() == [0.0, 0.5, 1.0, 1.5]
    np.testing.assert_array_equal(r.error, [[1.0, 0.5, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0]])
    assert r.diverged.tolist() == [False, True] and len(r) == 2
    assert repr(r) == "Results('ctl', realizations=2, steps=3, diverged=1)"
    assert (r.ny, r.nu) == (1, 1)
    assert Results("c", [1], {"y": np.zeros((1, 2)), "u": np.zeros((1, 2))}, [1], [0], {}).diverged.tolist() == [True]


def test_a_run_with_channels_counts_them():
    """ny and nu are the last axis of y and u with several channels."""
    r = _channels()
    assert (r.ny, r.nu) == (2, 2)
    u3 = Results("c", [1], {"y": np.zeros((1, 2)), "u": np.zeros((1, 2, 3))}, [1], [-1], {})
    assert (u3.ny, u3.nu) == (1, 3)


def test_the_repr_of_a_run_with_channels_counts_realizations_and_steps():
    """The repr reads the realizations and steps from the first two axes of y, whatever follows."""
    assert repr(_channels()) == "Results('mimo', realizations=1, steps=3, diverged=0)"


def test_config_is_the_scenario_and_controller_of_the_metadata():
    """config() reads the two entries, None where missing."""
    assert _res().config() == {"scenario": {"kind": "S"}, "controller": {"kind": "C"}}
    assert _res(metadata={}).config() == {"scenario": None, "controller": None}


# --- metrics -----------------------------------------------------------------------------

def test_the_metrics_of_one_channel_by_hand():
    """Over k = 1 ... 3 with dt = 0.5: row 0 has e = (0.5, 0, -1), row 1 e = (0, 0, 0); tv_u of
    (0, 1, 3, 2) is 1 + 2 + 1; the controller, seed, diverged and diverged_at columns."""
    m = _res().metrics()
    assert m["controller"].tolist() == ["ctl", "ctl"] and m["seed"].tolist() == [4, 9]
    row = m.iloc[0]
    assert row["mean_error"] == pytest.approx(-0.5 / 3) and row["mae"] == pytest.approx(0.5)
    assert row["iae"] == pytest.approx(1.5 * 0.5) and row["ise"] == pytest.approx(1.25 * 0.5)
    assert row["itae"] == pytest.approx((0.5 * 0.5 + 1.5 * 1.0) * 0.5)
    assert row["max_abs_error"] == 1.0 and row["tv_u"] == 4.0 and row["bits"] == 8.0
    assert m["diverged"].tolist() == [False, True] and m["diverged_at"].tolist() == [-1, 3]
    assert m.iloc[1]["mae"] == 0.0 and m.iloc[1]["bits"] == 6.0
    assert list(m.columns[:2]) == ["controller", "seed"] and "channel" not in m.columns


def test_the_metrics_of_a_run_with_channels_by_hand():
    """One row per channel and one for all: output 0's e = (0, -1, -2), output 1's (2, 0, 0);
    input 0's tv 3, input 1's 2; the channel bits per channel and summed."""
    m = _channels().metrics()
    assert m["channel"].tolist() == ["0", "1", "all"] and m["seed"].tolist() == [7, 7, 7]
    assert m["controller"].tolist() == ["mimo"] * 3
    np.testing.assert_allclose(m["mae"], [1.0, 2 / 3, 5 / 6], rtol=1e-15)
    np.testing.assert_allclose(m["mean_error"], [-1.0, 2 / 3, -1 / 6], rtol=1e-15)
    np.testing.assert_allclose(m["max_abs_error"], [2.0, 2.0, 2.0])
    np.testing.assert_allclose(m["tv_u"], [3.0, 2.0, 5.0])
    np.testing.assert_allclose(m["bits"], [3.0, 5.0, 8.0])
    assert m["diverged"].tolist() == [False] * 3 and m["diverged_at"].tolist() == [-1] * 3
    assert list(m.columns[:3]) == ["controller", "seed", "channel"]
    r = _channels()
    r.dt = 0.5  # the integrals are sums times dt, per channel and overall
    np.testing.assert_allclose(r.metrics()["iae"], [1.5, 1.0, 2.5], rtol=1e-15)


def test_a_run_with_channels_but_no_channel_bits_gives_its_bits_to_every_channel():
    """Without channel bits (a file of the first format) the run's bits stand for channel 0's."""
    r = _channels()
    r.channel_bits = None
    m = r.metrics()
    np.testing.assert_allclose(m["bits"], [8.0, np.nan, 8.0])


def test_a_run_with_one_output_and_several_inputs_has_channel_rows():
    """ny = 1, nu = 2: y and y* gain a channel axis; rows 0, 1 and all (output 1 is NaN); e = (1, 0)."""
    y = np.array([[0.0, 1.0, 2.0]])
    u = np.zeros((1, 3, 2))
    u[0, :, 1] = [0.0, 1.0, -1.0]
    r = Results("c", [1, 2][:1], {"y": y, "u": u, "y_star": np.full(3, 2.0)}, [4], [2], {})
    m = r.metrics()
    assert m["channel"].tolist() == ["0", "1", "all"]
    np.testing.assert_allclose(m["mae"], [0.5, np.nan, 0.5])
    np.testing.assert_allclose(m["tv_u"], [0.0, 3.0, 3.0])
    assert m["diverged"].tolist() == [True] * 3 and m["diverged_at"].tolist() == [2] * 3


def test_two_realizations_with_channels_repeat_seeds_and_tile_channels():
    """Rows run through the channels of the first realization, then of the next."""
    r = _channels()
    r2 = Results("m", [1, 2], {k: np.concatenate([v, v]) if k != "y_star" else v for k, v in r.signals.items()},
                 [8, 8], [-1, 5], {}, channel_bits=[[3, 5], [1, 1]])
    m = r2.metrics()
    assert m["seed"].tolist() == [1, 1, 1, 2, 2, 2]
    assert m["channel"].tolist() == ["0", "1", "all"] * 2
    assert m["diverged_at"].tolist() == [-1, -1, -1, 5, 5, 5]
    np.testing.assert_allclose(m["bits"], [3, 5, 8, 1, 1, 2])


# --- a real run: from_run and the fingerprint --------------------------------------------------

@pytest.fixture(scope="module")
def short():
    sc = dataclasses.replace(toolbox.scenarios.paper(), steps=8)
    return sc, toolbox.simulate(sc, toolbox.controllers.IMFAPC.paper(), seeds=[2, 6])


def test_from_run_keeps_the_configuration_seeds_sample_time_and_versions(short):
    """The metadata of a fresh run: plain data of the controller and scenario, the seeds as ints,
    the sample time, the versions and the creation time in UTC to the second."""
    sc, r = short
    meta = r.metadata
    assert meta["controller"] == toolbox.serialization.to_dict(toolbox.controllers.IMFAPC.paper())
    assert meta["scenario"] == toolbox.serialization.to_dict(sc)
    assert meta["seeds"] == [2, 6] and all(type(s) is int for s in meta["seeds"])
    assert meta["sample_time"] == 1.0 and r.dt == 1.0
    assert meta["versions"] == package_versions()
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", meta["created"])
    assert r.controller == "IMFAPC"
    assert r.phi.shape == (2, 9) and r.y.flags.c_contiguous and r.phi.flags.c_contiguous
    assert r.y_star.shape == (2, 9) and r.signals["y_star"].shape == (9,)


def test_the_fingerprint_of_a_fresh_run_is_made_once_on_demand(short, monkeypatch):
    """The fingerprint is that of the scenario, controller and seeds, written into the metadata
    the first time it is read (not again)."""
    sc, _ = short
    r = toolbox.simulate(sc, toolbox.controllers.IMFAPC.paper(), seeds=[2, 6])
    assert "fingerprint" not in r.metadata
    want = fingerprint_module.fingerprint({"scenario": sc, "controller": toolbox.controllers.IMFAPC.paper(),
                                            "seeds": [2, 6]})
    assert r.fingerprint == want and r.metadata["fingerprint"] == want

    def fail(_):
        raise AssertionError("made twice")

    monkeypatch.setattr(fingerprint_module, "fingerprint", fail)
    assert r.fingerprint == want


def test_a_run_that_cannot_be_fingerprinted_says_why(short, monkeypatch):
    """A FingerprintError leaves the fingerprint None and its message in the metadata."""
    sc, _ = short
    r = toolbox.simulate(sc, toolbox.controllers.IMFAPC.paper(), seeds=[2])

    def fail(_):
        raise FingerprintError("a lambda")

    monkeypatch.setattr(fingerprint_module, "fingerprint", fail)
    assert r.fingerprint is None
    assert r.metadata["fingerprint"] is None and r.metadata["fingerprint_error"] == "a lambda"


def test_package_versions_are_a_fresh_copy_with_every_package(monkeypatch):
    """python, the toolbox and each package a result depends on; a copy the caller may change;
    a package that is not installed says so."""
    v = package_versions()
    assert set(v) == {"python", "toolbox", "numpy", "scipy", "pandas", "control", "casadi", "cvxpy", "matplotlib"}
    assert v["toolbox"] == toolbox.__version__ and v["numpy"] == np.__version__
    v["numpy"] = "changed"
    assert package_versions()["numpy"] == np.__version__
    real = results_module._md.version

    def version(name):
        if name == "casadi":
            raise results_module._md.PackageNotFoundError(name)
        return real(name)

    results_module._read_versions.cache_clear()
    try:
        monkeypatch.setattr(results_module._md, "version", version)
        assert package_versions()["casadi"] == "not installed"
    finally:
        results_module._read_versions.cache_clear()
    monkeypatch.undo()
    assert package_versions()["casadi"] != "not installed"


# --- other forms -------------------------------------------------------------------------------

def test_the_other_forms_hand_over_the_results_and_the_arguments(monkeypatch):
    """to_xarray, to_dataframe and response call toolbox.export with the results (and the
    realization and signals asked for, or the defaults), and return what it returns."""
    import toolbox.export

    calls = []
    for name in ("results_to_xarray", "results_to_dataframe", "results_response"):
        monkeypatch.setattr(toolbox.export, name, lambda *args, _n=name: calls.append((_n, args)) or _n)
    r = _res()
    assert r.to_xarray() == "results_to_xarray" and r.to_dataframe() == "results_to_dataframe"
    assert r.response(1, outputs=("y", "y_star"), inputs=("h",)) == "results_response"
    r.response()
    assert calls == [("results_to_xarray", (r,)), ("results_to_dataframe", (r,)),
                     ("results_response", (r, 1, ("y", "y_star"), ("h",))),
                     ("results_response", (r, 0, ("y",), ("u",)))]


def test_plot_hands_over_the_realization_signals_and_axes(monkeypatch):
    """plot calls toolbox.plotting.plot_results with its arguments (defaults: realization 0,
    y_star, y, y_compensated and u, new axes)."""
    calls = []
    fake = types.ModuleType("toolbox.plotting")  # matplotlib is not imported for this
    fake.plot_results = lambda res, **kw: calls.append((res, kw)) or "fig"
    monkeypatch.setitem(sys.modules, "toolbox.plotting", fake)
    r = _res()
    assert r.plot() == "fig"
    r.plot(1, signals=("y",), axes="ax")
    assert calls == [(r, dict(realization=0, signals=("y_star", "y", "y_compensated", "u"), axes=None)),
                     (r, dict(realization=1, signals=("y",), axes="ax"))]


# --- files: writing --------------------------------------------------------------------------

def test_a_saved_file_carries_the_header_and_every_array(tmp_path):
    """The header: format, controller, metadata (with the fingerprint), the signal names, the
    realizations, steps and sample time; the arrays: each signal, seeds, bits, diverged_at."""
    r = _res()
    path = r.save(tmp_path / "r")
    assert path == tmp_path / "r.npz"
    with np.load(path) as f:
        header = json.loads(str(f["metadata"]))
        names = set(f.files)
        np.testing.assert_array_equal(f["signal__y"], r.y)
        np.testing.assert_array_equal(f["bits"], [8.0, 6.0])
    assert header == {"format": RESULTS_FORMAT, "controller": "ctl", "metadata": r.metadata,
                      "signals": ["y", "u", "y_star", "h"], "realizations": 2, "steps": 3, "sample_time": 0.5}
    assert "fingerprint" not in header["metadata"]  # results made by hand: nothing to fingerprint
    assert names == {"metadata", "seeds", "bits", "diverged_at", "signal__y", "signal__u", "signal__y_star",
                     "signal__h"}


def test_a_file_keeps_channel_bits_and_loads_back_the_same(tmp_path):
    """A run with channels writes its channel bits; load gives back every array, the sample time
    and the controller."""
    r = _channels()
    back = Results.load(r.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(back.channel_bits, [[3.0, 5.0]])
    np.testing.assert_array_equal(back.y, r.y)
    assert back.controller == "mimo" and back.dt == 1.0 and back.seeds.tolist() == [7]
    r1 = _res()
    back = Results.load(r1.save(tmp_path / "one"))
    assert back.channel_bits is None and back.dt == 0.5
    np.testing.assert_array_equal(back.h, r1.h)
    np.testing.assert_array_equal(back.diverged_at, [-1, 3])


def test_the_sample_time_is_read_from_the_header_then_the_metadata_then_one(tmp_path):
    """A header without a sample time takes the metadata's, and without either 1."""
    path = _res(metadata={"sample_time": 0.25}).save(tmp_path / "r")
    _rewrite(path, lambda a: _header(a, drop=("sample_time",)))
    assert Results.load(path).dt == 0.25
    path = _res(metadata={}).save(tmp_path / "s")
    _rewrite(path, lambda a: _header(a, drop=("sample_time",)))
    assert Results.load(path).dt == 1.0


def test_write_results_appends_npz_replaces_only_when_asked_and_leaves_no_temporary_file(tmp_path):
    """A name keeps every part and gains .npz; an existing file is refused naming the keyword;
    overwrite must be a bool; nothing but the file is left in the folder."""
    head = {"a": 1}
    p = write_results(tmp_path / "sub" / "x.y", head, seeds=np.arange(2))
    assert p == tmp_path / "sub" / "x.y.npz" and sorted(q.name for q in p.parent.iterdir()) == ["x.y.npz"]
    with pytest.raises(ResultsFileError) as err:
        write_results(p, head)
    assert str(err.value) == f"{p}: exists; pass overwrite=True to replace it"
    assert write_results(p, {"b": 2}, overwrite=True) == p
    with np.load(p) as f:
        assert json.loads(str(f["metadata"])) == {"b": 2} and "seeds" not in f.files
    with pytest.raises(ParameterError) as err:
        write_results(p, head, overwrite=1)
    assert str(err.value) == "invalid overwrite=1: expected True or False"
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(ResultsFileError) as err:
        write_results(tmp_path / "d", head)
    assert str(err.value) == f"{tmp_path / 'd.npz'}: is a folder; give a file name"
    assert sorted(q.name for q in p.parent.iterdir()) == ["x.y.npz"]


def test_a_folder_that_cannot_be_made_is_named(tmp_path):
    """A parent that is a file: the error names the path and the reason."""
    (tmp_path / "f").write_text("x")
    with pytest.raises(ResultsFileError) as err:
        write_results(tmp_path / "f" / "r", {})
    assert str(err.value) == f"{tmp_path / 'f' / 'r.npz'}: cannot create its folder (File exists)"


def test_a_write_that_fails_part_way_leaves_no_file(tmp_path):
    """An error while writing removes the temporary file and writes nothing."""
    class _Bad:
        def __array__(self, *a, **k):
            raise RuntimeError("no")

    with pytest.raises(RuntimeError):
        write_results(tmp_path / "r", {}, x=_Bad())
    assert list(tmp_path.iterdir()) == []


# --- files: reading -----------------------------------------------------------------------

def _rewrite(path, change):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    change(arrays)
    np.savez(path, **arrays)


def _header(arrays, drop=(), **changes):
    header = json.loads(str(arrays["metadata"]))
    header.update(changes)
    for k in drop:
        header.pop(k, None)
    arrays["metadata"] = np.array(json.dumps(header))


def _set(name, value):
    return lambda a: a.__setitem__(name, value)


@pytest.mark.parametrize("change, message", [
    (lambda a: _header(a, format=0), "unknown results format 0"),
    (lambda a: _header(a, format=True), "unknown results format True"),
    (lambda a: _header(a, format="2"), "unknown results format '2'"),
    (lambda a: _header(a, format=RESULTS_FORMAT + 1),
     f"results format {RESULTS_FORMAT + 1} is newer than this toolbox reads ({RESULTS_FORMAT}); read it with a "
     "newer toolbox"),
    (lambda a: _header(a, signals="y"), "the header's signal list is malformed"),
    (lambda a: _header(a, signals=["y", 3]), "the header's signal list is malformed"),
    (lambda a: _header(a, metadata=[1]), "the header's metadata is not a table"),
    (lambda a: _header(a, drop=("controller",)),
     "not a toolbox results file (its header lacks controller, metadata, signals)"),
    (lambda a: _header(a, drop=("metadata",)),
     "not a toolbox results file (its header lacks controller, metadata, signals)"),
    (lambda a: _header(a, drop=("signals",)),
     "not a toolbox results file (its header lacks controller, metadata, signals)"),
    (_set("metadata", np.array("[1, 2]")), "not a toolbox results file (its header lacks controller, metadata, "
                                           "signals)"),
    (_set("metadata", np.array("{x")), None),
    (lambda a: a.pop("metadata"), "not a toolbox results file (an .npz archive without its header)"),
    (lambda a: a.pop("seeds"), "incomplete: no array seeds"),
    (lambda a: (a.pop("bits"), a.pop("diverged_at")), "incomplete: no array bits, diverged_at"),
    (lambda a: (a.pop("signal__h"), a.pop("seeds")), "incomplete: no array seeds, signal__h"),
    (_set("seeds", np.zeros((2, 1), dtype=int)), "seeds have shape (2, 1), expected (B,) with B >= 1"),
    (_set("seeds", np.zeros(0, dtype=int)), "seeds have shape (0,), expected (B,) with B >= 1"),
    (lambda a: _header(a, realizations=3), "2 seeds, but the header says 3 realizations"),
    (_set("bits", np.ones(3)), "bits has shape (3,), expected (2,)"),
    (_set("diverged_at", np.ones((2, 1), dtype=int)), "diverged_at has shape (2, 1), expected (2,)"),
    (_set("signal__u", np.zeros((2, 3))),
     "signal 'u' has shape (2, 3), expected (2, 4) (2 realizations of 3 steps) before any channel axes"),
    (_set("signal__u", np.zeros((1, 4))),
     "signal 'u' has shape (1, 4), expected (2, 4) (2 realizations of 3 steps) before any channel axes"),
    (_set("signal__y_star", np.zeros(3)),
     "signal 'y_star' has shape (3,), expected (4,) (2 realizations of 3 steps) before any channel axes"),
])
def test_each_check_of_a_file_names_the_file_and_what_is_wrong(tmp_path, change, message):
    """Every check of read_results with its whole message after the file's path."""
    path = _res().save(tmp_path / "r")
    _rewrite(path, change)
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    if message is None:
        assert str(err.value).startswith(f"{path}: the header is not JSON (")
    else:
        assert str(err.value) == f"{path}: {message}"


def test_a_file_without_steps_in_its_header_reads_them_from_y(tmp_path):
    """The first layout has no steps: the length of y decides, and a short signal is still caught."""
    path = _res().save(tmp_path / "r")
    _rewrite(path, lambda a: (_header(a, drop=("steps", "realizations")), a.__setitem__("signal__u", np.zeros((2, 3)))))
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    assert str(err.value) == (f"{path}: signal 'u' has shape (2, 3), expected (2, 4) (2 realizations of 3 steps) "
                              "before any channel axes")


def test_a_file_without_steps_or_a_two_dimensional_y_cannot_say_the_steps(tmp_path):
    """Without steps in the header and with a y of one axis the expected length is unknown ('?')."""
    path = _res().save(tmp_path / "r")
    _rewrite(path, lambda a: (_header(a, drop=("steps",)), a.__setitem__("signal__y", np.zeros(2))))
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    assert str(err.value) == (f"{path}: signal 'y' has shape (2,), expected (2, None) (2 realizations of ? steps) "
                              "before any channel axes")


@pytest.mark.parametrize("drop", ["y", "u"])
def test_a_file_without_y_or_u_is_incomplete(tmp_path, drop):
    """y and u must be among the signals (metrics need both)."""
    path = _res().save(tmp_path / "r")

    def change(a):
        a.pop(f"signal__{drop}")
        _header(a, signals=[s for s in ("y", "u", "y_star", "h") if s != drop])

    _rewrite(path, change)
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    assert str(err.value) == f"{path}: incomplete: no signal {drop!r}"


def test_channel_bits_of_the_wrong_shape_are_refused(tmp_path):
    """Channel bits must be (B, ny): (B,) for a single-output run, here (1, 2)."""
    path = _channels().save(tmp_path / "m")
    _rewrite(path, _set("channel_bits", np.ones((1, 3))))
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    assert str(err.value) == f"{path}: channel_bits has shape (1, 3), expected (1, 2)"
    path = _res().save(tmp_path / "r")
    _rewrite(path, _set("channel_bits", np.ones((2, 2))))
    with pytest.raises(ResultsFileError) as err:
        Results.load(path)
    assert str(err.value) == f"{path}: channel_bits has shape (2, 2), expected (2, 1)"


def test_a_file_of_the_first_format_has_no_format_number(tmp_path):
    """No format entry reads as format 1, and loads."""
    path = _res().save(tmp_path / "r")
    _rewrite(path, lambda a: _header(a, drop=("format",)))
    signals, seeds, bits, diverged_at, header, channel_bits = read_results(path, RESULTS_FORMAT, ("y_star",))
    assert "format" not in header and seeds.tolist() == [4, 9] and channel_bits is None
    assert list(signals) == ["y", "u", "y_star", "h"]
    np.testing.assert_array_equal(bits, [8.0, 6.0])
    np.testing.assert_array_equal(diverged_at, [-1, 3])
    assert read_results(path, 1, ("y_star",))[1].tolist() == [4, 9]  # format 1: read by a reader of format 1


def test_the_newest_format_is_the_readers_bound(tmp_path):
    """A file of the newest format loads; read with a reader one format older it is refused."""
    path = _res().save(tmp_path / "r")
    read_results(path, RESULTS_FORMAT, ("y_star",))
    with pytest.raises(ResultsFileError) as err:
        read_results(path, RESULTS_FORMAT - 1, ("y_star",))
    assert str(err.value) == (f"{path}: results format {RESULTS_FORMAT} is newer than this toolbox reads "
                              f"({RESULTS_FORMAT - 1}); read it with a newer toolbox")


def test_a_missing_file_a_folder_and_a_damaged_archive_are_named(tmp_path):
    """The messages of the file-level checks."""
    with pytest.raises(ResultsFileError) as err:
        Results.load(tmp_path / "none.npz")
    assert str(err.value) == f"{tmp_path / 'none.npz'}: no such file"
    with pytest.raises(ResultsFileError) as err:
        Results.load(tmp_path)
    assert str(err.value) == f"{tmp_path}: is a folder, not a results file"
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ResultsFileError) as err:
        Results.load(bad)
    assert str(err.value).startswith(f"{bad}: not a readable .npz results file (truncated or damaged?): ValueError: ")


def test_a_file_is_written_beside_its_path_and_into_new_folders(tmp_path, monkeypatch):
    """The temporary file is made in the target's folder (one rename, on one file system), with the
    file's name in its own, and missing folders are made at any depth."""
    import tempfile

    made = []
    real = tempfile.mkstemp

    def mkstemp(**kw):
        made.append(kw)
        return real(**kw)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    p = write_results(tmp_path / "a" / "b" / "r", {})
    assert p.exists() and made == [dict(dir=tmp_path / "a" / "b", prefix=".r.npz.", suffix=".tmp")]
