"""Progress of a long run: a tqdm bar on a terminal, a plain line per 10 % elsewhere.

:func:`toolbox.simulate`, :func:`toolbox.compare <toolbox.studies.compare.compare>` and
:func:`toolbox.studies.run_study <toolbox.studies.runner.run_study>` take ``progress=``:

``False`` (the default in Python)
    nothing is shown;
``True``
    ``"bar"`` when standard error is a terminal, else ``"lines"`` (the command line
    passes ``True`` unless ``--quiet``);
``"bar"``
    a tqdm bar (``tqdm.auto``: a widget in a notebook), updated in place with
    carriage returns;
``"lines"``
    one plain line on standard error each time another tenth of the work is done
    (``name:  30 % (3/10 chunks, 4.2 s)``), so a log file gets about ten lines, not
    hundreds of carriage-return updates.

tqdm is imported only when a bar is shown.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from .errors import ParameterError

__all__ = ["PROGRESS_MODES", "progress_mode", "Progress"]

#: The explicit display modes (``True`` chooses between them, ``False`` shows nothing).
PROGRESS_MODES = ("bar", "lines")


def progress_mode(progress: Any, stream: Any = None) -> str | None:
    """The display mode ``progress`` asks for: ``"bar"``, ``"lines"`` or ``None`` (nothing).

    Parameters
    ----------
    progress : bool or {"bar", "lines"}
        See the module docs; ``True`` picks ``"bar"`` on a terminal, else ``"lines"``.
    stream : file, optional
        Where the display goes (default: ``sys.stderr`` now).

    Raises
    ------
    ParameterError
        Any other value.
    """
    if progress is None or progress is False:
        return None
    if progress is True:
        stream = sys.stderr if stream is None else stream
        isatty = getattr(stream, "isatty", None)
        try:
            terminal = bool(isatty()) if callable(isatty) else False
        except (OSError, ValueError):  # a closed or detached stream
            terminal = False
        return "bar" if terminal else "lines"
    if isinstance(progress, str) and progress in PROGRESS_MODES:
        return progress
    raise ParameterError("progress", progress, "True, False, 'bar' or 'lines'")


class Progress:
    """Work done toward a total, shown as the mode says (a context manager).

    Parameters
    ----------
    total : int
        Units of work in all.
    progress : bool or {"bar", "lines"}
        The display (:func:`progress_mode`); ``False`` makes every call a no-op.
    desc : str
        What is running (the bar's or the line's prefix).
    unit : str
        The unit's name (``"step"``, ``"chunk"``).
    initial : int
        Units done already (chunks reused from a store).
    """

    def __init__(self, total: int, progress: Any, *, desc: str, unit: str, initial: int = 0):
        self.mode = progress_mode(progress)
        self.total, self.done, self.desc, self.unit = max(int(total), 0), int(initial), desc, unit
        self._bar = None
        self._stream = sys.stderr  # read now, as tqdm does: a redirection made later does not move it
        self._start = time.perf_counter()
        self._shown = -1  # the last tenth written as a line
        if self.mode == "bar":
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self.total, initial=self.done, desc=desc, unit=unit, file=self._stream)
        elif self.mode == "lines":
            self._shown = self._tenths()
            if self.done > 0:  # work found done (chunks from a store): say so at once
                self._line()

    def _tenths(self) -> int:
        return 10 if self.total == 0 else min(10 * self.done // self.total, 10)

    def update(self, n: int = 1) -> None:
        """``n`` more units are done."""
        if self.mode is None:
            return
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
            return
        tenths = self._tenths()
        if tenths > self._shown:
            self._shown = tenths
            self._line()

    def _line(self) -> None:
        percent = 100 if self.total == 0 else 100 * min(self.done, self.total) // self.total
        elapsed = time.perf_counter() - self._start
        self._stream.write(f"{self.desc}: {percent:3d} % ({self.done}/{self.total} {self.unit}s, {elapsed:.1f} s)\n")
        self._stream.flush()

    def close(self) -> None:
        """End the display (a bar closes; ``"lines"`` writes the last line if it has not yet)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.mode == "lines" and self._shown < 10 and self.done >= self.total:
            self._shown = 10
            self._line()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
