"""sphinx-gallery hooks of the docs: a scraper for the toolbox's figures, a reset, argv.

The toolbox draws on :class:`matplotlib.figure.Figure` objects of its own (Agg, not
registered with pyplot), so sphinx-gallery's matplotlib scraper does not see them, and
``toolbox.studies.paper.reproduce`` writes its figures as PNG files. :func:`scrape`
shows, after each code block, every ``Figure`` and every ``.png`` file path that the
block left in a global variable (or in a list or tuple held by one; not in a dict) and
that no earlier block of the example showed, in the order the variables were first
assigned. A script shows a figure by binding it to a name::

    fig = toolbox.plotting.plot_results(res)
    pages = [path_of_fig02, path_of_fig03]

pyplot's figures are still scraped by sphinx-gallery's own ``"matplotlib"`` scraper,
listed beside this one in ``conf.py``.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

_IMAGE_SUFFIXES = {".png"}
_shown: list[object] = []  # what this example showed already (kept alive: ids stay unique)
_shown_files: set[tuple[str, int]] = set()


def _candidates(namespace: dict) -> list[object]:
    found = []
    for name, value in namespace.items():
        if name.startswith("_"):
            continue
        items = value if isinstance(value, list | tuple) else (value,)
        for item in items:
            if isinstance(item, Figure):
                found.append(item)
            elif isinstance(item, Path) and item.suffix.lower() in _IMAGE_SUFFIXES and item.is_file():
                found.append(item)
    return found


def _title(fig: Figure) -> str:
    """The figure's title (its suptitle, else its axes' titles), for the image's alt text."""
    if fig.get_suptitle():
        return fig.get_suptitle()
    return "; ".join(t for ax in fig.axes for t in (ax.get_title(), ax.get_title("left")) if t)


def scrape(block, block_vars, gallery_conf, **kwargs) -> str:
    """The reST that shows the block's new figures and image files, one below the other."""
    images = block_vars["image_path_iterator"]
    rst = []
    for item in _candidates(block_vars["example_globals"]):
        if isinstance(item, Figure):
            if any(item is seen for seen in _shown):
                continue
            _shown.append(item)
            target = Path(images.next())
            item.savefig(target, dpi=110)
            title = _title(item)
        else:
            key = (str(item.resolve()), item.stat().st_mtime_ns)
            if key in _shown_files:
                continue
            _shown_files.add(key)
            target = Path(images.next())
            shutil.copyfile(item, target)
            title = item.stem
        rst.append(figure_rst([target], gallery_conf["src_dir"], title))
    return "".join(rst)


def _short_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as a page shows it: its class and message, not the build machine's paths."""
    return f"{category.__name__}: {message}\n"


_saved: list = []  # the build's warning format and filters (catch_warnings) while an example runs


def reset(gallery_conf, fname, when) -> None:
    """Before each example: forget what the last one showed, show each warning once and
    short; after it: the build's own warning format and filters again."""
    if when == "before":
        _shown.clear()
        _shown_files.clear()
        if _saved:  # the last example's "after" did not run
            reset(gallery_conf, fname, "after")
        caught = warnings.catch_warnings()
        caught.__enter__()
        _saved[:] = [warnings.formatwarning, caught]
        warnings.simplefilter("default")
        warnings.formatwarning = _short_warning
    elif _saved:
        warnings.formatwarning, caught = _saved
        caught.__exit__(None, None, None)
        _saved.clear()


def argv(gallery_conf, script_vars) -> list[str]:
    """Command-line arguments of the examples that take some (few seeds: a quick build)."""
    return ["--seeds", "3"] if Path(script_vars["src_file"]).name == "tuning_mfac.py" else []
