"""The design audit: strategy participants on the real assignment, run before a study launches.

`gesturelab serve` (and `gesturelab audit`) plan the trial lists of many simulated slots with the
very code that assigns real participants, score rule-based answerers on them with
analysis.strategies, and refuse to launch when a rule beats chance: results gathered on a
confounded design cannot be repaired afterwards (docs/study-app.md, "Design audit").
"""

from __future__ import annotations

import math

import pandas as pd

from analysis.strategies import DEFAULT_MARGIN, StrategyAudit, audit_strategies

from .assign import GROUP, plan_trials
from .config import StudyConfig
from .manifest import Manifest


def planned_table(cfg: StudyConfig, manifest: Manifest, n_participants: int) -> pd.DataFrame:
    """The trial lists of slots 0 .. n-1 as the export's columns (seeds fixed per slot)."""
    rows = []
    for slot in range(n_participants):
        for i, t in enumerate(plan_trials(cfg, manifest, slot, seed=slot)):
            rows.append({"participant_id": f"slot-{slot}", "slot": slot, "trial_index": i, "kind": t.kind,
                         "pair_id": t.pair_id, "base": t.base, "true_dimension": t.true_dimension,
                         "true_direction": t.true_direction, "swapped": int(t.swapped), "left_role": t.left_role,
                         "clip_a": t.clip_a, "clip_b": t.clip_b, "duration_a_s": t.duration_a_s,
                         "duration_b_s": t.duration_b_s})
    return pd.DataFrame(rows)


def default_participants(cfg: StudyConfig, manifest: Manifest) -> int:
    """Enough lists for every pair to pass through every counterbalancing group twice (>= 48)."""
    n_pairs = len([p for p in manifest.pairs_of("test") if p.dimension in cfg.dimensions]) or 1
    per = (cfg.trials_per_dimension * len(cfg.dimensions) if cfg.trials_per_dimension
           else min(cfg.trials_per_participant or n_pairs, n_pairs))
    return max(48, 2 * GROUP * math.ceil(n_pairs / per))


def audit_design(cfg: StudyConfig, manifest: Manifest, n_participants: int | None = None,
                 margin: float = DEFAULT_MARGIN) -> StrategyAudit:
    """Strategy scores and per-list balance of the design this config and manifest give."""
    n = n_participants or default_participants(cfg, manifest)
    result = audit_strategies(planned_table(cfg, manifest, n), margin=margin)
    notes = list(result.notes)
    if manifest.reconciled:
        notes.append(f"{len(manifest.reconciled)} pairs of the manifest repeat another pair's clips and are "
                     f"not used (e.g. {manifest.reconciled[0][1]} = {manifest.reconciled[0][0]} reversed)")
    fails = result.failures
    if (fails["criterion"] == "dimension").any() and not cfg.trials_per_dimension:
        counts = {d: sum(1 for p in manifest.pairs_of("test") if p.dimension == d) for d in cfg.dimensions}
        counts = {d: n for d, n in counts.items() if n}
        notes.append("the lists hold some dimensions more often than others ("
                     + ", ".join(f"{d} {n}" for d, n in counts.items())
                     + " pairs), so always naming the commonest one beats chance: set [study] "
                     f"trials_per_dimension (at most {min(counts.values())}) to show each equally often")
    if not manifest.held_out_examples():
        notes.append("the stimulus set has no held-out example pairs: the instructions show no worked "
                     "examples (declare example_bases in the design)")
    if not (manifest.pairs_of("practice") or manifest.pairs_of("example")):
        notes.append("no practice or example pairs: the study has no practice trials")
    return StrategyAudit(result.table, result.balance, result.margin, result.n_participants, tuple(notes))
