"""The report folder renders and is self-contained; the CLI runs, plans and fails cleanly."""

from __future__ import annotations

import base64
import hashlib
import json
import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import click
import pandas as pd
import pytest
from click.testing import CliRunner

from analysis import analyze
from analysis.cli import build_analyze_command
from analysis.load import ResponseDataError
from analysis.recognition import CONTRACT_COLUMNS, recognition_table
from analysis.report import AnalysisError
from analysis.simulate import simulate_responses

CONFIG = """[study]
name = "pilot"
version = "3"

[exclusions]
min_catch_accuracy = 0.5
rt_floor_ms = 700
"""


class Collector(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.open: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    df = simulate_responses(n_participants=30, n_test_trials=24, speeder_fraction=0.1, inattentive_fraction=0.1,
                            video_failed_rate=0.02, seed=5)
    p = d / "responses.csv"
    df.to_csv(p, index=False)
    cfg = d / "study.toml"
    cfg.write_text(CONFIG)
    return p, cfg


@pytest.fixture(scope="module")
def report(export, tmp_path_factory):
    csv, cfg = export
    out = tmp_path_factory.mktemp("report")
    res = analyze(csv, out, config=cfg, bootstrap=300, seed=2)
    return res, out


def test_recognition_csv_is_exactly_the_contract(report, export):
    res, out = report
    t = pd.read_csv(out / "recognition.csv")
    assert list(t.columns) == list(CONTRACT_COLUMNS)
    ref = recognition_table(res.data)
    pd.testing.assert_frame_equal(t, ref[list(CONTRACT_COLUMNS)], check_dtype=False, rtol=1e-12)
    # the kept data excludes whom the config's rules exclude, and nobody else
    assert set(res.data["participant_id"]).isdisjoint(res.exclusions.excluded_ids)
    assert res.exclusions.rules.rt_floor_ms == 700


def test_every_output_file_is_written(report):
    _, out = report
    for name in ("recognition.csv", "recognition_detail.csv", "confusion.csv", "models.csv", "bootstrap.csv",
                 "exclusions.csv", "participants.csv", "summary.json", "report.html", "report.md"):
        assert (out / name).stat().st_size > 0, name
    for fig in ("recognition", "confusion", "magnitude", "rt"):
        assert (out / "figures" / f"{fig}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        ET.fromstring((out / "figures" / f"{fig}.svg").read_bytes())


def test_html_parses_and_embeds_every_figure(report):
    _, out = report
    text = (out / "report.html").read_text(encoding="utf-8")
    p = Collector()
    p.feed(text)
    p.close()
    imgs = [a for t, a in p.tags if t == "img"]
    assert len(imgs) == 4
    for a in imgs:
        src = a["src"] or ""
        assert src.startswith("data:image/svg+xml;base64,")
        root = ET.fromstring(base64.b64decode(src.split(",", 1)[1]))
        assert root.tag.endswith("svg")
    # self-contained: nothing is fetched from elsewhere
    for t, a in p.tags:
        assert not (a.get("href") or "").startswith(("http", "//")), (t, a)
        if t in ("script", "link"):
            raise AssertionError(f"external asset tag {t}")
    for needle in ("Exclusions", "Fleiss", "statsmodels", "Holm", "pilot", "GEE Regression Results"):
        assert needle in text, needle


def test_markdown_links_existing_figures(report):
    _, out = report
    md = (out / "report.md").read_text(encoding="utf-8")
    links = [line.split("](")[1].rstrip(")") for line in md.splitlines() if line.startswith("![")]
    assert len(links) == 4 and all((out / link).is_file() for link in links)
    assert "| dimension | n | correct | rate |" in md


def test_summary_json_has_the_headline_numbers_and_versions(report, export):
    res, out = report
    s = json.loads((out / "summary.json").read_text())
    _, cfg = export
    assert s["study_config"]["sha256"] == hashlib.sha256(cfg.read_bytes()).hexdigest()
    assert s["study_config"]["name"] == "pilot" and s["study_config"]["version"] == "3"
    assert set(s["software"]) >= {"python", "numpy", "scipy", "statsmodels", "pandas", "gesturelab"}
    spc = res.recognition.set_index("dimension").loc["spc"]
    assert s["recognition"]["strict"]["spc"]["rate"] == pytest.approx(spc["rate"])
    assert s["participants"]["total"] == 30
    assert s["participants"]["kept"] + s["participants"]["excluded"] == 30
    assert s["trials"]["video_failed_dropped"] > 0
    assert s["bootstrap"]["rounds"] == 300
    assert "all" in s["bootstrap"]["strict"]


def test_result_object_for_notebooks(report):
    res, _ = report
    assert "participants kept" in res.summary()
    assert "GEE" in res.models.summary()
    assert set(res.confusion.counts.columns) >= {"spc", "none"}
    assert len(res.table("dimension_direction")) == 12


def test_analysis_of_nothing_left_is_a_clear_error():
    df = simulate_responses(n_participants=3, n_test_trials=6, abandoned_fraction=1.0)
    with pytest.raises(AnalysisError, match="no test trial left"):
        analyze(df, bootstrap=0)


def run(args, loader=None):
    return CliRunner().invoke(build_analyze_command(url_loader=loader), args)


def test_cli_run_writes_the_report(export, tmp_path):
    csv, cfg = export
    out = tmp_path / "out"
    r = run([str(csv), "-o", str(out), "--config", str(cfg), "--bootstrap", "50", "--chance", "1/12", "--no-mixed"])
    assert r.exit_code == 0, r.output
    assert "report:" in r.output and (out / "report.html").is_file()
    assert pd.read_csv(out / "recognition.csv")["chance"].tolist() == pytest.approx([1 / 12] * 6)
    assert set(pd.read_csv(out / "models.csv")["model"]) == {"gee"}


def test_cli_database_url_goes_to_the_loader(export, tmp_path):
    csv, _ = export
    seen = []

    def loader(url: str) -> pd.DataFrame:
        seen.append(url)
        return pd.read_csv(csv)

    r = run(["sqlite:///study.db", "-o", str(tmp_path / "o"), "--bootstrap", "0", "--no-mixed"], loader)
    assert r.exit_code == 0, r.output
    assert seen == ["sqlite:///study.db"]
    r = run(["sqlite:///study.db", "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "database URLs need" in r.output


def test_cli_errors_are_messages_not_tracebacks(export, tmp_path):
    csv, _ = export
    bad = tmp_path / "bad.csv"
    df = pd.read_csv(csv, dtype=str, keep_default_na=False)
    df.loc[3, "rt_ms"] = "quick"
    df.to_csv(bad, index=False)
    r = run([str(bad), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1
    assert "column 'rt_ms', line 5: must be a number" in r.output
    assert "Traceback" not in r.output and isinstance(r.exception, SystemExit)
    r = run([str(tmp_path / "missing.csv"), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "no such file" in r.output
    badcfg = tmp_path / "cfg.toml"
    badcfg.write_text("[exclusions]\nmin_catch_accuracy = 7\n")
    r = run([str(csv), "-o", str(tmp_path / "o"), "--config", str(badcfg)])
    assert r.exit_code == 1 and "exclusions.min_catch_accuracy: must be a number in [0, 1], got 7" in r.output
    r = run([str(csv), "-o", str(tmp_path / "o"), "--chance", "zero"])
    assert r.exit_code == 2 and "--chance" in r.output

    def failing(url: str) -> pd.DataFrame:
        raise ResponseDataError("<DataFrame>", "kind", [1], "must be one of test")

    r = run(["postgresql://h/db", "-o", str(tmp_path / "o")], failing)
    assert r.exit_code == 1 and "cannot read the study database" in r.output


def test_cli_power(tmp_path):
    out = tmp_path / "power.csv"
    r = run(["power", "--rate", "0.25", "--rate", "flt=0.15", "--dimensions", "spc,flt", "--trials", "4",
             "--simulations", "200", "-o", str(out)])
    assert r.exit_code == 0, r.output
    t = pd.read_csv(out).set_index("dimension")
    assert t.loc["flt", "rate"] == 0.15 and t.loc["spc", "rate"] == 0.25
    assert t.loc["flt", "n_exact"] > t.loc["spc", "n_exact"]
    j = run(["power", "--rate", "0.3", "--simulations", "0", "--json"])
    assert j.exit_code == 0
    data = json.loads(j.output)
    assert data["settings"]["holm_family"] == 6 and len(data["rows"]) == 7
    bad = run(["power", "--rate", "xyz=0.3"])
    assert bad.exit_code == 2 and "not among the tested dimensions" in bad.output
    low = run(["power", "--rate", "0.05", "--simulations", "0"])
    assert low.exit_code == 1 and "rate must be above chance" in low.output


def test_group_help_and_default_subcommand():
    cmd = build_analyze_command()
    assert isinstance(cmd, click.Group) and cmd.name == "analyze"
    h = run(["--help"])
    assert h.exit_code == 0 and "power" in h.output
    r = run(["run", "--help"])
    assert r.exit_code == 0 and "SOURCE" in r.output


@pytest.mark.parametrize(("kw", "note"), [
    (dict(n_participants=1, n_test_trials=24), "a single participant"),
    (dict(n_participants=5, n_test_trials=12, probabilities={"oac": 0.99999, "spc": 0.99999}),
     "every test answer is right"),
    (dict(n_participants=5, n_test_trials=12, probabilities={"oac": 1e-5, "spc": 1e-5}, direction_error=0.0),
     "every test answer is wrong"),
])
def test_degenerate_data_still_gives_a_report_with_a_note(kw, note, tmp_path):
    res = analyze(simulate_responses(**kw), tmp_path, bootstrap=20)
    assert any(note in n for n in res.models.notes)
    assert note in (tmp_path / "report.html").read_text(encoding="utf-8")
    assert json.loads((tmp_path / "summary.json").read_text())["participants"]["total"] == kw["n_participants"]


def test_everyone_excluded_gives_a_report_that_says_so(tmp_path):
    """Not a traceback nor an empty folder: report.html/.md and summary.json state that nobody
    remained and why, and the CLI exits 3 (documented) after writing them."""
    from analysis.cli import NO_PARTICIPANT_EXIT
    from analysis.report import NoParticipantLeftError

    df = simulate_responses(n_participants=4, n_test_trials=6, abandoned_fraction=1.0, seed=1)
    csv = tmp_path / "r.csv"
    df.to_csv(csv, index=False)
    out = tmp_path / "out"
    r = run([str(csv), "-o", str(out), "--bootstrap", "0"])
    assert r.exit_code == NO_PARTICIPANT_EXIT == 3, r.output
    assert "Traceback" not in r.output and "no participant remained" in r.stderr and "report:" in r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["no_participant_remained"] is True
    assert summary["participants"] == {"total": 4, "excluded": 4, "kept": 0}
    assert summary["exclusion_reasons"] == {"incomplete": 4}
    for name in ("report.html", "report.md"):
        text = (out / name).read_text(encoding="utf-8")
        assert "No participant remained after exclusions: all 4 participant(s) were excluded" in text
        assert "incomplete: 4" in text
    assert len(pd.read_csv(out / "exclusions.csv")) == 4
    with pytest.raises(NoParticipantLeftError) as exc:
        analyze(df, tmp_path / "api", bootstrap=0)
    assert exc.value.paths["report_html"].is_file()


def test_the_report_audits_the_exports_own_trial_lists(report, export, tmp_path):
    """The simulated export randomises swaps and sides per trial: pooled nothing is biased, but
    single lists let a rule beat chance; the report says which. An export whose lists each hold
    one direction (the confound of gesturelab < 0.2) is reported as confounded."""
    res, out = report
    for name in ("strategies.csv", "list_balance.csv"):
        assert (out / name).stat().st_size > 0
    table = pd.read_csv(out / "strategies.csv")
    assert {"b_more", "left_more", "unfamiliar_more", "no_difference"} <= set(table["strategy"])
    summary = json.loads((out / "summary.json").read_text())["strategies"]
    assert summary["systematic"] == [] and summary["lists_balanced"] is False
    assert "some single lists" in (out / "report.html").read_text()
    csv, cfg = export
    df = pd.read_csv(csv)
    test = df["kind"] == "test"
    even = df["participant_id"].str[-1].astype(int) % 2 == 0
    # every test trial of a participant "+1 as shown" (even ids) or "-1" (odd ids), swaps kept consistent
    want = pd.Series(1, index=df.index).where(even, -1)
    flip = test & (df["true_direction"] != want)
    df.loc[flip, "true_direction"] = want[flip]
    df.loc[flip, "swapped"] = 1 - df.loc[flip, "swapped"]
    df.loc[flip, ["clip_a", "clip_b"]] = df.loc[flip, ["clip_b", "clip_a"]].to_numpy()
    bad = tmp_path / "confounded.csv"
    df.drop(columns=["correct", "correct_dimension"]).assign(correct="", correct_dimension="").to_csv(bad, index=False)
    res2 = analyze(bad, tmp_path / "r2", config=cfg, bootstrap=0)
    assert not res2.strategies.passed
    row = res2.strategies.table.query("strategy == 'b_more' and criterion == 'direction'").iloc[0]
    assert row["worst"] == 1.0 and row["lists_above"] > 5
