"""The progress display without a run (toolbox/progress.py): the mode ``True`` picks for every
kind of stream, the whole message of a bad value, and the exact plain lines (percent, counts,
unit, elapsed time on a fake clock) at each tenth, for work found done, more than one unit at a
time, work past the total and no work at all.
"""

from __future__ import annotations

import io
import sys
from types import SimpleNamespace

import pytest

import toolbox.progress as progress_module
from toolbox.errors import ParameterError
from toolbox.progress import Progress, progress_mode


class _Terminal(io.StringIO):
    def isatty(self):
        return True


class _Closed(io.StringIO):
    def __init__(self, error):
        super().__init__()
        self.error = error

    def isatty(self):
        raise self.error


class _NotCallable:
    isatty = True  # an attribute, not a method: not asked


@pytest.mark.parametrize("stream, mode", [(_Terminal(), "bar"), (io.StringIO(), "lines"), (object(), "lines"),
                                          (_NotCallable(), "lines"), (_Closed(OSError("closed")), "lines"),
                                          (_Closed(ValueError("I/O on closed file")), "lines")])
def test_true_asks_the_stream_whether_it_is_a_terminal(stream, mode):
    """A stream without ``isatty``, with an attribute of that name, or whose ``isatty`` raises
    (closed, detached) is no terminal."""
    assert progress_mode(True, stream) == mode


def test_true_without_a_stream_asks_standard_error_at_the_call(monkeypatch):
    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert progress_mode(True) == "bar"
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert progress_mode(True) == "lines"


def test_none_and_false_show_nothing_and_the_modes_are_themselves():
    assert progress_mode(None) is None and progress_mode(False) is None
    assert progress_mode("bar", _Terminal()) == "bar" and progress_mode("lines", _Terminal()) == "lines"


@pytest.mark.parametrize("bad", ["Bar", "", 1, 0, 0.5, ["lines"]])
def test_any_other_value_gets_the_whole_message(bad):
    """``1`` and ``0`` are not ``True`` and ``False`` here (``is``, not ``==``)."""
    with pytest.raises(ParameterError) as err:
        progress_mode(bad)
    assert str(err.value) == f"invalid progress={bad!r}: expected True, False, 'bar' or 'lines'"


@pytest.fixture
def clock(monkeypatch):
    """A clock that reads 100 s at the start, then 1.25 s more per reading (each line's elapsed
    time is known), and a function that makes standard error a string for the rest of the test
    (called in the test: pytest puts its own capture back after a fixture's set-up)."""
    ticks = iter(100.0 + 1.25 * k for k in range(1000))
    monkeypatch.setattr(progress_module, "time", SimpleNamespace(perf_counter=lambda: next(ticks)))

    def stderr():
        stream = io.StringIO()
        monkeypatch.setattr(sys, "stderr", stream)
        return stream

    return stderr


def test_a_line_per_tenth_with_percent_counts_unit_and_elapsed_time(clock):
    out = clock()
    with Progress(20, "lines", desc="run", unit="step") as bar:
        assert bar.mode == "lines" and bar.total == 20 and bar.done == 0
        bar.update()  # 1/20: still in the first tenth
        assert out.getvalue() == ""
        bar.update()  # 2/20: the first tenth
        bar.update(5)  # 7/20: three tenths at once, one line
        bar.update(13)
    assert out.getvalue().splitlines() == [
        "run:  10 % (2/20 steps, 1.2 s)",
        "run:  35 % (7/20 steps, 2.5 s)",
        "run: 100 % (20/20 steps, 3.8 s)",
    ]


def test_work_found_done_is_said_at_once_and_work_past_the_total_reads_100_percent(clock):
    out = clock()
    with Progress(4, "lines", desc="study", unit="chunk", initial=1) as bar:
        assert out.getvalue() == "study:  25 % (1/4 chunks, 1.2 s)\n"
        bar.update(6)
    assert out.getvalue().splitlines()[1:] == ["study: 100 % (7/4 chunks, 2.5 s)"]


def test_no_line_at_the_start_when_nothing_is_done_and_none_at_the_close_before_the_end(clock):
    out = clock()
    bar = Progress(10, "lines", desc="d", unit="step")
    bar.update(4)
    bar.close()
    assert out.getvalue() == "d:  40 % (4/10 steps, 1.2 s)\n"
    bar.update(6)
    bar.close()  # the last line was written by the update: not again
    assert out.getvalue().splitlines() == ["d:  40 % (4/10 steps, 1.2 s)", "d: 100 % (10/10 steps, 2.5 s)"]


def test_a_total_of_zero_or_less_is_done_from_the_start(clock):
    """No work (a study whose chunks were all reused is another case: ``initial`` = total)."""
    out = clock()
    for total in (0, -3):
        with Progress(total, "lines", desc="z", unit="step") as bar:
            assert bar.total == 0
            bar.update(0)
    assert out.getvalue() == ""
    with Progress(0, "lines", desc="z", unit="step", initial=2):
        pass
    assert out.getvalue() == "z: 100 % (2/0 steps, 1.2 s)\n"


def test_false_shows_nothing_and_counts_nothing(clock):
    out = clock()
    with Progress(5, False, desc="q", unit="step", initial=2) as bar:
        bar.update(5)
        assert bar.mode is None and bar.done == 2
    assert out.getvalue() == ""


def test_the_bar_is_tqdm_on_the_standard_error_of_the_start(clock, monkeypatch):
    """The bar gets the total, the work found done, the description and the unit, writes to the
    stream standard error was when it started, and closes once."""
    out = clock()
    made = []

    class FakeBar:
        def __init__(self, **kw):
            self.kw, self.updates, self.closed = kw, [], 0
            made.append(self)

        def update(self, n):
            self.updates.append(n)

        def close(self):
            self.closed += 1

    import tqdm.auto

    monkeypatch.setattr(tqdm.auto, "tqdm", FakeBar)
    bar = Progress(8.0, "bar", desc="b", unit="chunk", initial=3)
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a redirection after the start does not move it
    bar.update()
    bar.update(2)
    bar.close()
    bar.close()
    (fake,) = made
    assert fake.kw == dict(total=8, initial=3, desc="b", unit="chunk", file=out)
    assert fake.updates == [1, 2] and fake.closed == 1 and bar.done == 6
    assert out.getvalue() == ""


def test_work_past_a_total_already_reached_writes_no_second_last_line(clock):
    out = clock()
    with Progress(4, "lines", desc="p", unit="chunk") as bar:
        bar.update(4)
        bar.update(1)
    assert out.getvalue().splitlines() == ["p: 100 % (4/4 chunks, 1.2 s)"]


def test_work_counted_by_the_caller_gets_the_last_line_at_the_close_once(clock):
    """``done`` set directly (work finished another way): ``close`` writes the 100 % line, once."""
    out = clock()
    bar = Progress(10, "lines", desc="d", unit="step")
    bar.update(3)
    bar.done = 10
    bar.close()
    bar.close()
    assert out.getvalue().splitlines() == ["d:  30 % (3/10 steps, 1.2 s)", "d: 100 % (10/10 steps, 2.5 s)"]
    bar = Progress(10, "lines", desc="e", unit="step")
    bar.done = 9
    bar.close()  # not all done: no last line
    assert out.getvalue().splitlines()[2:] == []
