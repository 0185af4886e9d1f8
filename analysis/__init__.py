"""gesturelab analysis: recognition rates, significance, models and a report from the export.

Pure statistics on the responses export's tidy table; imports none of the other gesturelab
packages. The light modules (``load``, ``exclude``, ``recognition``) are what the study app's
dashboard calls; :func:`analyze` and the heavier pieces are imported on first use. The other
paradigms (intent_ranking, pairwise_preference, rating) have ``analyze_ranking``, ``analyze_preference``
and ``analyze_rating`` on their own tidy tables (docs/analysis.md).
"""

from __future__ import annotations

from typing import Any

__all__ = ["analyze", "AnalysisResult", "load_responses", "ResponseDataError", "ExclusionRules",
           "apply_exclusions", "recognition_table", "simulate_responses", "analyze_ranking", "analyze_preference",
           "analyze_rating", "load_ranking", "load_preference", "load_rating"]

_LAZY = {
    "analyze": "report", "AnalysisResult": "report", "load_responses": "load", "ResponseDataError": "load",
    "ExclusionRules": "exclude", "apply_exclusions": "exclude", "recognition_table": "recognition",
    "simulate_responses": "simulate", "analyze_ranking": "ranking", "analyze_preference": "preference",
    "analyze_rating": "rating", "load_ranking": "paradigm_load", "load_preference": "paradigm_load",
    "load_rating": "paradigm_load",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")
