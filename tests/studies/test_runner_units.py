"""The backends and the study runner, piece by piece.

No worker process and no Dask cluster is started here: joblib's ``Parallel`` and Dask's
``Client``, ``LocalCluster`` and ``as_completed`` are stand-ins that record how they are
called and run the tasks in this process (the real pools and clusters are exercised by
``tests/studies/test_backends.py``). The runner's tests run studies of a few seeds and 30
steps, or call its helpers on hand-made rows.
"""

import dataclasses
import logging
import os
import pickle
import socket
import sys
import threading
import time
import types
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import toolbox
import toolbox.studies.backends as backends
import toolbox.studies.runner as runner
from toolbox.controllers import IMFAPC, MFAC
from toolbox.errors import ConfigurationError, ParameterError, StoreError
from toolbox.network import BernoulliDoS
from toolbox.studies import Study, StudyEntry, run_study
from toolbox.studies.backends import check_scheduler, run_tasks
from toolbox.studies.paper import paper_runs as _paper_runs
from toolbox.studies.store import ResultStore

pytestmark = pytest.mark.filterwarnings("ignore::toolbox.errors.TheoremConditionWarning")


def _double(x):
    return 2 * x


# -- run_tasks ----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(backend="threads"), "invalid backend='threads': expected one of 'serial', 'joblib', 'dask'"),
        (dict(workers=0), "invalid workers=0: expected an integer >= 1"),
        (dict(workers=1.5), "invalid workers=1.5: expected an integer >= 1"),
        (dict(scheduler="tcp://h:1"), "invalid scheduler='tcp://h:1': expected only with backend='dask'"),
        (dict(backend="joblib", scheduler="tcp://h:1"),
         "invalid scheduler='tcp://h:1': expected only with backend='dask'"),
        (dict(backend="dask", scheduler=5),
         "invalid scheduler=5: expected a scheduler address (str) or a distributed.Client"),
    ],
)
def test_run_tasks_refuses_bad_arguments_with_the_whole_message(kw, message):
    """Each argument check, failed on its own, before any task runs."""
    with pytest.raises(ParameterError) as info:
        run_tasks(_double, [1], **kw)
    assert str(info.value) == message


def test_the_serial_backend_yields_each_result_with_its_index_in_order():
    """Serially, results come in task order, each with its index."""
    assert list(run_tasks(_double, [3, 1, 2])) == [(0, 6), (1, 2), (2, 4)]
    assert list(run_tasks(_double, [])) == []


def test_no_tasks_start_no_pool(monkeypatch):
    """Without tasks, a parallel backend runs nothing (no pool, no cluster)."""
    monkeypatch.setattr(backends, "_joblib", lambda *a: pytest.fail("a pool was started"))
    monkeypatch.setattr(backends, "_dask", lambda *a: pytest.fail("a cluster was started"))
    assert list(run_tasks(_double, [], backend="joblib")) == []
    assert list(run_tasks(_double, (), backend="dask")) == []


def test_parallel_backends_get_the_function_tasks_and_workers(monkeypatch):
    """joblib gets the function, the tasks and the workers (2 by default); Dask also the
    scheduler. Without imported plugins the tasks go as they are."""
    calls = []
    monkeypatch.setattr(backends, "_joblib", lambda *a: calls.append(("joblib", *a)) or iter(()))
    monkeypatch.setattr(backends, "_dask", lambda *a: calls.append(("dask", *a)) or iter(()))
    monkeypatch.setattr(backends, "imported_plugins", lambda: [])
    run_tasks(_double, [1, 2], backend="joblib")
    run_tasks(_double, [1], backend="joblib", workers=3)
    run_tasks(_double, [1], backend="dask")
    run_tasks(_double, [1], backend="dask", workers=4, scheduler="tcp://h:1")
    assert calls == [("joblib", _double, [1, 2], 2), ("joblib", _double, [1], 3),
                     ("dask", _double, [1], 2, None), ("dask", _double, [1], 4, "tcp://h:1")]


def test_with_plugins_the_tasks_travel_pickled_and_workers_import_first(monkeypatch):
    """With modules given to ``--import``, each task is cloudpickled and the function
    becomes one that loads those modules, then unpickles the task and runs it."""
    calls = []
    loaded = []
    monkeypatch.setattr(backends, "_joblib", lambda *a: calls.append(a) or iter(()))
    monkeypatch.setattr(backends, "imported_plugins", lambda: ["my_parts"])
    monkeypatch.setattr(backends, "load_plugins", lambda plugins: loaded.append(list(plugins)))
    run_tasks(_double, [5, 7], backend="joblib", workers=1)
    (fn, tasks, workers), = calls
    assert workers == 1 and all(isinstance(t, bytes) for t in tasks)
    assert [pickle.loads(t) for t in tasks] == [5, 7]
    assert fn.func is backends._with_plugins and fn.args == (_double, ["my_parts"])
    assert fn(tasks[1]) == 14 and loaded == [["my_parts"]]


def test_a_worker_task_starts_the_parent_watch_and_returns_its_index(monkeypatch):
    """``_indexed`` starts the watch, then returns the index beside the result."""
    watched = []
    monkeypatch.setattr(backends, "_watch_parent", lambda: watched.append(True))
    assert backends._indexed(_double, 4, 3) == (4, 6)
    assert watched == [True]


def test_the_parent_watch_starts_one_daemon_thread_that_exits_when_the_parent_changes(monkeypatch):
    """One named daemon thread per process; it sleeps ``period`` between looks and exits
    the process with status 1 as soon as the parent process id changes."""
    started = []

    class Thread:
        def __init__(self, target, name, daemon):
            self.target, self.name, self.daemon = target, name, daemon

        def start(self):
            started.append(self)

    monkeypatch.setattr(threading, "Thread", Thread)
    monkeypatch.setattr(backends, "_watching", False)
    parents = iter([10, 10, 10, 99])
    monkeypatch.setattr(os, "getppid", lambda: next(parents))
    backends._watch_parent(period=0.25)
    backends._watch_parent(period=0.25)
    assert len(started) == 1 and backends._watching
    assert started[0].name == "toolbox-parent-watch" and started[0].daemon is True
    sleeps = []

    class Exit(Exception):
        pass

    def exit_(code):
        raise Exit(code)

    monkeypatch.setattr(time, "sleep", sleeps.append)
    monkeypatch.setattr(os, "_exit", exit_)
    with pytest.raises(Exit) as info:
        started[0].target()
    assert info.value.args == (1,) and sleeps == [0.25, 0.25, 0.25]


def test_the_parent_watch_looks_every_half_second_by_default(monkeypatch):
    """The default period is half a second."""
    started = []

    class Thread:
        def __init__(self, target, name, daemon):
            started.append(target)

        def start(self):
            pass

    monkeypatch.setattr(threading, "Thread", Thread)
    monkeypatch.setattr(backends, "_watching", False)
    parents = iter([1, 2])
    monkeypatch.setattr(os, "getppid", lambda: next(parents))
    backends._watch_parent()
    sleeps = []
    monkeypatch.setattr(time, "sleep", sleeps.append)
    monkeypatch.setattr(os, "_exit", lambda code: (_ for _ in ()).throw(SystemExit(code)))
    with pytest.raises(SystemExit):
        started[0]()
    assert sleeps == [0.5]


# -- the scheduler address -----------------------------------------------------------------------------------------

def test_a_scheduler_address_is_checked_by_connecting_to_it(monkeypatch):
    """A TCP address is accepted when its port accepts a connection (within ``timeout``),
    and returned as given; other transports are left to Dask."""
    pytest.importorskip("distributed")  # its address parser
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)  # the connections are never accepted: room for all of them
    try:
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        assert check_scheduler(address) == address
        asked = []
        real = socket.create_connection

        def connect(hp, timeout):
            asked.append((hp, timeout))
            return real(hp, 2.0)

        monkeypatch.setattr(socket, "create_connection", connect)
        check_scheduler(address, timeout=1.5)
        check_scheduler(address.replace("tcp", "tls"))
        assert asked == [(("127.0.0.1", server.getsockname()[1]), 1.5), (("127.0.0.1", server.getsockname()[1]), 5.0)]
    finally:
        server.close()
    assert check_scheduler("inproc://somewhere/1") == "inproc://somewhere/1"


def test_a_bad_scheduler_address_names_it():
    """A malformed address, or one nothing listens on, is a ConfigurationError naming it."""
    pytest.importorskip("distributed")  # its address parser
    with pytest.raises(ConfigurationError) as info:
        check_scheduler("tcp://host")
    assert str(info.value) == ("scheduler 'tcp://host': not a scheduler address like tcp://host:8786 (missing port "
                               "number in address 'host')")
    with pytest.raises(ConfigurationError) as info:
        check_scheduler(5)
    assert str(info.value).startswith("scheduler 5: not a scheduler address like tcp://host:8786 (")
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()
    with pytest.raises(ConfigurationError) as info:
        check_scheduler(f"tcp://127.0.0.1:{port}", timeout=1.0)
    assert str(info.value) == f"scheduler tcp://127.0.0.1:{port}: cannot connect (Connection refused)"


# -- joblib and Dask, with stand-ins ---------------------------------------------------------------------------------

def test_joblib_runs_indexed_tasks_on_a_loky_pool_unordered(monkeypatch):
    """The pool has ``workers`` loky processes and yields results as they complete; each
    call is ``_indexed(fn, i, task)``."""
    import joblib

    made = []

    class Parallel:
        def __init__(self, **kw):
            made.append(kw)

        def __call__(self, calls):
            return [f(*a) for f, a in reversed(list(calls))]

    monkeypatch.setattr(joblib, "Parallel", Parallel)
    monkeypatch.setattr(joblib, "delayed", lambda f: lambda *a: (f, a))
    monkeypatch.setattr(backends, "_watch_parent", lambda: None)
    assert list(backends._joblib(_double, [3, 4], 5)) == [(1, 8), (0, 6)]
    assert made == [dict(n_jobs=5, backend="loky", return_as="generator_unordered")]


class _Future:
    def __init__(self, key, value, log):
        self.key, self.value, self.log = key, value, log

    def result(self):
        self.log.append(("result", self.key))
        return self.value

    def release(self):
        self.log.append(("release", self.key))


def _fake_dask(monkeypatch, log, fail_connect=None):
    """A stand-in ``distributed`` module (the real one need not be installed)."""
    distributed = types.ModuleType("distributed")
    monkeypatch.setitem(sys.modules, "distributed", distributed)

    class Client:
        def __init__(self, address, timeout=None):
            if fail_connect is not None:
                raise fail_connect
            log.append(("client", address if isinstance(address, str) else type(address).__name__, timeout))

        def map(self, fn, tasks, key, pure):
            log.append(("map", list(tasks), list(key), pure))
            return [_Future(k, fn(t), log) for k, t in zip(key, tasks)]

        def close(self):
            log.append(("client closed",))

    class LocalCluster:
        scheduler_address = "tcp://local:1"

        def __init__(self, **kw):
            log.append(("cluster", kw))

        def close(self):
            log.append(("cluster closed",))

    distributed.Client, distributed.LocalCluster = Client, LocalCluster
    distributed.as_completed = lambda futures: iter(futures[::-1])
    return Client


def test_dask_starts_a_local_cluster_and_closes_it_after_the_run(monkeypatch):
    """Without a scheduler: a LocalCluster of ``workers`` single-threaded processes and no
    dashboard; tasks get unique keys of this run, are not pure, are released once read,
    and come back with their indices; client and cluster are closed at the end."""
    log = []
    _fake_dask(monkeypatch, log)
    out = list(backends._dask(_double, [3, 4, 5], 3, None))
    assert out == [(2, 10), (1, 8), (0, 6)]
    assert log[0] == ("cluster", dict(n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None))
    assert log[1] == ("client", "LocalCluster", None)
    _, tasks, keys, pure = log[2]
    assert tasks == [3, 4, 5] and pure is False
    run = keys[0].split("-")[2]
    assert len(run) == 12 and int(run, 16) >= 0
    assert keys == [f"toolbox-chunk-{run}-{i}" for i in range(3)]
    assert log[3:9] == [("result", keys[2]), ("release", keys[2]), ("result", keys[1]), ("release", keys[1]),
                        ("result", keys[0]), ("release", keys[0])]
    assert log[9:] == [("client closed",), ("cluster closed",)]
    again = []
    _fake_dask(monkeypatch, again)
    list(backends._dask(_double, [1], 1, None))
    assert again[2][2][0].split("-")[2] != run  # another run, other keys


def test_dask_connects_to_a_checked_address_and_leaves_a_given_client_open(monkeypatch):
    """A scheduler address is checked, then connected to with the connect timeout, and
    that client is closed after the run; a client given by the caller is used and left
    open; neither starts a cluster."""
    log = []
    Client = _fake_dask(monkeypatch, log)
    checked = []
    monkeypatch.setattr(backends, "check_scheduler", lambda a: checked.append(a) or a + "/checked")
    assert list(backends._dask(_double, [1], 2, "tcp://h:1")) == [(0, 2)]
    assert checked == ["tcp://h:1"]
    assert log[0] == ("client", "tcp://h:1/checked", backends.CONNECT_TIMEOUT) and log[-1] == ("client closed",)
    assert backends.CONNECT_TIMEOUT == 10.0
    log.clear()
    given = Client.__new__(Client)
    assert list(backends._dask(_double, [2], 2, given)) == [(0, 4)]
    assert [e[0] for e in log] == ["map", "result", "release"]


@pytest.mark.parametrize("error", [OSError("refused"), TimeoutError("slow")])
def test_a_scheduler_that_does_not_answer_names_its_address(monkeypatch, error):
    """A client that cannot connect (refused, timed out) is a ConfigurationError naming
    the address and the reason."""
    _fake_dask(monkeypatch, [], fail_connect=error)
    monkeypatch.setattr(backends, "check_scheduler", lambda a: a)
    with pytest.raises(ConfigurationError) as info:
        list(backends._dask(_double, [1], 2, "tcp://h:1"))
    assert str(info.value) == f"scheduler tcp://h:1: no Dask scheduler answered ({error})"


def test_dask_closes_its_client_and_cluster_when_the_caller_stops_early(monkeypatch):
    """Closing the generator part way (an error in the caller) still closes both."""
    log = []
    _fake_dask(monkeypatch, log)
    results = backends._dask(_double, [1, 2], 2, None)
    next(results)
    results.close()
    assert log[-2:] == [("client closed",), ("cluster closed",)]


# -- the runner ---------------------------------------------------------------------------------------------------

def _small(seeds=2, **kw):
    short = dataclasses.replace(toolbox.scenarios.paper(), steps=30)
    entries = kw.pop("entries", (StudyEntry(MFAC.paper(), ("a",)), StudyEntry(IMFAPC.paper(), ("a",))))
    return Study("s", kw.pop("scenarios", {"a": short}), entries, seeds, chunk_seeds=kw.pop("chunk_seeds", 1), **kw)


def test_stored_rows_match_a_chunk_only_with_its_controllers_seeds_point_and_scenario():
    """The rows read back must be the chunk's controllers × seeds in order (each seed
    repeated once per row of a run), at its point and scenario; anything else, or a frame
    without those columns, does not match."""
    chunk = _small(seeds=2, chunk_seeds=2).chunks()[0]
    frame = runner.run_chunk(chunk)
    assert runner._rows_match(frame, chunk)
    assert not runner._rows_match(frame.iloc[::-1].reset_index(drop=True), chunk)
    assert not runner._rows_match(frame.assign(seed=frame["seed"] + 1), chunk)
    assert not runner._rows_match(frame.assign(point=1), chunk)
    assert not runner._rows_match(frame.assign(scenario="b"), chunk)
    assert not runner._rows_match(frame.assign(controller="x"), chunk)
    assert not runner._rows_match(frame.drop(columns="seed"), chunk)
    assert not runner._rows_match(frame.assign(seed="x"), chunk)
    wide = types.SimpleNamespace(rows_per_run=2, entries=chunk.entries, seeds=(4, 5), point=0, scenario_name="a")
    rows = pd.DataFrame({"controller": ["MFAC"] * 4 + ["IMFAPC"] * 4, "seed": [4, 4, 5, 5] * 2, "point": 0,
                         "scenario": "a"})
    assert runner._rows_match(rows, wide)
    assert not runner._rows_match(rows.assign(seed=[4, 5, 4, 5] * 2), wide)


def test_run_study_refuses_bad_arguments_before_anything_runs(tmp_path, monkeypatch):
    """``store=True`` needs ``out_dir``; a bad progress mode and an output folder that is a
    file are refused before a task starts."""
    monkeypatch.setattr(runner, "run_tasks", lambda *a, **k: pytest.fail("a task ran"))
    with pytest.raises(ParameterError) as info:
        run_study(_small(), store=True)
    assert str(info.value) == "invalid store=True: expected a folder, or True/None together with out_dir"
    with pytest.raises(ParameterError, match="progress"):
        run_study(_small(), progress="sometimes")
    afile = tmp_path / "f"
    afile.write_text("x")
    with pytest.raises(ConfigurationError, match="is a file"):
        run_study(_small(), afile)


def test_the_store_is_beside_the_output_unless_given_or_turned_off(tmp_path):
    """``store=None`` or ``True`` keeps the store in ``out_dir/store``; a path puts it there;
    ``False``, or no ``out_dir``, keeps no store."""
    study = _small(seeds=1)
    assert run_study(study, tmp_path / "o1", figures=False).store.parent == tmp_path / "o1" / "store"
    assert run_study(study, tmp_path / "o2", figures=False, store=True).store.parent == tmp_path / "o2" / "store"
    assert run_study(study, tmp_path / "o3", figures=False, store=tmp_path / "st").store.parent == tmp_path / "st"
    assert run_study(study, tmp_path / "o4", figures=False, store=False).store is None
    assert not (tmp_path / "o4" / "store").exists()
    assert run_study(study).store is None
    assert run_study(study, store=tmp_path / "st").reused == 1


def test_a_rerun_reuses_the_stored_chunks_unless_told_not_to(tmp_path):
    """A second run reads every chunk back (none computed, the same rows); with
    ``resume=False`` it computes them all again."""
    study = _small(seeds=2)
    first = run_study(study, store=tmp_path)
    assert (first.computed, first.reused) == (2, 0)
    again = run_study(study, store=tmp_path)
    assert (again.computed, again.reused) == (0, 2)
    pd.testing.assert_frame_equal(again.runs, first.runs)
    fresh = run_study(study, store=tmp_path, resume=False)
    assert (fresh.computed, fresh.reused) == (2, 0)


def test_a_read_only_store_is_read_and_refused_only_when_chunks_are_missing(tmp_path, monkeypatch):
    """A read-only store that holds every chunk gives its rows; one that misses chunks is
    a StoreError naming the folder and the counts."""
    study = _small(seeds=3)
    full = run_study(study, store=tmp_path / "full")
    part = _small(seeds=3, chunk_seeds=2)
    run_study(dataclasses.replace(part, seeds=(0, 1)), store=tmp_path / "part")
    monkeypatch.setattr(ResultStore, "writable", property(lambda self: False))
    pd.testing.assert_frame_equal(run_study(study, store=tmp_path / "full").runs, full.runs)
    with pytest.raises(StoreError) as info:
        run_study(study, store=tmp_path / "full", resume=False)
    folder = full.store
    assert str(info.value) == (f"results store {folder}: read-only, and 3 of its 3 chunks are missing; give a "
                               "writable --store, or run without a store")


def test_a_stored_chunk_with_other_rows_is_discarded_and_recomputed(tmp_path, caplog):
    """A chunk whose stored rows are intact but not the chunk's (another controller's
    label) is logged, deleted and computed again."""
    study = _small(seeds=2)
    first = run_study(study, store=tmp_path)
    rs = ResultStore(tmp_path, study.name, study.config(strict=True))
    chunk = study.chunks()[1]
    wrong = runner.run_chunk(chunk).assign(controller="other")
    rs.save(chunk.id, wrong, config=chunk.config(), seeds=chunk.seeds)
    with caplog.at_level(logging.WARNING, logger="toolbox.studies.runner"):
        again = run_study(study, store=tmp_path)
    assert [r.getMessage() for r in caplog.records] == [
        f"store {rs.folder.name}: chunk {chunk.id} holds other rows; recomputing it"]
    assert (again.computed, again.reused) == (1, 1)
    pd.testing.assert_frame_equal(again.runs, first.runs)


def _recording(monkeypatch):
    """run_tasks and group_chunks replaced by serial stand-ins that record their arguments."""
    seen = {}
    real_group = runner.group_chunks

    def group(study, pending, parts):
        seen["parts"] = parts
        return real_group(study, pending, parts=parts)

    def tasks(fn, groups, backend, workers, scheduler):
        seen.update(backend=backend, workers=workers, scheduler=scheduler, keep=[g.keep for g in groups],
                    groups=[len(g.chunks) for g in groups])
        return run_tasks(fn, groups)

    monkeypatch.setattr(runner, "group_chunks", group)
    monkeypatch.setattr(runner, "run_tasks", tasks)
    return seen


def test_the_backend_gets_the_groups_split_for_its_workers(monkeypatch):
    """Serially the chunks are grouped in one part; on joblib or Dask in ``workers`` parts
    (2 by default); the backend, workers and scheduler are handed on."""
    seen = _recording(monkeypatch)
    study = _small(seeds=4, grid={"network.attack.arrival_prob": [0.3, 0.6, 0.9]})
    run_study(study)
    assert seen["parts"] == 1 and seen["backend"] == "serial" and seen["workers"] is None
    run_study(study, backend="joblib")
    assert seen["parts"] == 2 and seen["backend"] == "joblib"
    run_study(study, backend="dask", workers=3, scheduler="tcp://h:1")
    assert (seen["parts"], seen["workers"], seen["scheduler"]) == (3, 3, "tcp://h:1")
    seen.clear()
    out = run_study(study, batch_points=False)
    assert "parts" not in seen and seen["groups"] == [1] * 12 and out.computed == 12


def test_the_first_seed_is_kept_only_for_the_figures_of_a_study_without_grid(tmp_path, monkeypatch):
    """The tasks hand back the first seed's signals only when figures are written for a
    study without a grid."""
    seen = _recording(monkeypatch)
    monkeypatch.setattr(runner, "_study_figures", lambda *a: [])
    study = _small(seeds=[5, 6])
    run_study(study, tmp_path / "a", store=False)
    assert set(seen["keep"]) == {5}
    run_study(study, tmp_path / "b", figures=False, store=False)
    assert set(seen["keep"]) == {None}
    run_study(study, store=False)
    assert set(seen["keep"]) == {None}
    run_study(_small(seeds=[5, 6], grid={"controller.lam": [1.0, 2.0]}), tmp_path / "c", store=False)
    assert set(seen["keep"]) == {None}


def test_on_chunk_sees_each_computed_chunk_with_its_rows(tmp_path):
    """``on_chunk`` is called once per computed chunk with its rows; chunks read back from
    the store are not computed and not reported."""
    study = _small(seeds=3)
    seen = []
    out = run_study(study, store=tmp_path, on_chunk=lambda c, rows: seen.append((c.id, rows.copy())))
    assert sorted(i for i, _ in seen) == [c.id for c in study.chunks()]
    for cid, rows in seen:
        chunk = next(c for c in study.chunks() if c.id == cid)
        pd.testing.assert_frame_equal(rows.reset_index(drop=True), runner.run_chunk(chunk))
    seen.clear()
    assert run_study(study, store=tmp_path, on_chunk=lambda c, rows: seen.append(c)).reused == 3
    assert seen == [] and out.computed == 3


def _stub_plots(monkeypatch):
    """The plotting functions replaced by stand-ins that record their arguments and write an
    empty file (the figures themselves are tested in ``tests/test_plotting.py``)."""
    import toolbox.plotting

    drawn = []

    def plot(results, signal, title=None, **kw):
        drawn.append(([r.controller for r in results], [list(r.seeds) for r in results], signal, title, kw))
        return signal

    def save(fig, path):
        Path(path).write_bytes(b"")
        return Path(path)

    monkeypatch.setattr(toolbox.plotting, "plot_signal_comparison", plot)
    monkeypatch.setattr(toolbox.plotting, "save_figure", save)
    return drawn


def test_the_files_of_a_study_without_grid(tmp_path, monkeypatch):
    """Tables (with the caption naming the study and its seed count), the runs and a
    figure of y (with the reference), u and the error per scenario with controllers, of its
    first seed; no figures on request."""
    drawn = _stub_plots(monkeypatch)
    short = dataclasses.replace(toolbox.scenarios.paper(), steps=30)
    entries = (StudyEntry(MFAC.paper(), ("b",)),)
    study = _small(seeds=3, scenarios={"a": short, "b": short}, entries=entries)
    out = run_study(study, tmp_path / "o", store=False)
    names = [p.name for p in out.files]
    assert names == ["table.md", "table.csv", "table.tex", "runs.csv", "b_y.png", "b_u.png", "b_error.png"]
    assert drawn == [(["MFAC"], [[0]], "y", "b: y", dict(reference=True)), (["MFAC"], [[0]], "u", "b: u", {}),
                     (["MFAC"], [[0]], "error", "b: error", {})]
    assert all(p.parent == tmp_path / "o" and p.is_file() for p in out.files)
    assert (tmp_path / "o" / "table.md").read_text(encoding="utf-8").startswith(
        "s: mean ± 95 % interval over 3 seeds\n")
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "o" / "runs.csv"), out.runs, check_dtype=False)
    bare = run_study(study, tmp_path / "p", store=False, figures=False)
    assert [p.name for p in bare.files] == ["table.md", "table.csv", "table.tex", "runs.csv"]
    assert run_study(study).files == []


def test_the_figures_of_a_stored_study_simulate_the_first_seed_again(tmp_path, monkeypatch):
    """A chunk read back from the store keeps no signals: its first seed is simulated again
    (one run per controller with that seed only), the others come from the task."""
    drawn = _stub_plots(monkeypatch)
    study = _small(seeds=[4, 7])
    run_study(study, store=tmp_path / "st")
    runs = []
    real = runner.simulate
    monkeypatch.setattr(runner, "simulate", lambda sc, c, seeds: runs.append((c.label, list(seeds))) or
                        real(sc, c, seeds=seeds))
    out = run_study(study, tmp_path / "o", store=tmp_path / "st")
    assert out.reused == 2 and runs == [("MFAC", [4]), ("IMFAPC", [4])]
    assert drawn[0][:2] == (["MFAC", "IMFAPC"], [[4], [4]])
    assert [p.name for p in out.files][-3:] == ["a_y.png", "a_u.png", "a_error.png"]


def test_rows_are_ordered_by_scenario_point_controller_and_seed_with_grid_columns():
    """The runs table is in study order whatever order the chunks come in; a numeric
    axis's column holds its values, another's its labels, right after ``point``."""
    short = dataclasses.replace(toolbox.scenarios.paper(), steps=30)
    entries = (StudyEntry(IMFAPC.paper(), ("b", "a")), StudyEntry(MFAC.paper(), ("a",)))
    study = _small(seeds=2, chunk_seeds=2, scenarios={"b": short, "a": short}, entries=entries,
                   grid={"controller.lam": [2.0, 1.0], "network.attack": [BernoulliDoS(0.5), BernoulliDoS(0.9)]})
    frames = [runner.run_chunk(c) for c in study.chunks()][::-1]
    runs = runner._assemble(study, frames)
    keys = list(runs[["scenario", "point", "controller", "seed"]].itertuples(index=False, name=None))
    expected = [(s, p, c, seed) for s in ("b", "a") for p in range(4)
                for c in (("IMFAPC",) if s == "b" else ("IMFAPC", "MFAC")) for seed in (0, 1)]
    assert keys == expected
    cols = list(runs.columns)
    at = cols.index("point")
    assert cols[at + 1:at + 3] == ["controller.lam", "network.attack"]
    assert list(runs["controller.lam"][:8]) == [2.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0]
    assert list(runs["network.attack"][:4]) == ["BernoulliDoS(arrival_prob=0.5)"] * 2 + [
        "BernoulliDoS(arrival_prob=0.9)"] * 2
    plain = _small(seeds=2, chunk_seeds=2)
    flat = runner._assemble(plain, [runner.run_chunk(c) for c in plain.chunks()][::-1])
    assert "point" not in flat.columns and list(flat["controller"]) == ["MFAC", "MFAC", "IMFAPC", "IMFAPC"]
    assert list(flat["seed"]) == [0, 1, 0, 1]


def test_the_summaries_are_per_scenario_point_and_controller_and_channel():
    """Without a grid the summary is per scenario and controller; with a grid per grid
    point too, the axes' columns added and the display keyed by them; a ``channel``
    column (a plant with several) adds a level."""
    study = _small(seeds=3, grid={"controller.lam": [1.0, 2.0]}, metrics=("mae",))
    runs = runner._assemble(study, [runner.run_chunk(c) for c in study.chunks()])
    summary, display = runner._summaries(study, runs)
    assert list(summary[["point", "controller.lam", "controller"]].itertuples(index=False, name=None)) == [
        (0, 1.0, "MFAC"), (0, 1.0, "IMFAPC"), (1, 2.0, "MFAC"), (1, 2.0, "IMFAPC")]
    mine = runs[(runs.point == 1) & (runs.controller == "IMFAPC")]
    assert summary["mae_mean"].iloc[3] == pytest.approx(mine["mae"].mean(), rel=1e-12)
    assert list(display.columns[:3]) == ["scenario", "controller.lam", "controller"]
    plain = _small(seeds=3, metrics=("mae",))
    flat = runner._assemble(plain, [runner.run_chunk(c) for c in plain.chunks()])
    summary, display = runner._summaries(plain, flat)
    assert list(summary["controller"]) == ["MFAC", "IMFAPC"] and "point" not in summary.columns
    doubled = pd.concat([flat.assign(channel="y1"), flat.assign(channel="y2", mae=flat["mae"] + 1.0)])
    summary, display = runner._summaries(plain, doubled)
    assert len(summary) == 4 and "channel" in summary.columns and "channel" in display.columns
    two = summary.set_index(["controller", "channel"])["mae_mean"]
    assert two["MFAC", "y2"] == pytest.approx(two["MFAC", "y1"] + 1.0, rel=1e-12)


# -- the paper's reproduction -------------------------------------------------------------------------------------

_PAPER_CACHE: dict = {}


def _cached_paper_runs(disturbance, seeds):
    """The paper's runs, computed once per seed list (the reproduction is tested, not the loop)."""
    key = (disturbance, tuple(int(s) for s in seeds))
    if key not in _PAPER_CACHE:
        _PAPER_CACHE[key] = _paper_runs(disturbance, seeds)
    return _PAPER_CACHE[key]


@pytest.fixture
def reproduced(tmp_path, monkeypatch):
    import toolbox.studies.paper as paper

    saved = []
    monkeypatch.setattr(paper, "paper_runs", _cached_paper_runs)
    monkeypatch.setattr(paper, "save_figure", lambda fig, path: saved.append((fig, Path(path))) or Path(path))
    return paper, saved


def test_the_paper_s_rows_are_its_two_methods_attacked_and_two_on_an_ideal_network():
    """Four rows per table: IMFAPC and QDDMFAPC on the paper's network, MFAC and MFAPC on the
    ideal one (no loss), each on every seed; no theorem warning escapes."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        runs = _cached_paper_runs(False, [0, 1])
    assert list(runs) == ["IMFAPC", "QDDMFAPC", "MFAC (ideal network)", "MFAPC (ideal network)"]
    assert all(list(r.seeds) == [0, 1] for r in runs.values())
    assert not runs["IMFAPC"].h.all() and runs["MFAC (ideal network)"].h.all()
    assert np.all(_cached_paper_runs(False, [0, 1])["IMFAPC"].d == 0)
    assert np.any(_cached_paper_runs(True, [0, 1])["IMFAPC"].d != 0)


def test_reproduce_writes_both_tables_the_runs_and_nine_figures(reproduced, tmp_path):
    """Tables 1 and 2 (Markdown, CSV, LaTeX), the runs and Figures 2-10, in that order; the
    tables hold the paper's printed figure in its own column, the caption and note."""
    paper, saved = reproduced
    out = paper.reproduce(tmp_path / "o", seeds=2)
    names = [p.name for p in out.files]
    assert names == ["table1.md", "table1.csv", "table1.tex", "table2.md", "table2.csv", "table2.tex", "runs.csv",
                     "fig02.png", "fig03.png", "fig04.png", "fig05.png", "fig06.png", "fig07.png", "fig08.png",
                     "fig09.png", "fig10.png"]
    assert [p.name for _, p in saved] == names[7:]
    md = (tmp_path / "o" / "table1.md").read_text(encoding="utf-8")
    assert md.startswith("Table 1 (paper Section 4.1, no disturbance): mean ± 95 % interval over 2 seeds. "
                         "'mean_error' is the signed mean of e = y* - y, our reading of the paper's undefined "
                         "'mean tracking error', which is shown in its own column. The paper's mu = 1e-4 breaks "
                         "Theorem 2's condition mu > eta^2/16.\n\n")
    assert out.tables["table1"] in md and paper._PAPER_NOTE in out.tables["table1"]
    assert (tmp_path / "o" / "table2.md").read_text(encoding="utf-8").startswith(
        "Table 2 (paper Section 4.2, with disturbance): mean ± 95 % interval over 2 seeds.")
    for name, reported in paper.PAPER_REPORTED.items():
        summary = out.summaries[name]
        assert list(summary.columns[:2]) == ["controller", "paper_mean_tracking_error"]
        assert summary["paper_mean_tracking_error"].iloc[:2].tolist() == [reported["IMFAPC"], reported["QDDMFAPC"]]
        assert summary["paper_mean_tracking_error"].iloc[2:].isna().all()
        assert list(summary["controller"]) == list(out.results[name])
    header = [c.strip() for c in out.tables["table2"].splitlines()[0].split("|")]
    at = header.index("paper: mean tracking error †")
    assert header[at - 1] == "bits"  # after the metrics
    cells = [line.split("|")[at].strip() for line in out.tables["table2"].splitlines()[2:6]]
    assert cells == ["0.0004", "0.0016", "", ""]
    runs = pd.read_csv(tmp_path / "o" / "runs.csv")
    assert list(runs.columns[:2]) == ["table", "controller"] and len(runs) == 2 * 4 * 2
    assert list(runs["table"].unique()) == ["table1", "table2"]
    pd.testing.assert_frame_equal(runs, out.runs, check_dtype=False)


def test_a_figure_seed_outside_the_table_s_seeds_is_run_but_not_counted(reproduced, tmp_path):
    """A figure seed beyond the table's seeds is simulated for the figures only: the
    tables and runs hold the first ``seeds`` seeds; the figures show that seed."""
    paper, saved = reproduced
    out = paper.reproduce(tmp_path / "o", seeds=2, figure_seed=5)
    assert sorted(out.runs["seed"].unique()) == [0, 1]
    assert list(out.results["table1"]["IMFAPC"].seeds) == [0, 1, 5]
    titles = [fig.axes[0].get_title() for fig, _ in saved if fig.axes[0].get_title()]
    assert titles[0] == "Fig. 2: DoS attacks without disturbance (seed 5)"
    inside = paper.reproduce(tmp_path / "p", seeds=2, figure_seed=1)
    assert list(inside.results["table1"]["IMFAPC"].seeds) == [0, 1] and len(inside.runs) == 2 * 4 * 2


def test_the_figures_draw_the_figure_seed_s_signals(reproduced, tmp_path):
    """Each figure draws the chosen realization: the arrivals, the disturbance, y* and y
    and the received output per method, the inputs and the errors; titled by number,
    case and seed."""
    paper, saved = reproduced
    paper.reproduce(tmp_path / "o", seeds=2, figure_seed=1)
    figs = {p.name: fig for fig, p in saved}
    t1, t2 = _cached_paper_runs(False, [0, 1]), _cached_paper_runs(True, [0, 1])
    (ax,) = figs["fig06.png"].axes
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), t2["IMFAPC"].d[1])
    assert (ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) == ("Fig. 6: disturbance (seed 1)", "time step t",
                                                                  "d(t)")
    assert figs["fig07.png"].axes[0].get_title() == "Fig. 7: DoS attacks with disturbance (seed 1)"
    out_axes = figs["fig03.png"].axes
    assert figs["fig03.png"]._suptitle.get_text() == "Fig. 3: output tracking without disturbance (seed 1)"
    assert [a.get_title(loc="left") for a in out_axes] == ["IMFAPC", "QDDMFAPC"]
    assert out_axes[-1].get_xlabel() == "time step t" and out_axes[0].get_ylabel() == "output y"
    lines = out_axes[1].get_lines()
    assert [ln.get_label() for ln in lines] == ["y*", "y", "y_DoS = h·y (zero on loss)"]
    assert out_axes[0].get_lines()[2].get_label() == "y_c (hold-last compensation)"
    for ln, signal in zip(lines, ("y_star", "y", "y_compensated")):
        np.testing.assert_array_equal(ln.get_ydata(), getattr(t1["QDDMFAPC"], signal)[1])
    for name, signal, number, what, ylabel in (("fig04.png", "u", 4, "control input", "u(t)"),
                                               ("fig05.png", "error", 5, "tracking error", "e(t) = y*(t) - y(t)"),
                                               ("fig09.png", "u", 9, "control input", "u(t)")):
        (ax,) = figs[name].axes
        runs = t2 if number > 5 else t1
        where = "with disturbance" if number > 5 else "without disturbance"
        assert ax.get_title() == f"Fig. {number}: {what} {where} (seed 1)" and ax.get_ylabel() == ylabel
        assert [ln.get_label() for ln in ax.get_lines()] == ["IMFAPC", "QDDMFAPC"]
        np.testing.assert_array_equal(ax.get_lines()[1].get_ydata(), getattr(runs["QDDMFAPC"], signal)[1])


def test_reproduce_checks_its_folder_and_size_before_running(tmp_path, monkeypatch):
    """A folder that is a file, or more seeds than fit in memory, are refused before any run."""
    import toolbox.studies.paper as paper

    monkeypatch.setattr(paper, "paper_runs", lambda *a: pytest.fail("ran"))
    afile = tmp_path / "f"
    afile.write_text("x")
    with pytest.raises(ConfigurationError, match="is a file"):
        paper.reproduce(afile, seeds=2)
    asked = []
    monkeypatch.setattr(paper, "check_run_size", lambda *a, **k: asked.append((a, k)) or pytest.fail("checked"))
    with pytest.raises(pytest.fail.Exception):
        paper.reproduce(tmp_path / "o", seeds=7)
    assert asked == [((1000, 7), dict(seeds_name="seeds"))]


def test_the_figures_of_a_fresh_run_use_the_signals_the_tasks_kept(tmp_path, monkeypatch):
    """Without a store, the first seed's signals come back from the tasks: nothing is
    simulated again for the figures."""
    drawn = _stub_plots(monkeypatch)
    runs = []
    real = runner.simulate
    monkeypatch.setattr(runner, "simulate", lambda sc, c, seeds: runs.append(c.label) or real(sc, c, seeds=seeds))
    run_study(_small(seeds=[4, 7]), tmp_path / "o", store=False)
    assert runs == [] and drawn[0][:2] == (["MFAC", "IMFAPC"], [[4], [4]])


def test_the_sweep_figures_show_the_study_s_metrics(tmp_path, monkeypatch):
    """A study with a grid hands its summary, axes and metrics to the sweep figures."""
    import toolbox.studies.sweep_figures as sweep

    asked = []
    monkeypatch.setattr(sweep, "sweep_figures", lambda summary, grid, metrics, out: asked.append(
        (list(summary["controller.lam"]), grid, metrics, out)) or [])
    study = _small(seeds=2, grid={"controller.lam": [1.0, 2.0]}, metrics=("mae",))
    run_study(study, tmp_path / "o", store=False)
    assert asked == [([1.0, 1.0, 2.0, 2.0], study.grid, ("mae",), tmp_path / "o")]


def test_a_store_is_keyed_by_the_strict_fingerprint(tmp_path):
    """A part that declares no fingerprint cannot key a store: the run is refused before
    anything is written; without a store it runs."""
    from toolbox.errors import FingerprintError
    from toolbox.plants import HistoryPlant

    @dataclasses.dataclass(frozen=True)
    class Undeclared(HistoryPlant):
        def step(self, t, y, u):
            return 0.5 * y[t] + u[t]

    short = dataclasses.replace(toolbox.scenarios.paper(), steps=30, plant=Undeclared())
    study = _small(seeds=1, scenarios={"a": short})
    with pytest.raises(FingerprintError):
        run_study(study, store=tmp_path / "st")
    assert not (tmp_path / "st").exists()
    assert len(run_study(study, store=False).runs) == 2


def test_run_study_logs_what_it_will_run_and_shows_no_progress_by_default(caplog, capsys):
    """One line names the study, its chunks, those read back and those to run on the
    backend; without ``progress`` nothing is written to standard error."""
    with caplog.at_level(logging.INFO, logger="toolbox.studies.runner"):
        run_study(_small(seeds=2))
    assert [r.getMessage() for r in caplog.records if r.name == "toolbox.studies.runner"] == [
        "study s: 2 chunks, 0 from the store, 2 to run on serial"]
    assert capsys.readouterr().err == ""


def test_a_bad_progress_mode_is_refused_before_the_output_folder_is_made(tmp_path):
    """The progress mode is checked first: a bad one leaves no output folder behind."""
    with pytest.raises(ParameterError, match="progress"):
        run_study(_small(), tmp_path / "o", progress="sometimes")
    assert not (tmp_path / "o").exists()


def test_dask_logs_the_cluster_it_started(monkeypatch, caplog):
    """Starting a LocalCluster is logged with its workers and address."""
    _fake_dask(monkeypatch, [])
    with caplog.at_level(logging.INFO, logger="toolbox.studies.backends"):
        list(backends._dask(_double, [1], 3, None))
    assert [r.getMessage() for r in caplog.records] == ["dask: started a LocalCluster with 3 workers at tcp://local:1"]


def test_a_backend_whose_package_is_missing_says_what_to_install(monkeypatch):
    """Without distributed (or joblib) the backend is a ConfigurationError naming the extra
    to install, also for a scheduler address."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setitem(sys.modules, "distributed.comm", None)
    message = "backend 'dask' needs distributed: pip install 'mfapc-toolbox[distributed]'"
    with pytest.raises(ConfigurationError) as info:
        list(backends._dask(_double, [1], 1, None))
    assert str(info.value) == message
    with pytest.raises(ConfigurationError) as info:
        check_scheduler("tcp://h:1")
    assert str(info.value) == message
    monkeypatch.setitem(sys.modules, "joblib", None)
    with pytest.raises(ConfigurationError) as info:
        list(backends._joblib(_double, [1], 1))
    assert str(info.value) == "backend 'joblib' needs joblib: pip install 'mfapc-toolbox[distributed]'"


def test_a_connected_client_is_taken_as_the_scheduler(monkeypatch):
    """Anything with a ``map`` method (a ``distributed.Client``) is accepted as the scheduler
    and handed to the Dask backend."""
    calls = []
    monkeypatch.setattr(backends, "_dask", lambda *a: calls.append(a) or iter(()))
    monkeypatch.setattr(backends, "imported_plugins", lambda: [])
    client = types.SimpleNamespace(map=lambda *a, **k: None)
    run_tasks(_double, [1], backend="dask", scheduler=client)
    assert calls == [(_double, [1], 2, client)]


def test_the_progress_counts_chunks_from_those_read_back(tmp_path, capsys):
    """The progress lines name the study and count chunks, starting from those read back
    from the store, one per chunk computed."""
    study = _small(seeds=4, entries=(StudyEntry(MFAC.paper(), ("a",)),))
    out = run_study(study, store=tmp_path)
    for path in sorted(out.store.glob("chunks/s00-p0000-b0003.*")):
        path.unlink()
    capsys.readouterr()
    run_study(study, store=tmp_path, progress="lines")
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("s:  75 % (3/4 chunks, ") and lines[1].startswith("s: 100 % (4/4 chunks, ")


def test_the_summaries_hold_the_study_s_metrics_only():
    """With ``metrics`` the summary and its display hold those metrics, with a grid or without."""
    for grid in ({}, {"controller.lam": [1.0, 2.0]}):
        study = _small(seeds=2, metrics=("mae",), grid=grid)
        runs = runner._assemble(study, [runner.run_chunk(c) for c in study.chunks()])
        summary, display = runner._summaries(study, runs)
        assert "mae_mean" in summary.columns and "rmse_mean" not in summary.columns
        assert "mae" in display.columns and "rmse" not in display.columns


def test_the_display_keeps_the_study_s_order_of_metrics():
    """The display's metric columns are in the order the study lists them."""
    for grid in ({}, {"controller.lam": [1.0, 2.0]}):
        study = _small(seeds=2, metrics=("rmse", "mae"), grid=grid)
        runs = runner._assemble(study, [runner.run_chunk(c) for c in study.chunks()])
        _, display = runner._summaries(study, runs)
        assert [c for c in display.columns if c in ("rmse", "mae")] == ["rmse", "mae"]


def _halve(v):
    return 0.5 * v


_halve.__fingerprint__ = "halve-1"


@dataclasses.dataclass(frozen=True)
class _FunctionPlant(toolbox.plants.HistoryPlant):
    """A user's plant holding a function: its plain-data form names the function, its fingerprint
    form records the function's declared fingerprint."""

    __fingerprint__ = "function-plant-1"
    decay: object = _halve

    def step(self, t, y, u):
        return self.decay(y[t]) + u[t]


def test_the_store_s_study_file_keeps_the_readable_configuration_beside_the_fingerprint(tmp_path):
    """``study.json`` holds the study's plain configuration under ``config`` and the strict form
    under ``fingerprint``; for a part holding a function the two differ (the function's name
    against its declared fingerprint), so each is the one asked for."""
    import json

    short = dataclasses.replace(toolbox.scenarios.paper(), steps=30, plant=_FunctionPlant())
    study = _small(seeds=1, scenarios={"a": short}, entries=(StudyEntry(MFAC.paper(), ("a",)),))
    out = run_study(study, store=tmp_path / "st")
    doc = json.loads((out.store / "study.json").read_text())
    readable = json.loads(json.dumps(study.config()))
    strict = json.loads(json.dumps(study.config(strict=True)))
    assert doc["config"] == readable and doc["fingerprint"] == strict
    plant = doc["config"]["scenarios"]["a"]["plant"]
    assert plant["decay"] == f"<callable {__name__}._halve>"
    assert doc["fingerprint"]["scenarios"]["a"]["plant"]["decay"] == {
        "callable": "_halve", "module": __name__, "fingerprint": "halve-1"}
