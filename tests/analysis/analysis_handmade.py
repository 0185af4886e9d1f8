"""Hand-made export rows for the analysis tests (every column of the agreed export)."""

from __future__ import annotations

import itertools

import pandas as pd

from analysis.simulate import EXPORT_COLUMNS

_counter = itertools.count()


def row(**kw: object) -> dict[str, object]:
    """One answered test trial (spc +1 answered right) unless overridden."""
    n = next(_counter)
    base = {
        "participant_id": "P1", "external_id": "", "trial_index": n, "trial_id": f"T{n}",
        "pair_id": "", "kind": "test", "base": "beat", "true_dimension": "spc", "true_direction": 1,
        "magnitude": 1.0, "clip_a": "a", "clip_b": "b", "response_dimension": "spc",
        "response_direction": 1, "correct_dimension": "", "correct": "", "rt_ms": 2000,
        "answered_at": "2026-01-01T10:00:00Z", "study": "s", "participant_status": "completed",
        "swapped": 0, "left_role": "A", "n_options": 13, "expected_dimension": "",
        "expected_direction": "", "replays_a": 0, "replays_b": 0, "watch_coverage": 1.0,
        "blur_count": 0, "screen_width": 1920, "screen_height": 1080, "video_failed": 0,
        "participant_started_at": "", "participant_completed_at": "",
    }
    base.update(kw)
    return base


def catch(pid: str, answered: str = "", direction: object = "", **kw: object) -> dict[str, object]:
    """A catch trial; answered '' = "no difference"."""
    return row(participant_id=pid, kind="catch", true_dimension="", true_direction="", magnitude="",
               response_dimension=answered, response_direction=direction, **kw)


def attention(pid: str, answered: str, direction: object, **kw: object) -> dict[str, object]:
    """An attention trial instructing "spc +1"."""
    return row(participant_id=pid, kind="attention", true_dimension="", true_direction="", magnitude="",
               expected_dimension="spc", expected_direction=1, response_dimension=answered,
               response_direction=direction, **kw)


def frame(rows: list[dict[str, object]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(EXPORT_COLUMNS))


def counts_frame(counts: dict[str, tuple[int, int]], n_options: int = 13, pid_prefix: str = "P") -> pd.DataFrame:
    """Test trials with ``k`` right of ``n`` per dimension (one participant per trial)."""
    rows = []
    for dim, (k, n) in counts.items():
        other = "oac" if dim != "oac" else "spc"
        for i in range(n):
            ok = i < k
            rows.append(row(participant_id=f"{pid_prefix}{dim}{i}", true_dimension=dim, true_direction=1,
                            response_dimension=dim if ok else other, response_direction=1, n_options=n_options))
    return frame(rows)
