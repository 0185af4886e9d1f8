"""Helpers of the demo tests (test_demo.py, test_demo_browser.py; on sys.path through this
folder's conftest.py): the reduced designs the demo runs on, and the page's sound-check ear."""

from __future__ import annotations

import re
import socket
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


EAR = """(() => { window.__beeps = 0; const C = window.AudioContext; const make = C.prototype.createOscillator;
  C.prototype.createOscillator = function () { const o = make.call(this); const start = o.start.bind(o);
    o.start = function (...a) { window.__beeps += 1; return start(...a); }; return o; }; })();"""
"""The test's ear for the page's sound check (the same script as tests/study_app/test_browser.py)."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def reduced_smoke(tmp_path: Path, speech: bool = True) -> Path:
    """smoke.toml at 96x72 on its first test base; ``speech=False``: the same utterance timed by
    the speech model without audio (the clips of a silent study play together, in half the time)."""
    text = (ROOT / "examples" / "designs" / "smoke.toml").read_text()
    if not speech:
        text = re.sub(r"(?m)^speech = true", "speech = false", text)
    text = text.replace('"../utterances/', f'"{ROOT / "examples" / "utterances"}/')  # the design moves
    text = re.sub(r"width = \d+", "width = 96", text)
    text = re.sub(r"height = \d+", "height = 72", text)
    text = text[: text.index('[[bases]]\nid = "tower"')]  # the first test base (fish, spoken) only
    # the held-out practice/example base with one dimension only (3 clips instead of 11)
    text = text.replace('practice_only = true\ndimensions = ["oac", "spc", "tmp", "flt", "pwr", "rep"]',
                        'practice_only = true\ndimensions = ["spc"]')
    path = tmp_path / "smoke-small.toml"
    path.write_text(text)
    return path


def reduced_study2(tmp_path: Path) -> Path:
    """smoke-study2 at 96x72 on one gesture (4 labels: 4 test sets and 1 practice set)."""
    text = (ROOT / "examples" / "designs" / "smoke-study2.toml").read_text()
    text = re.sub(r"width = \d+", "width = 96", text)
    text = re.sub(r"height = \d+", "height = 72", text)
    text = text.replace('[[bases]]\nid = "offer"\ngesture = "offer_idea"\n', "")
    path = tmp_path / "smoke-study2-small.toml"
    path.write_text(text)
    return path
