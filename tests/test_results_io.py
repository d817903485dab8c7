"""Results files: names never collide, the format is versioned, and a bad file is named.

save("imfapc_h0.3") and save("imfapc_h0.5") write two files, not both imfapc_h0.npz; a
truncated, foreign or future-format file raises a ResultsFileError naming what is wrong,
not a raw BadZipFile/KeyError/JSONDecodeError; and a file with a truncated y is refused
when it is loaded, not later inside metrics().
"""

import dataclasses
import json
import zipfile

import numpy as np
import pytest

import toolbox
from toolbox.controllers import IMFAPC
from toolbox.errors import ParameterError, ResultsFileError
from toolbox.results import RESULTS_FORMAT, Results


@pytest.fixture(scope="module")
def run():

    return toolbox.simulate(dataclasses.replace(toolbox.scenarios.paper(), steps=40), IMFAPC.paper(), seeds=2)


@pytest.mark.parametrize("names, files", [
    (("imfapc_h0.3", "imfapc_h0.5"), ("imfapc_h0.3.npz", "imfapc_h0.5.npz")),
    (("run.v1", "run.v2"), ("run.v1.npz", "run.v2.npz")),
    (("run", "run.npz"), ("run.npz", "run.npz")),
])
def test_save_keeps_the_whole_name(tmp_path, run, names, files):
    paths = [run.save(tmp_path / n, overwrite=True) for n in names]  # "run" and "run.npz": the same file
    assert [p.name for p in paths] == list(files)
    for p in paths:
        assert Results.load(p).seeds.tolist() == [0, 1]


def test_save_over_an_existing_file_is_refused_unless_asked(tmp_path, run):
    path = run.save(tmp_path / "exists.npz")
    before = path.read_bytes()
    other = toolbox.simulate(dataclasses.replace(toolbox.scenarios.paper(), steps=40), IMFAPC.paper(), seeds=[5])
    for name in ("exists.npz", "exists"):  # also when ".npz" is appended
        with pytest.raises(ResultsFileError) as err:
            other.save(tmp_path / name)
        assert str(err.value) == f"{path}: exists; pass overwrite=True to replace it"
    assert path.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))
    assert other.save(path, overwrite=True) == path
    assert Results.load(path).seeds.tolist() == [5]
    with pytest.raises(ParameterError, match=r"invalid overwrite='yes': expected True or False"):
        other.save(tmp_path / "new", overwrite="yes")


def test_save_into_a_folder_name_is_an_error(tmp_path, run):
    (tmp_path / "x.npz").mkdir()
    with pytest.raises(ResultsFileError, match="is a folder"):
        run.save(tmp_path / "x")
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(ResultsFileError, match="cannot create its folder"):
        run.save(tmp_path / "a_file" / "r")


def test_the_file_carries_the_format_and_the_shapes(tmp_path, run):
    path = run.save(tmp_path / "r")
    with np.load(path) as f:
        header = json.loads(str(f["metadata"]))
    assert header["format"] == RESULTS_FORMAT and header["realizations"] == 2 and header["steps"] == 40
    assert header["metadata"]["fingerprint"] == run.fingerprint


def _rewrite(path, change):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    change(arrays)
    np.savez(path, **arrays)


def _header(arrays, **changes):
    header = json.loads(str(arrays["metadata"]))
    header.update(changes)
    arrays["metadata"] = np.array(json.dumps(header))


@pytest.mark.parametrize("damage, message", [
    ("truncate", "not a readable .npz results file"),
    ("not_a_zip", "not a readable .npz results file"),
    ("foreign", "not a toolbox results file"),
    ("bad_json", "header is not JSON"),
    ("future", "format 99 is newer than this toolbox reads"),
    ("short_y", "signal 'y' has shape (2, 20), expected (2, 41)"),
    ("missing_signal", "no array signal__u"),
    ("seeds_vs_bits", "bits has shape (3,), expected (2,)"),
    ("folder", "is a folder"),
    ("missing", "no such file"),
])
def test_a_bad_file_is_named_with_what_is_wrong(tmp_path, run, damage, message):
    path = run.save(tmp_path / "r")
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "not_a_zip":
        path.write_bytes(b"hello, not an archive")
    elif damage == "foreign":
        np.savez(path, x=np.arange(3))
    elif damage == "bad_json":
        _rewrite(path, lambda a: a.__setitem__("metadata", np.array("{not json")))
    elif damage == "future":
        _rewrite(path, lambda a: _header(a, format=99))
    elif damage == "short_y":
        _rewrite(path, lambda a: a.__setitem__("signal__y", a["signal__y"][:, :20]))
    elif damage == "missing_signal":
        _rewrite(path, lambda a: a.pop("signal__u"))
    elif damage == "seeds_vs_bits":
        _rewrite(path, lambda a: a.__setitem__("bits", np.ones(3)))
    elif damage == "folder":
        path.unlink()
        path.mkdir()
    else:
        path.unlink()
    with pytest.raises(ResultsFileError) as info:
        Results.load(path)
    assert message in str(info.value) and str(path) in str(info.value)


def test_a_file_of_the_first_format_still_loads(tmp_path, run):
    path = run.save(tmp_path / "old")

    def first_format(arrays):
        header = json.loads(str(arrays["metadata"]))
        arrays["metadata"] = np.array(json.dumps({k: header[k] for k in ("controller", "metadata", "signals")}))

    _rewrite(path, first_format)
    back = Results.load(path)
    np.testing.assert_array_equal(back.y, run.y)
    assert zipfile.is_zipfile(path)


def test_sample_time_scales_time_and_integrals(tmp_path):
    import control

    from toolbox.plants import Constant, ControlSystemPlant

    def res(dt):
        plant = ControlSystemPlant(control.tf([0.5], [1.0, -0.5], dt))
        return toolbox.simulate(toolbox.Scenario(plant=plant, reference=Constant(1.0), steps=30), IMFAPC(), seeds=1)

    one, tenth = res(True), res(0.1)
    np.testing.assert_array_equal(one.y, tenth.y)  # the same difference equation
    np.testing.assert_allclose(tenth.t, 0.1 * np.arange(31))
    assert one.dt == 1.0 and tenth.dt == 0.1
    m1, m2 = one.metrics().iloc[0], tenth.metrics().iloc[0]
    assert m2["iae"] == pytest.approx(0.1 * m1["iae"]) and m2["ise"] == pytest.approx(0.1 * m1["ise"])
    assert m2["itae"] == pytest.approx(0.01 * m1["itae"])
    assert m2["mae"] == m1["mae"]
    assert Results.load(tenth.save(tmp_path / "t")).dt == 0.1
