"""Helpers of the synthesis tests that are not tests themselves (golden_plans.py) live in this
folder; put it on sys.path (the suite imports in importlib mode)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
