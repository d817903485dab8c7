"""Regenerate the golden fixtures (see ``golden_cases.py``) and their tolerances. Run from
the repository root:

    python tests/make_golden.py                    # fixtures and tolerances
    python tests/make_golden.py --tolerances-only  # tolerances only

Only on purpose: a change that moves a golden number must say so in its commit. The
tolerances (``fixtures/golden_tolerances.json``, and ``fixtures/octave_tolerances.json``
for the closed loops compared with the GNU Octave runs; see ``golden_sensitivity.py``)
are a measurement of the runs' sensitivity to rounding on the machine that runs this script;
``--tolerances-only`` measures them again and leaves the fixtures as they are, so that
fixtures made on one machine keep being compared, on any other, at a derived tolerance.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
# The toolbox beside these tests, not whichever one an editable install points at.
sys.path[:0] = [str(HERE.parent), str(HERE)]

import golden_cases  # noqa: E402
import golden_sensitivity  # noqa: E402

from toolbox.studies.paper import reproduce  # noqa: E402

FIXTURES = HERE / "fixtures"
PAPER_SEEDS = golden_sensitivity.PAPER_SEEDS


def write_fixtures() -> None:
    """Run every golden case and the paper tables; write them and ``provenance.json``."""
    FIXTURES.mkdir(exist_ok=True)
    arrays = {}
    for name, case in golden_cases.cases().items():
        for signal, values in golden_cases.run(case).items():
            arrays[f"{name}__{signal}"] = values
    np.savez_compressed(FIXTURES / "golden.npz", **arrays)
    out = reproduce(out_dir=FIXTURES / "_paper_tmp", seeds=PAPER_SEEDS)
    for name, summary in out.summaries.items():
        # The paper's own column is a constant copied into the table: nothing to pin.
        summary = summary.drop(columns="paper_mean_tracking_error")
        summary.to_csv(FIXTURES / f"paper_{name}.csv", index=False, float_format="%.17g")
    for path in sorted((FIXTURES / "_paper_tmp").iterdir()):
        path.unlink()
    (FIXTURES / "_paper_tmp").rmdir()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", "../toolbox"], capture_output=True,
                                text=True, cwd=HERE).stdout.strip())
    provenance = {
        "made_by": "tests/make_golden.py",
        "commit": commit + (" (with uncommitted changes to toolbox/)" if dirty else ""),
        "date": datetime.date.today().isoformat(),
        "paper_seeds": PAPER_SEEDS,
        "cases": sorted(golden_cases.cases()),
    }
    (FIXTURES / "provenance.json").write_text(json.dumps(provenance, indent=1) + "\n")


def write_tolerances() -> None:
    """Measure the sensitivities; write ``golden_tolerances.json`` and ``octave_tolerances.json``."""
    data = golden_sensitivity.measure(PAPER_SEEDS)
    golden_sensitivity.TOLERANCES_FILE.write_text(json.dumps(data, indent=1) + "\n")
    data = golden_sensitivity.measure_octave()
    golden_sensitivity.OCTAVE_TOLERANCES_FILE.write_text(json.dumps(data, indent=1) + "\n")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tolerances-only", action="store_true",
                        help="measure and write the tolerances; leave golden.npz and the paper tables as they are")
    args = parser.parse_args(argv)
    if not args.tolerances_only:
        write_fixtures()
    write_tolerances()
    print(f"wrote {FIXTURES}" + (" (tolerances only)" if args.tolerances_only else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
