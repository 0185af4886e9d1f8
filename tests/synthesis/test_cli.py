"""`gesturelab lexicon | synth | features` through click's runner: output, errors, no partial files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from gesturelab.cli import main
from synthesis.export import read_json

ROOT = Path(__file__).resolve().parents[2]
ACCENTS = str(ROOT / "examples" / "utterances" / "accents.xml")


def run(*args: str) -> object:
    return CliRunner().invoke(main, list(args))


def test_lexicon_lists_every_gesture() -> None:
    r = run("lexicon")
    assert r.exit_code == 0
    assert "beat_down" in r.output and "metaphoric" in r.output and "deictic:you" in r.output
    data = json.loads(run("lexicon", "--json").output)
    assert {d["name"] for d in data} >= {"wave_hello", "size_big"}


def test_lexicon_check(tmp_path: Path) -> None:
    good = ROOT / "synthesis" / "data" / "lexicon" / "beat_down.toml"
    r = run("lexicon", "--check", str(good))
    assert r.exit_code == 0 and "OK, 1 gesture" in r.output
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text().replace('category = "beat"', 'category = "bat"'))
    r = run("lexicon", "--check", str(bad))
    assert r.exit_code == 1
    assert f"{bad}:3: category: must be one of" in r.output
    assert "Traceback" not in r.output


@pytest.mark.parametrize("suffix", [".bvh", ".json", ".glb", ".bap"])
def test_synth_lexeme_to_each_format(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"g{suffix}"
    r = run("synth", "beat_down", "-o", str(out), "--set", "spc=0.5", "--set", "tmp=-1")
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 100
    assert "wrote" in r.output


def test_synth_utterance_json_carries_meta(tmp_path: Path) -> None:
    out = tmp_path / "u.json"
    r = run("synth", ACCENTS, "-o", str(out), "--profile", "refined", "--set", "oac=0.5")
    assert r.exit_code == 0, r.output
    anim = read_json(out)
    assert anim.meta["profile"] == "refined"
    assert anim.meta["expressivity"]["oac"] == 0.5
    assert len(anim.gestures) == 3


def test_explicit_format_overrides_suffix(tmp_path: Path) -> None:
    out = tmp_path / "clip.dat"
    r = run("synth", "beat_down", "-o", str(out), "--format", "json")
    assert r.exit_code == 0 and json.loads(out.read_text())


@pytest.mark.parametrize(("args", "needle"), [
    (("synth", "beat_dwn"), "unknown lexeme 'beat_dwn'; did you mean beat_down"),
    (("synth", "beat_down", "--set", "spc=3"), "spc = '3' is out of range"),
    (("synth", "beat_down", "--set", "spc"), "expected code=value"),
    (("synth", "beat_down", "--set", "zzz=1"), "unknown expressivity dimension 'zzz'"),
    (("synth", "beat_down", "--profile", "nope"), "unknown profile 'nope'"),
    (("synth", "beat_down", "--agent", "/no/such/agent.toml"), "file not found"),
])
def test_bad_input_leaves_existing_output_untouched(tmp_path: Path, args: tuple,
                                                    needle: str) -> None:
    out = tmp_path / "keep.bvh"
    out.write_text("previous")
    r = run(*args, "-o", str(out))
    assert r.exit_code != 0
    assert needle in r.output
    assert "Traceback" not in r.output
    assert out.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.bvh"]


def test_bad_markup_names_line_and_writes_nothing(tmp_path: Path) -> None:
    xml = tmp_path / "bad.xml"
    xml.write_text("<utterance>\n<function name='greeting' activation='2'>hi</function>\n"
                   "</utterance>")
    out = tmp_path / "out.bvh"
    r = run("synth", str(xml), "-o", str(out))
    assert r.exit_code == 1
    assert f"{xml}:2: activation = 2 is out of range" in r.output
    assert not out.exists()


def test_utterance_without_a_matching_gesture_fails_or_warns(tmp_path: Path) -> None:
    xml = tmp_path / "typo.xml"
    xml.write_text("<utterance>\n<function name='emphasiss'>hop</function></utterance>")
    out = tmp_path / "out.json"
    r = CliRunner().invoke(main, ["synth", str(xml), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.output
    assert f"{xml}:2: no function tag matches a lexicon gesture (unmatched: f1:emphasiss)" in r.stderr
    assert "--allow-empty" in r.stderr
    r = CliRunner().invoke(main, ["synth", str(xml), "-o", str(out), "--allow-empty"])
    assert r.exit_code == 0 and out.exists() and read_json(out).gestures == ()
    assert "warning:" in r.stderr and "f1:emphasiss" in r.stderr and "wrote" in r.stdout


def test_impossible_timing_fails_or_drops(tmp_path: Path) -> None:
    xml = tmp_path / "clash.xml"
    xml.write_text("<utterance>\n<function name='size:big'><w start='1.0' end='1.3'>big</w>"
                   "</function>\n<function name='size:big'><w start='1.35' end='1.6'>fish</w>"
                   "</function></utterance>")
    out = tmp_path / "out.json"
    r = run("synth", str(xml), "-o", str(out))
    assert r.exit_code == 1 and "impossible timing" in r.output and not out.exists()
    r = run("synth", str(xml), "-o", str(out), "--drop-conflicts")
    assert r.exit_code == 0 and out.exists()


def test_features_of_file_lexeme_and_utterance(tmp_path: Path) -> None:
    out = tmp_path / "g.json"
    assert run("synth", "size_big", "-o", str(out)).exit_code == 0
    r = run("features", str(out), "--json")
    assert r.exit_code == 0, r.output
    from_file = json.loads(r.output)
    direct = json.loads(run("features", "size_big", "--json").output)
    assert from_file["wrist_bbox_volume_m3"] == pytest.approx(direct["wrist_bbox_volume_m3"],
                                                              rel=1e-6)
    table = run("features", ACCENTS, "--set", "rep=1")
    assert table.exit_code == 0 and "n_strokes" in table.output
    bad = run("features", str(tmp_path / "missing.json"))
    assert bad.exit_code == 1 and "Traceback" not in bad.output


def test_agent_and_its_preferred_profile(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    agent = str(ROOT / "examples" / "agents" / "reserved.toml")
    r = run("synth", "beat_down", "-o", str(out), "--agent", agent)
    assert r.exit_code == 0, r.output
    anim = read_json(out)
    assert anim.meta["profile"] == "refined" and anim.meta["agent"] == "reserved"
    assert anim.gestures[0].side == "left"  # left-handed agent
    r = run("synth", "beat_down", "-o", str(out), "--agent", agent, "--profile", "paper-2005")
    assert read_json(out).meta["profile"] == "paper-2005"
