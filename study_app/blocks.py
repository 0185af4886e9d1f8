"""A session as blocks: which paradigm runs on which stimulus set, in which order, and the trial
list a participant gets from them.

A study config without [[blocks]] is one block: the paradigm of its stimulus set (today's study 1
when that is dimension_choice). With [[blocks]] a session chains them, e.g. the paper's study 1
then study 2, each with its own instructions and practice (docs/study-config.md, "Blocks"). The
dimension_choice block is the [study]'s own trial list (its keys: trials_per_participant,
practice_trials, catch and attention trials), planned by `assign.plan_trials` exactly as before;
a set-based block is planned by `sets.plan_sets`. Every trial row records its block and paradigm,
and a set trial the whole trial set as shown (`trial_set_record`), so answers are judged and
exported from the database alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common.vocabulary import PARTICIPANT_SETTINGS, paradigm_settings

from .assign import PlannedTrial, plan_trials
from .config import BlockConfig, ConfigError, StudyConfig
from .manifest import Manifest, SetClip
from .sets import PlannedSet, plan_sets

DIMENSION_CHOICE = "dimension_choice"


@dataclass(frozen=True)
class Block:
    """One block of the session, resolved: its stimulus set loaded and checked."""

    index: int
    name: str
    paradigm: str
    manifest: Manifest
    instructions: str | None
    practice_trials: int   # set-based: practice sets (dimension_choice: the [study]'s practice_trials)
    trials: int            # set-based: test sets per participant, 0 = all

    @property
    def is_sets(self) -> bool:
        return self.paradigm != DIMENSION_CHOICE

    def as_json(self) -> dict[str, Any]:
        """What the page needs to introduce the block (GET /api/v1/study)."""
        out: dict[str, Any] = {"index": self.index, "name": self.name, "paradigm": self.paradigm,
                               "instructions": self.instructions}
        if self.is_sets:
            out["settings"] = public_settings(self.paradigm, self.manifest.paradigm_settings)
        return out


def public_settings(paradigm: str, settings: dict[str, Any]) -> dict[str, Any]:
    """The paradigm settings a participant's page may see (common.vocabulary.PARTICIPANT_SETTINGS:
    how to answer, never which condition or preset is which), defaults filled in."""
    full = paradigm_settings(paradigm, settings)
    return {k: full.get(k) for k in PARTICIPANT_SETTINGS[paradigm]}



PHONE_COMPARISON_CLIPS = 3
"""From this many clips per page a rating block should be desktop only (device_notes)."""


def device_notes(cfg: StudyConfig, blocks: Sequence[Block]) -> list[str]:
    """What the device rules let through that the design should not: a rating page compares its
    clips with one another (BS.1534 / HEMVIP style), but a phone stacks them and plays them one
    after another, so with three or more clips a phone participant rates from memory of clips
    scrolled away. Notes, not errors: the researcher may accept it."""
    notes = []
    for b in blocks:
        if b.paradigm != "rating" or cfg.desktop_only:
            continue
        most = max((len(t.clips) for t in b.manifest.trial_sets.values()), default=0)
        if most >= PHONE_COMPARISON_CLIPS:
            notes.append(f"note: block {b.name!r} rates up to {most} clips per page and desktop_only is "
                         "false: on a phone they are stacked and play one after another, so each is rated "
                         "against the others from memory; set desktop_only = true in [study] "
                         "(docs/study-config.md, \"Devices\")")
    return notes

def resolve_blocks(cfg: StudyConfig, main: Manifest | None,
                   load: Callable[[Path], Manifest]) -> tuple[Block, ...]:
    """The session's blocks, each with its stimulus set (`main` unless the block names its own,
    read with `load`), checked: the set's paradigm is the block's, a set-based block has the
    test sets (and practice sets) it asks for."""
    if not cfg.blocks:
        if main is None:
            raise ConfigError(f"{cfg.source or 'config'}: no stimulus directory")
        single = BlockConfig("main", main.paradigm, None,
                             cfg.texts.get("instructions") if main.paradigm == DIMENSION_CHOICE else None,
                             cfg.practice_trials, cfg.trials_per_participant)
        return (_resolve(cfg, 0, single, main),)
    out = []
    for i, b in enumerate(cfg.blocks):
        if b.stimuli is not None:
            m = load(b.stimuli)
        elif main is not None:
            m = main
        else:
            raise ConfigError(f"{cfg.source or 'config'}: blocks[{i}] ({b.name!r}) names no stimuli and "
                              "the study has no stimulus directory (set study.stimuli or the block's stimuli)")
        out.append(_resolve(cfg, i, b, m))
    return tuple(out)


def _resolve(cfg: StudyConfig, i: int, b: BlockConfig, m: Manifest) -> Block:
    where = f"{cfg.source or 'config'}: blocks[{i}] ({b.name!r})" if cfg.blocks else (cfg.source or "config")
    if m.paradigm != b.paradigm:
        raise ConfigError(f"{where}: paradigm {b.paradigm!r}, but its stimulus set {m.root} was built "
                          f"for {m.paradigm!r}")
    instructions = b.instructions
    if instructions is None and b.paradigm == DIMENSION_CHOICE:
        instructions = cfg.texts.get("instructions")
    block = Block(i, b.name, b.paradigm, m, instructions, b.practice_trials, b.trials)
    if block.is_sets:
        n_test = sum(1 for t in m.trial_sets.values() if t.kind == "test")
        n_practice = sum(1 for t in m.trial_sets.values() if t.kind == "practice")
        if n_test == 0:
            raise ConfigError(f"{where}: the stimulus set {m.root} has no test trial set that passed its checks")
        if b.trials > n_test:
            raise ConfigError(f"{where}: trials = {b.trials}, but the stimulus set has {n_test} test trial sets")
        if b.practice_trials > n_practice:
            raise ConfigError(f"{where}: practice_trials = {b.practice_trials}, but the stimulus set has "
                              f"{n_practice} practice trial sets")
    return block


def study1_block(blocks: Sequence[Block]) -> Block | None:
    return next((b for b in blocks if not b.is_sets), None)


def trial_set_record(block: Block, planned: PlannedSet) -> dict[str, Any]:
    """What a set trial's row keeps (Trial.trial_set): enough to show, judge and export it."""
    return {"id": planned.trial_set, "block": block.name, "label": planned.label,
            "clips": [{"clip": c.clip, "role": c.role, "condition": c.condition} for c in planned.shown],
            "settings": dict(block.manifest.paradigm_settings)}


def planned_set_of(record: dict[str, Any], index: int, kind: str, base: str) -> PlannedSet:
    """The PlannedSet a stored trial_set record describes (for answers and the export)."""
    return PlannedSet(index, kind, str(record["id"]), base, record.get("label"),
                      tuple(SetClip(str(c["clip"]), str(c["role"]), str(c["condition"]))
                            for c in record["clips"]))


def plan_session(cfg: StudyConfig, blocks: Sequence[Block], slot: int, seed: int) -> list[PlannedTrial]:
    """A participant's whole trial list, block after block."""
    out: list[PlannedTrial] = []
    for block in blocks:
        if not block.is_sets:
            out += [dataclasses.replace(t, block=block.index) for t in plan_trials(cfg, block.manifest, slot, seed)]
            continue
        m = block.manifest
        # a different stream per block: two set blocks of one session are shuffled independently
        for ps in plan_sets(list(m.trial_sets.values()), slot, seed + 7919 * block.index,
                            n_test=block.trials, n_practice=block.practice_trials):
            first, second = ps.shown[0], ps.shown[1]
            out.append(PlannedTrial(
                kind=ps.kind, pair_id=ps.trial_set, base=ps.base, swapped=False, left_role="A",
                clip_a=first.clip, clip_b=second.clip, true_dimension=None, true_direction=None,
                magnitude=None, expected_dimension=None, expected_direction=None,
                duration_a_s=m.clips[first.clip].duration_s, duration_b_s=m.clips[second.clip].duration_s,
                block=block.index, paradigm=block.paradigm, trial_set=trial_set_record(block, ps)))
    return out
