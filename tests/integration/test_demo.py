"""The whole pipeline through `gesturelab demo --simulate N --exit`, on a reduced smoke design.

synthesis -> stimuli (real renders) -> study app served by waitress -> simulated participants
over HTTP -> export -> analysis report. Nothing is mocked.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from demo_testlib import free_port, reduced_smoke, reduced_study2

from gesturelab.cli import main

pytestmark = [pytest.mark.render, pytest.mark.slow]


def test_demo_simulates_serves_and_reports(tmp_path: Path, clip_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The demo's study: a study-1 block then a study-2 (intent ranking) block, both analysed."""
    monkeypatch.setenv("GESTURELAB_CACHE", str(clip_cache))
    work = tmp_path / "demo"
    result = CliRunner().invoke(main, [
        "demo", "--design", str(reduced_smoke(tmp_path)), "--workdir", str(work),
        "--block-design", f"study2={reduced_study2(tmp_path)}",
        "--port", str(free_port()), "--simulate", "3", "--exit", "--workers", "2",
    ])
    assert result.exit_code == 0, result.output + repr(result.exception)
    report = work / "report" / "report.html"
    assert f"report: {report.resolve()}" in result.output
    assert report.stat().st_size > 10_000

    responses = pd.read_csv(work / "responses.csv")
    assert responses["participant_id"].nunique() == 3
    assert set(responses["participant_status"]) == {"completed"}
    recognition = pd.read_csv(work / "report" / "recognition.csv")
    assert sorted(recognition["dimension"]) == sorted(["oac", "spc", "tmp", "flt", "pwr", "rep"])
    # every test answer of a participant the study's rules keep is counted once
    excluded = set(pd.read_csv(work / "report" / "exclusions.csv")["participant_id"])
    kept = responses[~responses["participant_id"].isin(excluded)]
    assert int(recognition["n"].sum()) == int((kept["kind"] == "test").sum())
    # the study-2 block: every simulated participant ranked its 4 test sets, analysed
    assert "study1 (dimension_choice) then study2 (intent_ranking)" in result.output
    first = pd.read_csv(work / "report-study2" / "first.csv")
    assert set(first["label"]) >= {"abrupt", "calm", "expansive", "hesitant"}
    assert int(first.loc[first["label"] == "all", "n_trials"].iloc[0]) == 3 * 4

    # a second scripted run starts from an empty database: again exactly 3 participants
    again = CliRunner().invoke(main, [
        "demo", "--design", str(reduced_smoke(tmp_path)), "--workdir", str(work),
        "--block-design", f"study2={reduced_study2(tmp_path)}",
        "--port", str(free_port()), "--simulate", "3", "--exit",
    ])
    assert again.exit_code == 0, again.output
    assert "0 rendered" in again.output  # the stimuli came from the cache
    assert pd.read_csv(work / "responses.csv")["participant_id"].nunique() == 3
