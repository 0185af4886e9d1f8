"""Presets: the paper's "abrupt" values exactly, validated table, CLI precedence."""

import json

import pytest
from click.testing import CliRunner

from synthesis.cli import features, synth
from synthesis.presets import load_presets, preset


def test_abrupt_is_the_papers_preset():
    p = preset("abrupt")
    assert p.source == "paper"
    assert dict(p.values) == {"oac": 0.6, "spc": 0.0, "tmp": 1.0, "flt": -1.0, "pwr": 1.0,
                              "rep": -1.0}


def test_every_preset_is_complete_and_in_range():
    for p in load_presets().values():
        assert set(p.values) == {"oac", "spc", "tmp", "flt", "pwr", "rep"}
        p.expressivity()  # validates ranges


def test_unknown_preset_names_the_known_ones():
    with pytest.raises(ValueError, match="abrupt"):
        preset("grumpy")


def test_cli_preset_then_set_overrides(tmp_path):
    out = tmp_path / "a.json"
    r = CliRunner().invoke(synth, ["beat_down", "--preset", "abrupt", "--set", "pwr=-1",
                                   "-o", str(out)])
    assert r.exit_code == 0, r.output
    meta = json.loads(out.read_text())["meta"]
    assert meta["expressivity"]["tmp"] == 1.0 and meta["expressivity"]["flt"] == -1.0
    assert meta["expressivity"]["pwr"] == -1.0


def test_cli_unknown_preset_is_a_clean_error():
    r = CliRunner().invoke(features, ["beat_down", "--preset", "grumpy"])
    assert r.exit_code == 2 and "unknown preset" in r.output and "Traceback" not in r.output


def test_presets_command_lists_them_as_json_and_as_a_table() -> None:
    import json

    from click.testing import CliRunner

    from gesturelab.cli import main

    r = CliRunner().invoke(main, ["presets", "--json"])
    assert r.exit_code == 0, r.output
    items = json.loads(r.output)
    assert {"name", "source", "description", "expressivity"} <= set(items[0])
    by_name = {p["name"]: p for p in items}
    assert by_name["abrupt"]["source"] == "paper"
    assert by_name["abrupt"]["expressivity"] == {"oac": 0.6, "spc": 0.0, "tmp": 1.0, "flt": -1.0, "pwr": 1.0,
                                                 "rep": -1.0}
    assert all(p["source"] in ("paper", "gesturelab") for p in items)
    assert {p["name"] for p in items} == set(load_presets())
    table = CliRunner().invoke(main, ["presets"])
    assert table.exit_code == 0 and all(name in table.output for name in load_presets())
    assert "presets" in CliRunner().invoke(main, ["--help"]).output


@pytest.mark.parametrize(("body", "message"), [
    ("[brisk]\noac = 1\nspc = 0\ntmp = 1\nflt = 0\npwr = 0\n", ":1: brisk.rep: missing; it must be a number in [-1, 1]"),
    ("[brisk]\noac = 1\nspc = 0\ntmp = 3\nflt = 0\npwr = 0\nrep = 0\n", ":4: brisk.tmp: must be a number in [-1, 1], got 3"),
    ("[brisk]\nsource = 'me'\n", ":2: brisk.source: must be one of 'paper', 'gesturelab', got 'me'"),
    ("brisk = 1\n", ":1: brisk: must be a table, got 1"),
])
def test_a_bad_presets_file_names_preset_key_line_and_range(tmp_path, body, message):
    from synthesis.errors import SynthesisInputError
    from synthesis.presets import load_presets

    p = tmp_path / "presets.toml"
    p.write_text(body)
    with pytest.raises(SynthesisInputError) as e:
        load_presets(p)
    assert str(e.value).startswith(f"{p}{message}"), str(e.value)
