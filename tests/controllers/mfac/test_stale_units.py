"""Direct unit tests (filled in below)."""
