"""Studies: scenarios × controllers × a parameter grid × seeds, from Python or TOML.

* :mod:`~toolbox.studies.grid` — swept dotted keys and their values;
* :mod:`~toolbox.studies.study` — :class:`Study`, its entries and chunks;
* :mod:`~toolbox.studies.files` — study files (TOML) and what they may hold;
* :mod:`~toolbox.studies.runner` — running chunks, resuming, tables and figures;
* :mod:`~toolbox.studies.store` — the results store (one file per finished chunk);
* :mod:`~toolbox.studies.backends` — serial, joblib and Dask execution;
* :mod:`~toolbox.studies.tables`, :mod:`~toolbox.plotting`,
  :mod:`~toolbox.studies.sweep_figures` — tables and figures;
* :mod:`~toolbox.studies.paired` — per-seed differences against a baseline controller;
* :mod:`~toolbox.studies.paper` — the paper's Section 4 in one call;
* :mod:`~toolbox.studies.compare` — a paired comparison of controllers in one call
  (``toolbox.compare``).
"""

from .compare import Comparison, compare
from .files import load_study, study_from_mapping
from .grid import GridAxis
from .paired import paired_differences
from .runner import StudyOutput, run_chunk, run_study
from .study import BOUND_METRICS, Chunk, Study, StudyEntry

__all__ = [
    "GridAxis",
    "Study",
    "StudyEntry",
    "Chunk",
    "StudyOutput",
    "BOUND_METRICS",
    "load_study",
    "study_from_mapping",
    "run_chunk",
    "run_study",
    "compare",
    "Comparison",
    "paired_differences",
]
