"""`gesturelab analyze ranking|preference|rating TABLE [-o OUT] [--json]`."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.cli import build_analyze_command
from analysis.simulate_paradigms import simulate_preference, simulate_ranking, simulate_rating

CASES = {
    "ranking": (lambda: simulate_ranking(n_participants=8, trials_per_label=1), {"first", "versus", "mean_rank",
                                                                                 "friedman", "worths", "believability",
                                                                                 "believability_model"}),
    "preference": (lambda: simulate_preference(n_participants=8, scale="5level"), {"pairs", "matrix", "strengths"}),
    "rating": (lambda: simulate_rating(n_participants=8, n_pages=2), {"conditions", "pairwise", "agreement",
                                                                     "screening"}),
}


def run(args):
    return CliRunner().invoke(build_analyze_command(), args)


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_paradigm_writes_its_tables_and_prints_the_summary(name, tmp_path):
    make, tables = CASES[name]
    csv = tmp_path / f"{name}.csv"
    make().to_csv(csv, index=False)
    out = tmp_path / "out"
    r = run([name, str(csv), "-o", str(out), "--bootstrap", "20"])
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[0].startswith({"ranking": "intent_ranking", "preference": "pairwise_preference",
                                                "rating": "rating"}[name])
    assert {p.stem for p in out.glob("*.csv")} == tables
    assert (out / "summary.txt").read_text(encoding="utf-8").strip() == r.output.strip()
    saved = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert set(saved["tables"]) == tables and saved["settings"]["bootstrap"] == 20
    for t in tables:
        assert len(pd.read_csv(out / f"{t}.csv")) == len(saved["tables"][t])
    j = run([name, str(csv), "--json", "--bootstrap", "0"])
    assert j.exit_code == 0 and set(json.loads(j.output)["tables"]) == tables


def test_errors_are_messages(tmp_path):
    r = run(["rating", str(tmp_path / "none.csv")])
    assert r.exit_code == 1 and "no such file" in r.output
    bad = simulate_preference(n_participants=2)
    bad.loc[0, "scale"] = "7level"
    path = tmp_path / "bad.csv"
    bad.to_csv(path, index=False)
    r = run(["preference", str(path)])
    assert r.exit_code == 1 and "column 'scale', line 2: must be one of 2afc, 5level" in r.output
    assert "Traceback" not in r.output
    r = run(["ranking", str(path)])
    assert r.exit_code == 1 and "missing required column" in r.output
    r = run(["preference", str(path), "--ties", "third"])
    assert r.exit_code == 2


def test_the_group_lists_the_paradigm_commands():
    h = run(["--help"])
    assert h.exit_code == 0 and all(n in h.output for n in ("ranking", "preference", "rating", "power"))
