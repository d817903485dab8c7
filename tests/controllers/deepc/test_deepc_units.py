"""DeePC's pieces one at a time, on hand-worked numbers: fast, without a closed loop."""

from __future__ import annotations
