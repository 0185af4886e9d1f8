"""gesturelab analysis: recognition rates, significance, models and a report from the export.

Pure statistics on the responses export's tidy table; imports none of the other gesturelab
packages. The light modules (``load``, ``exclude``, ``recognition``) are what the study app's
dashboard calls; :func:`analyze` and the heavier pieces are imported on first use.
"""

from __future__ import annotations

from typing import Any

__all__ = ["analyze", "AnalysisResult", "load_responses", "ResponseDataError", "ExclusionRules",
           "apply_exclusions", "recognition_table", "simulate_responses"]

_LAZY = {
    "analyze": "report", "AnalysisResult": "report", "load_responses": "load", "ResponseDataError": "load",
    "ExclusionRules": "exclude", "apply_exclusions": "exclude", "recognition_table": "recognition",
    "simulate_responses": "simulate",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")
