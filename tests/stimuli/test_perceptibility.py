"""Perceptibility figures: what they measure on hand-made frames and motions, and how the build
records them and names the pairs under their dimension's threshold."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stimuli_testlib import arm_synth, pose_animation, rot_z, write_design

from stimuli.build import build_stimuli
from stimuli.design import DesignError, load_design
from stimuli.perceptibility import figure_mask, image_measures, motion_measures
from stimuli.render import Framing, RenderSettings, frame_camera

BG = (0.5, 0.5, 0.5, 1.0)


def frames_with_square(n: int, at: list[tuple[int, int]], size: int = 4) -> list[np.ndarray]:
    out = []
    for y, x in at[:n]:
        f = np.full((20, 20, 3), 128, dtype=np.uint8)
        f[y:y + size, x:x + size] = 255
        out.append(f)
    return out


def test_figure_is_what_differs_from_the_background() -> None:
    mask = figure_mask(frames_with_square(2, [(0, 0), (10, 10)]), BG)
    assert mask.sum() == 32 and mask[0, 0] and mask[10, 10] and not mask[5, 5]


def test_changed_fraction_counts_the_figure_pixels_that_differ() -> None:
    a = frames_with_square(2, [(0, 0), (0, 0)])
    assert image_measures(a, a, BG) == (0.0, 0.0)
    b = frames_with_square(2, [(0, 0), (0, 2)])  # second frame: the square moved by 2 columns
    changed, diff = image_measures(a, b, BG)
    # figure = columns 0-5 of rows 0-3 (24 pixels); in frame 2 columns 0-1 and 4-5 differ (16)
    assert changed == pytest.approx((0 + 16 / 24) / 2)
    assert diff == pytest.approx((0 + 16 * 127 / 255 / 24) / 2)


def test_motion_measures_are_zero_for_the_same_motion_and_grow_with_the_difference() -> None:
    cam = frame_camera(RenderSettings(width=96, height=72), Framing(((1.0, 1.0, 1.0),), 0.99))
    still = pose_animation(10)
    raised = pose_animation(10, {"r_shoulder": rot_z(-1.2)})
    assert motion_measures(still, still, cam, 96, 72, 25.0) == (0.0, 0.0)
    moving = arm_synth(type("D", (), {"render": RenderSettings()})(), type("S", (), {
        "values": lambda self: {"oac": 1.0, "spc": 1.0, "tmp": 0.0}})())
    speed, _ = motion_measures(still, moving, cam, 96, 72, 25.0)
    assert speed > 0.1  # frame heights per second
    _, hand = motion_measures(still, pose_animation(10, fist="right"), cam, 96, 72, 25.0)
    assert hand > 0.1  # a fist is smaller on screen than the open hand
    assert motion_measures(still, raised, cam, 96, 72, 25.0)[0] == 0.0  # held poses: no speed


def test_the_build_records_figures_and_names_pairs_under_threshold(tiny_design: Path,
                                                                  tmp_path: Path) -> None:
    text = tiny_design.read_text() + "\n[perceptibility.thresholds]\nspc = 1.0\n"
    design = write_design(tmp_path / "p.toml", text)
    report = build_stimuli(design, tmp_path / "out", workers=1, progress=False,
                           synthesizer=arm_synth)
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    measured = {p["id"]: p["perceptibility"] for p in m["pairs"] if "perceptibility" in p}
    assert {p["id"] for p in m["pairs"] if p["kind"] != "catch"} == set(measured)
    for pid, q in measured.items():
        assert 0 < q["changed_fraction"] <= 1 and q["wrist_speed_diff"] > 0, pid
        assert q["passed"] is (q["changed_fraction"] >= q["threshold"])
    spc = [pid for pid in measured if "-spc-" in pid]  # test and practice pairs (not examples)
    assert spc and all(not measured[p]["passed"] for p in spc)
    barely = [w for w in report.warnings if "barely perceptible" in w]
    assert sorted(w.split(":")[0].removeprefix("pair ") for w in barely) == sorted(spc)
    assert report.passed  # a warning, not a failed set
    # the pairs table for the analysis (`gesturelab analyze EXPORT --pairs PAIRS.csv`)
    from click.testing import CliRunner

    from stimuli.cli import PAIR_TABLE_COLUMNS, stimuli

    r = CliRunner().invoke(stimuli, ["pairs", str(tmp_path / "out"), "-o", str(tmp_path / "pairs.csv")])
    assert r.exit_code == 0, r.output
    import pandas as pd

    table = pd.read_csv(tmp_path / "pairs.csv")
    assert tuple(table.columns) == PAIR_TABLE_COLUMNS and len(table) == len(m["pairs"])
    row = table.set_index("pair_id").loc[spc[0]]
    assert row["changed_fraction"] == pytest.approx(measured[spc[0]]["changed_fraction"])
    assert not row["perceptible"]


def test_measuring_can_be_switched_off_and_thresholds_are_checked(tiny_design: Path,
                                                                   tmp_path: Path) -> None:
    off = write_design(tmp_path / "off.toml", tiny_design.read_text() + "\n[perceptibility]\nenabled = false\n")
    build_stimuli(off, tmp_path / "out", workers=1, progress=False, synthesizer=arm_synth)
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert not any("perceptibility" in p for p in m["pairs"])
    bad = write_design(tmp_path / "bad.toml", tiny_design.read_text() + "\n[perceptibility.thresholds]\nflt = 2\n")
    with pytest.raises(DesignError, match=r"perceptibility.thresholds.flt: must be a number in \[0, 1\], got 2"):
        load_design(bad)
