"""Study config: defaults, the shipped smoke config, and line-numbered errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from study_app.config import ConfigError, StudyConfig, load_config, parse_config

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def test_defaults_offer_twelve_options_plus_no_difference() -> None:
    cfg = StudyConfig()
    opts = cfg.options
    assert len(opts) == 13 and cfg.n_options == 13
    assert {(o.dimension, o.direction) for o in opts[:12]} == {
        (d, s) for d in ("oac", "spc", "tmp", "flt", "pwr", "rep") for s in (1, -1)}
    assert opts[-1].dimension is None and opts[-1].label == "no difference"
    assert len({o.key for o in opts}) == 13  # every option has its own keyboard shortcut
    spc = {o.direction: o.label for o in opts if o.dimension == "spc"}
    assert spc == {1: "bigger, wider movements", -1: "smaller, more contracted movements"}


def test_without_no_difference_twelve_options() -> None:
    cfg = parse_config({"study": {"no_difference": False, "catch_trials": 0}})
    assert cfg.n_options == 12


def test_smoke_config_loads_and_points_next_to_itself() -> None:
    cfg = load_config(ROOT / "examples" / "studies" / "smoke.toml")
    assert cfg.stimuli == ROOT / "examples" / "studies" / "../../build/smoke"
    # must-watch study: a low floor from playback end (docs/analysis.md), not 800 ms
    assert cfg.exclusions.rt_floor_ms == 300 and cfg.exclusions.require_complete is True
    assert cfg.exclusions.rt_origin == "playback_end" and cfg.must_watch
    assert cfg.catch_trials >= 1 and cfg.practice_trials >= 1


def test_relative_stimuli_resolved_against_config_file(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, '[study]\nstimuli = "stim"\n'))
    assert cfg.stimuli == tmp_path / "stim"


def test_exclusions_and_labels_are_read(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "[exclusions]\nmin_catch_accuracy = 0.75\nrt_floor_ms = 500\n"
                                      '[options.spc]\nplus = "huge"\n'))
    assert cfg.exclusions.min_catch_accuracy == 0.75 and cfg.exclusions.rt_floor_ms == 500.0
    assert cfg.exclusions.max_speeder_fraction == 0.25  # default kept
    assert cfg.label_of("spc", 1) == "huge" and cfg.label_of("spc", -1).startswith("smaller")


def test_rt_origin_and_trusted_proxies_are_read(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, '[exclusions]\nrt_origin = "trial_shown"\n[server]\ntrusted_proxies = 2\n'))
    assert cfg.exclusions.rt_origin == "trial_shown" and cfg.trusted_proxies == 2
    assert load_config(write(tmp_path, "")).trusted_proxies == 0  # default: X-Forwarded-For not believed
    with pytest.raises(ConfigError, match=r":3: exclusions.rt_origin: must be one of 'playback_end', "
                                          r"'trial_shown', got 'shown'"):
        load_config(write(tmp_path, '[exclusions]\nrt_floor_ms = 300\nrt_origin = "shown"\n'))
    with pytest.raises(ConfigError, match=r":2: server.trusted_proxies: must be an integer in \[0, 10\], got 11"):
        load_config(write(tmp_path, "[server]\ntrusted_proxies = 11\n"))
    with pytest.raises(ConfigError, match=r"server: unknown key 'trusted_proxy'; allowed: trusted_proxies"):
        load_config(write(tmp_path, "[server]\ntrusted_proxy = 1\n"))


@pytest.mark.parametrize(("text", "line", "words"), [
    ('[study]\ntitle = "x"\nreplay_limit = -1\n', 3, "replay_limit"),
    ('[study]\n\ntrials_per_participant = "ten"\n', 3, "must be an integer in [0, 10000], got 'ten'"),
    ("[study]\nreplay_limt = 2\n", 2, "unknown key"),
    ("[exclusions]\nmin_catch_accuracy = 1.5\n", 2, "min_catch_accuracy"),
    ('[options.spc]\nbigger = "x"\n', 2, "unknown key 'bigger'; allowed: plus, minus"),
    ("[optoins]\n", 1, "unknown table"),
    ("[study]\nmust_watch = 1\n", 2, "must be true or false, got 1"),
    ("[study]\nno_difference = false\ncatch_trials = 2\n", 3, "no difference"),
    ('[study]\nredirect_url = "ftp://x"\n', 2, "redirect_url"),
    ("[study]\ndesktop_only = 1\n", 2, "study.desktop_only: must be true or false"),
    ("[study]\ntitle = \"x\"\nmin_viewport_width = -5\n", 3, "study.min_viewport_width"),
    ("[study]\nmin_viewport_height = 720.5\n", 2, "study.min_viewport_height: must be an integer in [0, 10000], got 720.5"),
])
def test_errors_name_file_line_and_cause(tmp_path: Path, text: str, line: int, words: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}:{line}:"), msg
    assert words in msg


def test_invalid_toml_reports_parser_line(tmp_path: Path) -> None:
    p = write(tmp_path, '[study]\ntitle = "unterminated\n')
    with pytest.raises(ConfigError, match=r"study\.toml:2: malformed TOML"):
        load_config(p)


def test_exclusion_bounds_are_the_analysis_bounds(tmp_path: Path) -> None:
    """One definition of [exclusions]: the app refuses exactly what the analysis refuses."""
    from analysis.exclude import EXCLUSIONS, ExclusionRules, ExclusionRulesError

    for value in (600_000, 600_001, -1, 0.5):
        body = f"[exclusions]\nrt_floor_ms = {value}\n"
        try:
            ExclusionRules.from_mapping({"rt_floor_ms": value})
            analysis_ok = True
        except ExclusionRulesError:
            analysis_ok = False
        try:
            load_config(write(tmp_path, body))
            app_ok = True
        except ConfigError:
            app_ok = False
        assert app_ok == analysis_ok, value
    assert load_config(write(tmp_path, "")).exclusions == ExclusionRules()
    assert set(EXCLUSIONS.fields) == set(ExclusionRules.__dataclass_fields__)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"nope\.toml: file not found"):
        load_config(tmp_path / "nope.toml")


def test_device_rules_default_off_and_are_read(tmp_path: Path) -> None:
    assert (StudyConfig().desktop_only, StudyConfig().min_viewport_width, StudyConfig().min_viewport_height) == (
        False, 0, 0)
    cfg = load_config(write(tmp_path, "[study]\ndesktop_only = true\nmin_viewport_width = 1024\n"
                                      "min_viewport_height = 600\n"))
    assert (cfg.desktop_only, cfg.min_viewport_width, cfg.min_viewport_height) == (True, 1024, 600)
