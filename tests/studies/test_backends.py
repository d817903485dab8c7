"""Backends: serial, joblib and a real Dask LocalCluster give the same rows, bit for bit,
and a study survives losing a Dask worker process mid-run."""

import dataclasses
import os
import signal

import pandas as pd
import pytest

import toolbox
from toolbox.controllers import IMFAPC, MFAC, MFAPC, QDDMFAPC
from toolbox.errors import ParameterError
from toolbox.studies import Study, StudyEntry, run_study
from toolbox.studies.backends import run_tasks

distributed = pytest.importorskip("distributed")


def four_controllers_study(steps=200, seeds=8, chunk_seeds=4, h=(0.3, 0.6, 0.9)):
    base = dataclasses.replace(toolbox.scenarios.paper(), steps=steps)
    entries = tuple(StudyEntry(c, ("short",)) for c in
                    (MFAC.paper(), MFAPC.paper(), QDDMFAPC.paper(), IMFAPC.paper(Nu=2)))
    return Study("backends", {"short": base}, entries, tuple(range(seeds)), chunk_seeds=chunk_seeds,
                 grid={"network.attack.arrival_prob": list(h)})


def test_serial_joblib_and_dask_give_identical_rows(tmp_path):
    study = four_controllers_study()
    serial = run_study(study)
    joblib = run_study(study, backend="joblib", workers=2)
    dask = run_study(study, backend="dask", workers=2, store=tmp_path)  # its own LocalCluster
    assert len(serial.runs) == 3 * 4 * 8 and dask.computed == 6
    pd.testing.assert_frame_equal(joblib.runs, serial.runs, check_exact=True)
    pd.testing.assert_frame_equal(dask.runs, serial.runs, check_exact=True)
    pd.testing.assert_frame_equal(dask.summary, serial.summary, check_exact=True)


def test_dask_worker_killed_mid_study_still_gives_every_row():
    study = four_controllers_study(steps=500, seeds=24, chunk_seeds=3, h=(0.5, 0.9))
    serial = run_study(study)
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        before = client.run(os.getpid)
        assert len(before) == 2

        def kill_one_worker(chunk, rows):
            if not killed:  # after the first result: the other chunks are running or queued
                _, pid = min(client.run(os.getpid).items())
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        out = run_study(study, backend="dask", scheduler=client, on_chunk=kill_one_worker)
        after = client.run(os.getpid)
    assert killed and killed[0] not in after.values()  # the process really died
    assert out.computed == len(study.chunks()) == 16
    pd.testing.assert_frame_equal(out.runs, serial.runs, check_exact=True)


def test_run_tasks_checks_its_arguments():
    with pytest.raises(ParameterError, match="backend"):
        run_tasks(abs, [1], backend="threads")
    with pytest.raises(ParameterError, match="scheduler"):
        run_tasks(abs, [1], backend="serial", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="workers"):
        run_tasks(abs, [1], backend="joblib", workers=0)
    assert sorted(run_tasks(abs, [-2, 3, -5])) == [(0, 2), (1, 3), (2, 5)]
    assert sorted(run_tasks(abs, [-2, 3, -5], backend="joblib", workers=2)) == [(0, 2), (1, 3), (2, 5)]


def test_cli_runs_on_an_existing_dask_scheduler(tmp_path, capsys):
    from toolbox.cli import main

    path = tmp_path / "s.toml"
    path.write_text('[study]\nseeds = 4\nchunk_seeds = 2\n[scenarios.short]\npreset = "paper"\nsteps = 100\n'
                    '[[controllers]]\nkind = "IMFAPC"\npreset = "paper"\n[grid]\n"controller.lam" = [10.0, 18.0]\n')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        code = main(["run", str(path), "--backend", "dask", "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "o"), "--quiet", "--no-figures"])
    assert code == 0
    assert "chunks: 4 computed" in capsys.readouterr().out
    from toolbox.studies import load_study

    serial = run_study(load_study(path))
    table = pd.read_csv(tmp_path / "o" / "runs.csv")
    pd.testing.assert_series_equal(table["rmse"], serial.runs["rmse"], check_exact=False, rtol=1e-15)
