"""
The paper's Tables 1–2 and Figures 2–10
=======================================

:func:`toolbox.studies.paper.reproduce` runs the paper's Section 4: both scenarios
(without and with the disturbance), its two methods (IMFAPC, QDDMFAPC) on the
attacked, quantized network and MFAC and MFAPC on an ideal network, then writes the
tables and Figures 2–10, drawn from one realization. The command line does the same
(``python -m toolbox reproduce paper``); the :doc:`/reproducing` page
says what is compared with what.

Here it runs 3 seeds instead of 100: the intervals are wide, the figures are those
of seed 0 as in a full run.
"""

import tempfile
from pathlib import Path

from toolbox.studies.paper import reproduce

out_dir = Path(tempfile.mkdtemp(prefix="paper-"))
out = reproduce(out_dir=out_dir, seeds=3, figure_seed=0)
figures = {p.stem: p for p in out.files if p.suffix == ".png"}
print(sorted(figures))

# %%
# Table 1: without disturbance
# ----------------------------
#
# Mean ± 95 % interval over the seeds, per controller (``out.summaries`` has the
# numbers as a DataFrame, ``out.tables`` this Markdown text).

print(out.tables["table1"])

# %%
# Figures 2–5: the attack, the output, the input, the error (no disturbance)
# ---------------------------------------------------------------------------

without = [figures[f"fig{n:02d}"] for n in (2, 3, 4, 5)]
# sphinx_gallery_thumbnail_number = 2

# %%
# Table 2: with disturbance
# -------------------------

print(out.tables["table2"])

# %%
# Figures 6–10: the disturbance, the attack, the output, the input, the error
# ---------------------------------------------------------------------------

with_disturbance = [figures[f"fig{n:02d}"] for n in (6, 7, 8, 9, 10)]
