"""The whole pipeline through `gesturelab demo --simulate N --exit`, on a reduced smoke design.

synthesis -> stimuli (real renders) -> study app served by waitress -> simulated participants
over HTTP -> export -> analysis report. Nothing is mocked.
"""

from __future__ import annotations

import re
import socket
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from gesturelab.cli import main

pytestmark = [pytest.mark.render, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def reduced_smoke(tmp_path: Path) -> Path:
    text = (ROOT / "examples" / "designs" / "smoke.toml").read_text()
    text = re.sub(r"width = \d+", "width = 96", text)
    text = re.sub(r"height = \d+", "height = 72", text)
    text = text[: text.index('[[bases]]\nid = "small"')]  # the first base only
    path = tmp_path / "smoke-small.toml"
    path.write_text(text)
    return path


def test_demo_simulates_serves_and_reports(tmp_path: Path) -> None:
    work = tmp_path / "demo"
    result = CliRunner().invoke(main, [
        "demo", "--design", str(reduced_smoke(tmp_path)), "--workdir", str(work),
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

    # a second scripted run starts from an empty database: again exactly 3 participants
    again = CliRunner().invoke(main, [
        "demo", "--design", str(reduced_smoke(tmp_path)), "--workdir", str(work),
        "--port", str(free_port()), "--simulate", "3", "--exit",
    ])
    assert again.exit_code == 0, again.output
    assert "0 rendered" in again.output  # the stimuli came from the cache
    assert pd.read_csv(work / "responses.csv")["participant_id"].nunique() == 3
