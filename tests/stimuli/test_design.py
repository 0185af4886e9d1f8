"""Design files: pair construction semantics and line-numbered validation errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from stimuli_testlib import write_design  # type: ignore[import-not-found]

from stimuli.design import DesignError, load_design

GOOD = """
name = "t"
seed = 1
scheme = "neutral_vs_modified"
dimensions = ["oac", "spc"]
magnitudes = [1.0, 0.5]
catch_per_base = 2
practice = 2

[[bases]]
id = "g"
gesture = "{g}"
"""


def test_neutral_vs_modified_pairs_and_directions(tmp_path: Path, gesture_name: str) -> None:
    d = load_design(write_design(tmp_path / "d.toml", GOOD.format(g=gesture_name)))
    pairs = {p.id: p for p in d.pairs() if p.kind == "test"}
    up = pairs["g-spc-up-0.5"]
    assert up.a.values()["spc"] == 0.0 and up.b.values()["spc"] == 0.5 and up.direction == 1
    down = pairs["g-spc-down-1"]
    assert down.a.values()["spc"] == 0.0 and down.b.values()["spc"] == -1.0
    assert down.direction == -1
    # every other dimension is at its neutral value in both clips
    for p in pairs.values():
        for code in ("tmp", "flt", "pwr", "rep"):
            assert p.a.values()[code] == p.b.values()[code] == 0.0
    # oac of a lone gesture: 1 (gesture) vs 0 (none); "up" shows none first, then the gesture;
    # "down" would be the same two clips reversed, so it is reconciled away (the study app shows
    # the one pair in both orders)
    oup = pairs["g-oac-up-1"]
    assert (oup.a.values()["oac"], oup.b.values()["oac"], oup.direction) == (0.0, 1.0, 1)
    assert "g-oac-down-1" not in pairs and ("g-oac-up-1", "g-oac-down-1") in d.reconciled()
    assert len({(p.dimension, frozenset((p.a, p.b))) for p in pairs.values()}) == len(pairs)
    # a lone gesture is on or off: no oac pairs at magnitude 0.5 (they would be identical)
    assert "g-oac-down-0.5" not in pairs and "g-oac-up-0.5" not in pairs
    # rep of a speech-free gesture: rep <= 0 is "no repetition", so both directions use 0 vs +m
    assert (pairs["g-spc-up-1"].a.values()["rep"], pairs["g-spc-up-1"].b.values()["rep"]) == (0, 0)


def test_catch_and_practice(tmp_path: Path, gesture_name: str) -> None:
    d = load_design(write_design(tmp_path / "d.toml", GOOD.format(g=gesture_name)))
    all_pairs = d.pairs()
    catch = [p for p in all_pairs if p.kind == "catch"]
    assert len(catch) == 2 and all(p.a == p.b and p.dimension is None for p in catch)
    practice = [p for p in all_pairs if p.kind == "practice"]
    assert len(practice) == 2 and all(p.direction in (1, -1) for p in practice)
    # the seed decides, reproducibly
    again = load_design(write_design(tmp_path / "e.toml", GOOD.format(g=gesture_name))).pairs()
    assert [p.id for p in again] == [p.id for p in all_pairs]
    # shared clips: identical specs are one clip
    assert len(d.clips()) == len({c for p in all_pairs for c in (p.a, p.b)})


def test_practice_shows_the_largest_change_of_distinct_dimensions(tmp_path: Path,
                                                                  gesture_name: str) -> None:
    """Practice gives feedback, so it shows each dimension at its clearest: magnitude 1 before
    0.5, a new dimension before a second pair of one already shown; smaller magnitudes fill in
    only when the largest runs out (here spc and flt at 1: 4 pairs; 5 asked)."""
    text = GOOD.format(g=gesture_name).replace('dimensions = ["oac", "spc"]',
                                               'dimensions = ["spc", "flt"]')
    for n, seed in ((2, 1), (2, 7), (3, 1), (5, 1)):
        src = text.replace("practice = 2", f"practice = {n}").replace("seed = 1", f"seed = {seed}")
        d = load_design(write_design(tmp_path / f"d{n}-{seed}.toml", src))
        practice = [p for p in d.pairs() if p.kind == "practice"]
        assert len(practice) == n
        first = practice[:4]  # spc and flt at magnitude 1, both directions: 4 pairs
        assert all(p.magnitude == 1.0 for p in first)
        assert {p.dimension for p in practice[:2]} == {"spc", "flt"}
        if n == 5:
            assert practice[4].magnitude == 0.5
        assert len({p.id for p in practice}) == n  # no pair twice


def test_low_vs_high_and_counterbalance(tmp_path: Path, gesture_name: str) -> None:
    text = GOOD.format(g=gesture_name).replace('"neutral_vs_modified"', '"low_vs_high"')
    text = text.replace('dimensions = ["oac", "spc"]', 'dimensions = ["pwr"]\ncounterbalance = true')
    d = load_design(write_design(tmp_path / "d.toml", text))
    pairs = {p.id: p for p in d.pairs() if p.kind == "test"}
    p = pairs["g-pwr-up-0.5"]
    assert (p.a.values()["pwr"], p.b.values()["pwr"], p.direction) == (-0.5, 0.5, 1)
    # the reversed copies would repeat a trial: the app counterbalances the order itself
    assert "g-pwr-up-0.5-r" not in pairs and ("g-pwr-up-0.5", "g-pwr-up-0.5-r") in d.reconciled()
    assert any("counterbalance" in w for w in d.warnings())


HELD_OUT = GOOD.replace("practice = 2\n", 'practice = 2\npractice_bases = ["held"]\nexample_bases = ["held"]\n') + """
[[bases]]
id = "held"
gesture = "{g}"
practice_only = true
dimensions = ["spc", "oac"]
"""


def test_examples_come_from_held_out_bases_in_both_directions(tmp_path: Path, gesture_name: str) -> None:
    d = load_design(write_design(tmp_path / "d.toml", HELD_OUT.format(g=gesture_name)))
    examples = [p for p in d.pairs() if p.kind == "example"]
    assert {p.base for p in examples} == {"held"}
    assert {(p.dimension, p.direction) for p in examples if p.dimension == "spc"} == {("spc", 1), ("spc", -1)}
    # oac of a lone gesture has one pair; the page shows it both ways round
    assert [p.dimension for p in examples].count("oac") == 1
    test_clips = {c for p in d.pairs() if p.kind == "test" for c in (p.a, p.b)}
    practice = [p for p in d.pairs() if p.kind == "practice"]
    assert practice and all(p.base == "held" for p in practice)
    assert not d.warnings()
    # a held-out base's clips can be identical to test clips only through the neutral agent's
    # expressivity; they are a different base, so a different clip
    assert not {c for p in examples for c in (p.a, p.b)} & test_clips


def test_missing_or_shared_example_material_is_warned_or_refused(tmp_path: Path, gesture_name: str) -> None:
    d = load_design(write_design(tmp_path / "d.toml", GOOD.format(g=gesture_name)))
    warnings = " ".join(d.warnings())
    assert "no example_bases" in warnings and "practice_bases g also give test pairs" in warnings
    text = HELD_OUT.format(g=gesture_name).replace('example_bases = ["held"]', 'example_bases = ["g"]')
    with pytest.raises(DesignError, match=r"d\.toml:\d+: example_bases: base 'g' also gives test pairs"):
        load_design(write_design(tmp_path / "d.toml", text))


@pytest.mark.parametrize("edit, line, message", [
    (('magnitudes = [1.0, 0.5]', 'magnitudes = [1.0, 1.5]'), 5, "magnitudes[1]: must be a number in (0, 1], got 1.5"),
    (('dimensions = ["oac", "spc"]', 'dimensions = ["oac", "speed"]'), 4, "dimensions[1]: must be one of 'oac', 'spc', 'tmp', 'flt', 'pwr', 'rep', got 'speed'"),
    (('scheme = "neutral_vs_modified"', 'scheme = "pairs"'), 3, "scheme: must be one of 'neutral_vs_modified', 'low_vs_high', got 'pairs'"),
    (('id = "g"', 'id = "g"\ncolour = 1'), 11, "unknown key 'colour'"),
    (('[[bases]]', '[render]\nwidth = 161\n\n[[bases]]'), 10, "render.width: must be even"),
    (('[[bases]]', '[[bases]]\nexpressivity = { spc = 3 }'), 10, "bases[0].expressivity.spc: must be a number in [-1, 1], got 3"),
    (('seed = 1', 'seed = "one"'), 2, "seed: must be an integer, got 'one'"),
    (('catch_per_base = 2', 'catch_per_base = = 2'), 6, "malformed TOML"),
])
def test_bad_design_names_file_line_and_cause(tmp_path: Path, gesture_name: str,
                                              edit: tuple[str, str], line: int,
                                              message: str) -> None:
    text = GOOD.format(g=gesture_name).replace(*edit)
    path = write_design(tmp_path / "bad.toml", text)
    with pytest.raises(DesignError) as exc:
        load_design(path)
    assert exc.value.line == line, str(exc.value)
    assert message in str(exc.value)
    assert str(exc.value).startswith(f"{path}:{line}: ")


def test_missing_bases_and_missing_utterance_file(tmp_path: Path) -> None:
    with pytest.raises(DesignError, match="at least one"):
        load_design(write_design(tmp_path / "a.toml", 'name = "x"\n'))
    p = write_design(tmp_path / "b.toml", '[[bases]]\nid = "u"\nutterance = "nope.xml"\n')
    with pytest.raises(DesignError, match=r"bases\[0\].utterance: file not found") as exc:
        load_design(p)
    assert exc.value.line == 3


def test_cli_build_with_bad_design_exits_2_without_traceback(tmp_path: Path,
                                                             gesture_name: str) -> None:
    from click.testing import CliRunner

    from stimuli.cli import stimuli

    bad = write_design(tmp_path / "bad.toml", GOOD.format(g=gesture_name).replace(
        'seed = 1', 'seed = 1\nmagnitudes_typo = 2'))
    res = CliRunner().invoke(stimuli, ["build", str(bad), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2
    assert f"{bad}:3: unknown key 'magnitudes_typo'" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "out" / "manifest.json").exists()


def test_cli_check_of_a_folder_without_manifest_exits_2(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from stimuli.cli import stimuli

    res = CliRunner().invoke(stimuli, ["check", str(tmp_path)])
    assert res.exit_code == 2 and "manifest.json: not found" in res.output
    (tmp_path / "manifest.json").write_text('{"clips": [], "pairs": [}')
    res = CliRunner().invoke(stimuli, ["check", str(tmp_path)])
    assert res.exit_code == 2 and "manifest.json:1: invalid JSON" in res.output
    assert (tmp_path / "manifest.json").read_text() == '{"clips": [], "pairs": [}'  # untouched


def test_build_with_an_utterance_matching_no_gesture_is_a_design_error(tmp_path: Path) -> None:
    """Found while synthesising, before any rendering: names the design, the base, the markup file
    and the unmatched function names (not a silent stimulus set of rest clips)."""
    from click.testing import CliRunner

    from stimuli.build import build_stimuli
    from stimuli.cli import stimuli

    xml = tmp_path / "typo.xml"
    xml.write_text("<utterance><function name='greting'><w start='0.2' end='0.6'>hi</w></function></utterance>")
    design = write_design(tmp_path / "d.toml", f"""
        name = "t"
        seed = 1
        dimensions = ["spc"]
        magnitudes = [1.0]

        [[bases]]
        id = "u"
        utterance = "{xml}"
        """)
    with pytest.raises(DesignError) as exc:
        build_stimuli(design, tmp_path / "out", progress=False)
    msg = str(exc.value)
    assert msg.startswith(f"{design}: base 'u': utterance {xml}: ") and "f1:greting" in msg
    res = CliRunner().invoke(stimuli, ["build", str(design), "-o", str(tmp_path / "out2")])
    assert res.exit_code == 2 and "f1:greting match no lexicon gesture" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "out2" / "manifest.json").exists()


@pytest.mark.parametrize("profile_line, expected", [("", "paper-2005"), ('profile = "paper-2005"', "paper-2005"),
                                                    ('profile = "refined"', "refined")])
def test_the_designs_profile_wins_over_the_agents(tmp_path: Path, profile_line: str, expected: str) -> None:
    """reserved.toml asks for refined; a design's profile (default paper-2005) is passed explicitly
    to synthesis, so every clip of the design is made with one profile whatever its agents say."""
    from stimuli.build import synthesize_clip

    agent = Path(__file__).resolve().parents[2] / "examples" / "agents" / "reserved.toml"
    d = load_design(write_design(tmp_path / "d.toml", f"""
        name = "t"
        seed = 1
        {profile_line}
        dimensions = ["spc"]
        magnitudes = [1.0]

        [[bases]]
        id = "g"
        gesture = "beat_down"
        agent = "{agent}"

        [[bases]]
        id = "u"
        utterance = "{agent.parents[1] / 'utterances' / 'greeting.xml'}"
        agent = "{agent}"
        """))
    clips = {c.base: c for c in d.clips()}
    for base in ("g", "u"):
        anim = synthesize_clip(d, clips[base])
        assert anim.meta["profile"] == expected and anim.meta["agent"] == "reserved", base
