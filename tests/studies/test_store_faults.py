"""After a SIGKILL nothing is left running or lying about: the joblib workers of a killed
run exit, and the temporary files of a writer that is gone are removed."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from toolbox.studies.store import _HOST, ResultStore

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(p) for p in text]
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _running(pid: int) -> bool:
    try:
        state = [line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith("State:")]
    except OSError:
        return False
    return bool(state) and "Z" not in state[0].split()[1]  # a zombie has exited


def test_joblib_workers_exit_when_their_parent_is_killed(tmp_path):
    pytest.importorskip("joblib")
    study = tmp_path / "long.toml"
    study.write_text("[study]\nseeds = 60\nchunk_seeds = 2\n[scenarios.a]\npreset = \"paper\"\n"
                     "[[controllers]]\nkind = \"IMFAPC\"\npreset = \"paper\"\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "toolbox", "run", str(study), "--out", str(out), "--quiet",
                             "--no-figures", "--backend", "joblib", "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    workers = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [p for p in _children(proc.pid) if "loky" in _cmdline(p) and "resource_tracker" not in
                       _cmdline(p)]
            # Kill once both workers are at work (several chunks written), not while one is still
            # starting: a loky worker killed mid-start-up never runs a task, so never watches.
            if len(workers) == 2 and len(list(out.glob("store/*/chunks/*.json"))) >= 4:
                break
            time.sleep(0.05)
        assert proc.poll() is None and len(workers) == 2, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(_running(p) for p in workers):
        time.sleep(0.1)
    alive = [p for p in workers if _running(p)]
    for p in alive:  # do not leave them behind even when the test fails
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their killed parent"


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_temporary_of_a_gone_writer_is_removed_when_the_store_opens(tmp_path):
    store = ResultStore(tmp_path, "s", {"a": 1})
    store.save("c1", pd.DataFrame({"seed": [0], "v": [1.0]}), config={}, seeds=[0])
    gone = store.chunks / f".c2.npz~{_HOST}~{_dead_pid()}~abc.tmp"
    mine = store.chunks / f".c3.npz~{_HOST}~{os.getpid()}~abc.tmp"  # a writer that is alive
    other_host = store.chunks / ".c4.npz~some-other-host~1~abc.tmp"  # cannot be asked: kept while young
    head = store.folder / f".study.json~{_HOST}~{_dead_pid()}~abc.tmp"
    for p in (gone, mine, other_host, head):
        p.write_bytes(b"partial")
    again = ResultStore(tmp_path, "s", {"a": 1})
    assert not gone.exists() and not head.exists()
    assert mine.exists() and other_host.exists()
    assert again.load("c1", seeds=[0], rows=1) is not None


def test_the_sigkilled_run_leaves_no_temporary_after_a_rerun(tmp_path):
    # A write cut short by SIGKILL leaves a temporary named after the dead process; the rerun removes it.
    store = ResultStore(tmp_path, "s", {"a": 1})
    writer = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    stale = store.chunks / f".c9.npz~{_HOST}~{writer.pid}~x.tmp"
    stale.write_bytes(b"partial")
    ResultStore(tmp_path, "s", {"a": 1})
    assert stale.exists()  # its writer is alive: it may be writing
    writer.kill()
    writer.wait()
    ResultStore(tmp_path, "s", {"a": 1})
    assert not stale.exists()
