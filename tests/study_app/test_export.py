"""The export: agreed columns, A/B-as-shown semantics, scoring, CLI = admin download, errors."""

from __future__ import annotations

import csv
import io
import json
import random
from pathlib import Path
from typing import Any

from click.testing import CliRunner

from study_app.cli import export as export_cmd
from study_app.export import (
    COLUMNS,
    PARTICIPANT_COLUMNS,
    export_dataframe,
    export_participants,
    export_rows,
    to_csv,
)
from study_app.state import app_state

AGREED = ("participant_id, external_id, trial_index, trial_id, pair_id, kind, base, true_dimension, "
          "true_direction, magnitude, clip_a, clip_b, response_dimension, response_direction, "
          "correct_dimension, correct, rt_ms, answered_at, study, participant_status, swapped, left_role, "
          "n_options, expected_dimension, expected_direction, replays_a, replays_b, watch_coverage, "
          "blur_count, screen_width, screen_height, video_failed, participant_started_at, "
          "participant_completed_at")


def run_participant(client: Any, helpers: Any, stimuli_dir: Path, seed: int) -> tuple[str, list[dict[str, Any]]]:
    """Answer every trial with random options; return what was given, per trial, with the truth
    recomputed from the manifest (not from the app)."""
    manifest = json.loads((stimuli_dir / "manifest.json").read_text())
    by_key = {c["sha256"][:32]: c["id"] for c in manifest["clips"]}
    pairs = {p["id"]: p for p in manifest["pairs"]}
    rng = random.Random(seed)
    pid, h = helpers.new_participant(client, f"ext-{seed}")
    given = []
    while True:
        d = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
        if d["done"]:
            return pid, given
        t = d["trial"]
        shown_a = by_key[t["clips"][0]["url"].split("/")[-1][:-4]]
        shown_b = by_key[t["clips"][1]["url"].split("/")[-1][:-4]]
        opt = rng.choice(t["options"])
        rt = rng.randint(100, 4000)
        r = client.post(f"/api/v1/trials/{t['trial_id']}/response",
                        json={"dimension": opt["dimension"], "direction": opt["direction"], "rt_ms": rt,
                              "replays_a": 1, "blur_count": 2, "screen_width": 800, "screen_height": 600,
                              "watch_coverage": 1.0}, headers=h)
        assert r.status_code == 201
        given.append({"trial_id": t["trial_id"], "kind": t["kind"], "a": shown_a, "b": shown_b,
                      "answer": (opt["dimension"], opt["direction"]), "rt": rt, "attention": t.get("attention"),
                      "left_role": t["left_role"], "pairs": pairs})


V2 = ("rt_shown_ms, visible_a, visible_b, duration_a_s, duration_b_s, seed, slot, user_agent, demo_age, "
      "demo_gender, demo_handedness, demo_native_language, demo_device, demo_screen_width, demo_screen_height, "
      "q_difficulty, q_videos_ok, q_strategy, q_comments, preflight")


def test_columns_in_agreed_order() -> None:
    """The agreed columns first, unchanged; the schema-2 ones appended after them."""
    agreed = [c.strip() for c in AGREED.split(",")]
    assert list(COLUMNS[:len(agreed)]) == agreed
    assert list(COLUMNS[len(agreed):]) == [c.strip() for c in V2.split(",")]


def test_flattened_form_columns_follow_the_apps_form_keys() -> None:
    from study_app.runs import DEMOGRAPHIC_KEYS, QUESTIONNAIRE_KEYS

    assert [c[5:] for c in COLUMNS if c.startswith("demo_")] == list(DEMOGRAPHIC_KEYS)
    assert [c[2:] for c in COLUMNS if c.startswith("q_")] == list(QUESTIONNAIRE_KEYS)


def test_rows_follow_the_agreed_meaning(client: Any, app: Any, helpers: Any, stimuli_dir: Path, db_url: str) -> None:
    pid, given = run_participant(client, helpers, stimuli_dir, seed=3)
    rows = [r for r in export_rows(db_url) if r["participant_id"] == pid]
    assert [r["trial_id"] for r in rows] == [g["trial_id"] for g in given]
    n_swapped = 0
    for r, g in zip(rows, given, strict=True):
        assert (r["clip_a"], r["clip_b"]) == (g["a"], g["b"])            # as shown
        if g["kind"] == "attention":  # one clip twice, named after the clip: no manifest pair
            assert r["pair_id"] == f"attention-{g['a']}" and g["a"] == g["b"] and r["swapped"] == 0
            pair = {"kind": "attention", "clip_a": g["a"], "clip_b": g["b"]}
        else:
            pair = g["pairs"][r["pair_id"]]
        swapped = (g["a"], g["b"]) == (pair["clip_b"], pair["clip_a"]) and pair["clip_a"] != pair["clip_b"]
        if pair["kind"] not in ("catch", "attention"):
            assert r["swapped"] == int(swapped)
            n_swapped += swapped
        assert r["kind"] == g["kind"] and r["external_id"] == "ext-3" and r["left_role"] == g["left_role"]
        assert (r["response_dimension"], r["response_direction"]) == g["answer"] and r["rt_ms"] == g["rt"]
        if g["kind"] in ("test", "practice"):
            expected = (pair["dimension"], -pair["direction"] if swapped else pair["direction"])
            assert (r["true_dimension"], r["true_direction"]) == expected
            assert r["expected_dimension"] is None and r["expected_direction"] is None
        elif g["kind"] == "catch":
            expected = (None, None)
            assert r["true_dimension"] is None and r["expected_dimension"] is None
        else:
            expected = (g["attention"]["dimension"], g["attention"]["direction"])
            assert r["true_dimension"] is None
            assert (r["expected_dimension"], r["expected_direction"]) == expected
        assert r["correct"] == int(g["answer"] == expected)
        assert r["correct_dimension"] == int(g["answer"][0] == expected[0])
        assert r["n_options"] == 13 and r["video_failed"] == 0 and r["replays_a"] == 1 and r["blur_count"] == 2
        assert r["participant_status"] == "completed" and r["answered_at"].endswith("Z")
    assert n_swapped > 0


def test_csv_json_dataframe_and_cli_agree(client: Any, app: Any, helpers: Any, stimuli_dir: Path, db_url: str,
                                          tmp_path: Path) -> None:
    run_participant(client, helpers, stimuli_dir, seed=1)
    pid, h = helpers.new_participant(client)  # an active participant with a video failure
    t = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    client.post(f"/api/v1/trials/{t['trial_id']}/video-failed", json={}, headers=h)
    out = tmp_path / "responses.csv"
    res = CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert f"wrote {text.count(chr(10)) - 1} rows" in res.output
    rows = list(csv.DictReader(io.StringIO(text)))
    failed = [r for r in rows if r["video_failed"] == "1"]
    assert len(failed) == 1 and failed[0]["response_dimension"] == "" and failed[0]["correct"] == ""
    assert failed[0]["participant_status"] == "active"
    assert text == to_csv(export_rows(db_url))
    jout = tmp_path / "responses.json"
    assert CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(jout)]).exit_code == 0
    j = json.loads(jout.read_text())
    assert j["columns"] == list(COLUMNS) and len(j["rows"]) == len(rows)
    assert [str(x["trial_id"]) for x in j["rows"]] == [r["trial_id"] for r in rows]
    df = export_dataframe(db_url)
    assert list(df.columns) == list(COLUMNS) and len(df) == len(rows)
    assert df["rt_ms"].dropna().astype(int).tolist() == [int(r["rt_ms"]) for r in rows if r["rt_ms"]]


def test_cli_export_errors_without_traceback(tmp_path: Path) -> None:
    r = CliRunner().invoke(export_cmd, ["--db", str(tmp_path / "missing.db"), "-o", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "no such database file" in r.output and "Traceback" not in r.output
    empty = tmp_path / "empty.db"
    import sqlite3
    sqlite3.connect(empty).execute("create table other (x int)").connection.commit()
    r = CliRunner().invoke(export_cmd, ["--db", f"sqlite:///{empty}", "-o", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "not a gesturelab study database" in r.output
    assert not (tmp_path / "x.csv").exists()
    r = CliRunner().invoke(export_cmd, ["--db", "postgresql://nobody@127.0.0.1:1/x", "-o", str(tmp_path / "y.csv")])
    assert r.exit_code == 2 and "cannot open the database" in r.output and "Traceback" not in r.output


def test_export_passes_the_analysis_validator(client: Any, helpers: Any, stimuli_dir: Path, db_url: str) -> None:
    """Our rows satisfy analysis.load (the other side of the agreed format), video failures included."""
    load = __import__("pytest").importorskip("analysis.load")
    run_participant(client, helpers, stimuli_dir, seed=5)
    pid, h = helpers.new_participant(client)
    t = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    client.post(f"/api/v1/trials/{t['trial_id']}/video-failed", json={}, headers=h)
    df = export_dataframe(db_url)
    tidy = load.load_responses(df)
    assert len(tidy) == len(df) - 1  # the video-failed row is dropped by analysis


NASTY = 'line one, with a comma\nline "two" <b>bold</b> & \u00e9t\u00e9\r\nend'
PREFLIGHT = {"clip_played": True, "viewport_width": 1280, "viewport_height": 720, "device": "desktop",
             "pointer": "fine"}


def _measured_participant(app: Any, client: Any, helpers: Any, stimuli_dir: Path) -> str:
    """A participant who answered everything and filled both forms with awkward free text; the
    schema-2 measurements other engineers' code will fill are written straight into the database."""
    from study_app.models import Participant, Response, Trial

    pid, _ = run_participant(client, helpers, stimuli_dir, seed=11)
    with app_state(app).db.writing() as s:
        p = s.get(Participant, pid)
        p.user_agent = 'Mozilla/5.0 (X11; "quoted", comma)'
        p.demographics = {"age": 34, "gender": "non-binary, they/them", "handedness": "left",
                          "native_language": "fr", "device": "laptop", "screen_width": 1440, "screen_height": 900}
        p.questionnaire = {"difficulty": 4, "videos_ok": False, "strategy": NASTY, "comments": "<script>x</script>"}
        p.preflight = PREFLIGHT
        for k, t in enumerate(s.query(Trial).filter(Trial.participant_id == pid).order_by(Trial.index)):
            t.duration_a_s, t.duration_b_s = 2.0 + k / 10, 2.5
        for k, r in enumerate(s.query(Response).filter(Response.participant_id == pid)):
            r.rt_shown_ms, r.visible_a, r.visible_b = 5000 + k, 1.0, 0.5 + k / 100
    return pid


def test_everything_measured_is_exported(client: Any, app: Any, helpers: Any, stimuli_dir: Path, db_url: str,
                                         tmp_path: Path) -> None:
    pid = _measured_participant(app, client, helpers, stimuli_dir)
    other, _ = helpers.new_participant(client, "ext-empty")  # answered nothing: no trial rows
    rows = export_rows(db_url)
    assert {r["participant_id"] for r in rows} == {pid}
    r0 = rows[0]
    assert (r0["demo_age"], r0["demo_gender"], r0["demo_screen_width"]) == (34, "non-binary, they/them", 1440)
    assert (r0["q_difficulty"], r0["q_videos_ok"], r0["q_strategy"]) == (4, 0, NASTY)
    assert r0["preflight"] == PREFLIGHT and r0["user_agent"].startswith("Mozilla")
    assert all(r["q_comments"] == "<script>x</script>" for r in rows)  # repeated on every row (tidy)
    assert [r["rt_shown_ms"] for r in rows] == sorted(r["rt_shown_ms"] for r in rows)
    assert all(r["duration_b_s"] == 2.5 and r["visible_a"] == 1.0 for r in rows)
    assert isinstance(r0["seed"], int) and isinstance(r0["slot"], int)
    # CSV: free text survives a round trip (commas, quotes, CR/LF, HTML), preflight is compact JSON
    out = tmp_path / "r.csv"
    res = CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out)])
    assert res.exit_code == 0, res.output
    back = list(csv.DictReader(io.StringIO(out.read_bytes().decode("utf-8"), newline="")))
    assert len(back) == len(rows)
    assert back[0]["q_strategy"] == NASTY and back[0]["user_agent"] == r0["user_agent"]
    assert json.loads(back[0]["preflight"]) == PREFLIGHT and " " not in back[0]["preflight"]
    assert back[0]["q_videos_ok"] == "0" and back[0]["demo_age"] == "34"
    # JSON: preflight is an object
    j = json.loads(CliRunner().invoke(export_cmd, ["--db", db_url, "-o", "-", "--format", "json"]).stdout)
    assert j["rows"][0]["preflight"] == PREFLIGHT and j["rows"][0]["q_strategy"] == NASTY
    # the analysis reads it, typed
    from analysis.load import load_responses

    df = load_responses(out)
    assert df["rt_shown_ms"].dtype == float and df["rt_shown_ms"].tolist() == [r["rt_shown_ms"] for r in rows]
    assert df["demo_age"].tolist() == [34.0] * len(df) and df["q_videos_ok"].tolist() == [0] * len(df)
    assert df["q_strategy"].iloc[0] == NASTY.strip() and df["visible_b"].between(0, 1).all()
    assert json.loads(df["preflight"].iloc[0]) == PREFLIGHT
    del other


def test_participant_table_lists_everyone(client: Any, app: Any, helpers: Any, stimuli_dir: Path, db_url: str,
                                          tmp_path: Path) -> None:
    pid = _measured_participant(app, client, helpers, stimuli_dir)
    idle, _ = helpers.new_participant(client, "ext-idle")
    rows = export_participants(db_url)
    assert [r["participant_id"] for r in rows] == [pid, idle] and list(rows[0]) == list(PARTICIPANT_COLUMNS)
    done, fresh = rows
    assert done["status"] == "completed" and done["n_answered"] == done["n_trials"] > 0 and done["completed_at"]
    assert done["q_strategy"] == NASTY and done["preflight"] == PREFLIGHT and done["demo_device"] == "laptop"
    assert fresh["status"] == "active" and fresh["n_answered"] == 0 and fresh["n_trials"] > 0
    assert fresh["demo_age"] is None and fresh["preflight"] is None and fresh["external_id"] == "ext-idle"
    for flag in (["--participants"], ["--table", "participants"]):
        out = tmp_path / f"p{len(flag)}.csv"
        res = CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out), *flag])
        assert res.exit_code == 0 and "wrote 2 participant rows" in res.output, res.output
        back = list(csv.DictReader(io.StringIO(out.read_bytes().decode("utf-8"), newline="")))
        assert [b["participant_id"] for b in back] == [pid, idle]
        assert back[0]["q_strategy"] == NASTY and back[1]["n_answered"] == "0" and back[1]["preflight"] == ""


def test_cli_export_to_stdout(client: Any, helpers: Any, stimuli_dir: Path, db_url: str, tmp_path: Path) -> None:
    run_participant(client, helpers, stimuli_dir, seed=2)
    res = CliRunner().invoke(export_cmd, ["--db", db_url, "-o", "-"])
    assert res.exit_code == 0, res.stderr
    assert res.stdout == to_csv(export_rows(db_url))  # exactly the CSV, nothing else
    assert "wrote" in res.stderr and "standard output" in res.stderr
    assert not (tmp_path / "-").exists() and not Path("-").exists()
    j = CliRunner().invoke(export_cmd, ["--db", db_url, "-o", "-", "--format", "json"])
    assert json.loads(j.stdout)["columns"] == list(COLUMNS)
