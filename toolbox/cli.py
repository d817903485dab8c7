"""Command line: ``python -m toolbox reproduce paper`` and ``python -m toolbox run FILE.toml``.

``run`` takes ``--import MODULE`` (repeatable): the user's modules are imported
before the file is read, so the parts they register can be named in it.

Exit codes: 0 done; 2 a bad input (one ``error:`` line on stderr naming it, no
traceback); 130 interrupted (Ctrl-C; finished chunks stay in the results store).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from pathlib import Path

from .errors import DeprecatedNameWarning, ToolboxError

__all__ = ["main"]


class _UsageError(Exception):
    """A malformed command line (``--seeds abc``, an unknown ``--backend``)."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose mistakes are one ``error:`` line, like every other bad input."""

    def error(self, message: str):  # argparse's own prints the usage block and exits
        raise _UsageError(f"{message}; see {self.prog} --help")


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


#: The command line's own help: plain text (the module docstring is written for the docs).
_DESCRIPTION = """\
Reproduce the paper's Section 4, or run a study file of your own.

  python -m toolbox reproduce paper [--out DIR] [--seeds K]
  python -m toolbox run FILE.toml [--out DIR] [--seeds K] [--steps T] [--import MODULE]

Exit codes: 0 done; 2 a bad input (one "error:" line naming it); 130 interrupted
(Ctrl-C; finished chunks stay in the results store, and the same command resumes).
"""

_PAPER_DESCRIPTION = """\
The paper's Section 4 (Liu, Zhu, Wang, Wang, Symmetry 17(3):471, 2025): both scenarios,
without and with disturbance, each with IMFAPC and QDDMFAPC on the attacked, quantized
network and MFAC and MFAPC on an ideal network, over K seeds.

Writes to --out:
  table1.md, table1.csv, table1.tex   Table 1 (no disturbance): mean and 95 % interval
                                       of every metric, the paper's own figure beside ours
  table2.md, table2.csv, table2.tex   Table 2 (with disturbance), likewise
  runs.csv                             one row per controller, table and seed
  fig02.png ... fig10.png              the paper's Figures 2-10, from the realization
                                       with seed --seed
and prints both tables.
"""

_RUN_DESCRIPTION = """\
Run a study file: scenarios x controllers x seeds (x a parameter grid), in chunks kept
in a results store, so an interrupted study resumes where it stopped.

Writes to --out: table.md, table.csv, table.tex (mean and 95 % interval per scenario and
controller), runs.csv (one row per realization), and figures (unless --no-figures).
"""


def _parser() -> argparse.ArgumentParser:
    raw = argparse.RawDescriptionHelpFormatter
    p = _Parser(prog="python -m toolbox", description=_DESCRIPTION, formatter_class=raw)
    p.add_argument("--version", action="version", version=_version(), help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, help="what to do (COMMAND --help for each)")
    rep = sub.add_parser("reproduce", help="reproduce a published experiment (reproduce paper --help: what it writes)",
                         description="Reproduce a published experiment.", formatter_class=raw)
    targets = rep.add_subparsers(dest="target", required=True, help="the experiment")
    paper = targets.add_parser("paper", help="the paper's Section 4: Tables 1-2 and Figures 2-10",
                               description=_PAPER_DESCRIPTION, formatter_class=raw)
    paper.add_argument("--out", type=Path, default=Path("results/paper"), metavar="DIR",
                       help="output folder (default results/paper)")
    paper.add_argument("--seeds", type=_integer, default=100, metavar="K",
                       help="Monte Carlo realizations: seeds 0 ... K-1 (default 100)")
    paper.add_argument("--seed", type=_integer, default=0, metavar="S",
                       help="seed of the realization drawn in the figures (default 0)")
    run = sub.add_parser("run", help="run a study file (comparisons/*/*.toml, or your own)",
                         description=_RUN_DESCRIPTION, formatter_class=raw)
    run.add_argument("file", type=Path, metavar="FILE.toml",
                     help="the study file: its scenarios, controllers, seeds and grid (see comparisons/)")
    run.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                     help="import a module (name or .py file) that registers your own parts first; repeatable")
    run.add_argument("--seeds", type=_integer, default=None, metavar="K",
                     help="run seeds 0 ... K-1 instead of the file's seeds")
    run.add_argument("--steps", type=_integer, default=None, metavar="T",
                     help="set every scenario's horizon to T steps")
    run.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="output folder (default results/<study name>)")
    run.add_argument("--no-figures", action="store_true", help="write tables only")
    run.add_argument("--backend", choices=["serial", "joblib", "dask"], default="serial",
                     help="where the chunks run (default serial)")
    run.add_argument("--workers", type=_integer, default=None, metavar="N",
                     help="processes for joblib or a new Dask LocalCluster (default 2)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="Dask scheduler of a running cluster (default: start a LocalCluster)")
    run.add_argument("--store", type=Path, default=None, metavar="DIR",
                     help="results store root (default <out>/store); finished chunks are reused")
    run.add_argument("--no-store", action="store_true",
                     help="keep nothing between runs (needed for parts that declare no fingerprint)")
    run.add_argument("--no-resume", action="store_true",
                     help="recompute every chunk instead of reusing the finished ones")
    for sp in (paper, run):
        sp.add_argument("--quiet", action="store_true", help="no progress or log output")
        sp.add_argument("-v", "--verbose", action="store_true", help="log progress")
    return p


def main(argv=None) -> int:
    """Entry point; returns the process exit code."""
    try:
        args = _parser().parse_args(argv)
    except _UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    with warnings.catch_warnings():
        # An old parameter name in a study file: Python hides a DeprecationWarning not raised by __main__.
        warnings.simplefilter("default", DeprecatedNameWarning)
        if args.quiet:
            warnings.simplefilter("ignore")
        shown, warnings.showwarning = warnings.showwarning, _show_warning
        try:
            return _main(args)
        except KeyboardInterrupt:
            print("error: interrupted (finished chunks are kept in the results store: the same command resumes)",
                  file=sys.stderr)
            return 130
        except (ToolboxError, OSError) as exc:
            print(f"error: {_message(exc)}", file=sys.stderr)
            return 2
        finally:
            warnings.showwarning = shown
            _set_source(None)


def _set_source(path: Path | None) -> None:
    global _source
    _source = path


#: The study file being run: where a warning without a line of the user's comes from.
_source: Path | None = None


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # One line per warning; the toolbox's warnings point at the user's line already (a user's --import
    # module). One made by the toolbox alone, reading the study file, is attributed to that file.
    if filename in ("sys", "<string>") or filename.startswith("<frozen "):
        where = f" ({_source})" if _source is not None else ""
    else:
        where = f" ({filename}:{lineno})"
    print(f"warning: {message}{where}", file=sys.stderr if file is None else file)


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, ToolboxError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return " ".join(str(exc).split("\n")) or type(exc).__name__


def _main(args) -> int:
    start = time.perf_counter()
    from .studies.folders import output_folder

    if args.command == "reproduce":
        from .studies.paper import reproduce

        if args.seeds < 1:
            raise ToolboxError(f"--seeds must be >= 1, got {args.seeds}")
        if args.seed < 0:
            raise ToolboxError(f"--seed must be >= 0, got {args.seed}")
        output_folder(args.out, "--out")
        output = reproduce(out_dir=args.out, seeds=args.seeds, figure_seed=args.seed)
        for name, table in output.tables.items():
            print(f"\n{name}\n")
            print(table)
    else:
        from .plugins import import_plugin
        from .studies import load_study, run_study

        if args.scheduler is not None and args.backend != "dask":
            raise ToolboxError("--scheduler needs --backend dask")
        if args.no_store and args.store is not None:
            raise ToolboxError("--store and --no-store exclude each other")
        if args.scheduler is not None:
            from .studies.backends import check_scheduler

            check_scheduler(args.scheduler)
        for module in args.imports:
            import_plugin(module)
        _set_source(args.file)
        study = _override(load_study(args.file), args.seeds, args.steps)
        out = output_folder(args.out or Path("results") / study.name, "--out")
        if args.store is not None:
            output_folder(args.store, "--store", writable=False)
        output = run_study(
            study, out, figures=not args.no_figures, backend=args.backend, workers=args.workers,
            scheduler=args.scheduler, store=False if args.no_store else args.store, resume=not args.no_resume,
            progress=not args.quiet,
        )
        from .studies.tables import to_markdown

        print(f"\n{study.name}: mean ± 95 % interval over {len(study.seeds)} seeds\n")
        print(to_markdown(output.display))
        print(f"chunks: {output.computed} computed, {output.reused} reused"
              + (f" from {output.store}" if output.store else " (no store)"))
        args.out = out
    print(f"wrote {args.out}/ in {time.perf_counter() - start:.1f} s")
    return 0


def _version() -> str:
    from ._version import DISTRIBUTION, __version__

    return f"toolbox {__version__} (distribution {DISTRIBUTION})"


def _override(study, seeds: int | None, steps: int | None):
    """The study with ``--seeds`` and ``--steps`` applied (validated by the classes)."""
    import dataclasses

    changes = {}
    if seeds is not None:
        if seeds < 1:
            raise ToolboxError(f"--seeds must be >= 1, got {seeds}")
        changes["seeds"] = seeds  # a count: the study checks its size before it makes the seeds 0 ... K-1
    if steps is not None:
        if steps < 2:
            raise ToolboxError(f"--steps must be >= 2, got {steps}")
        changes["scenarios"] = {name: dataclasses.replace(sc, steps=steps, first_step=min(sc.first_step, steps))
                                for name, sc in study.scenarios.items()}
    return dataclasses.replace(study, **changes) if changes else study

