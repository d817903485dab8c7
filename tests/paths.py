"""Where the test suite's files are, for tests at any depth of ``tests/``."""

from pathlib import Path

#: The repository root.
ROOT = Path(__file__).resolve().parents[1]
#: Stored fixtures (golden runs, GNU Octave trajectories).
FIXTURES = ROOT / "tests" / "fixtures"
