"""The set-based paradigms' participant pages in a real Chromium: intent_ranking, pairwise_preference
and rating, each at 1280x720 (mouse) and 390x844 (touch), with a reload in the middle (the run
resumes at the right trial and introduces its block again); the answers the export holds are the
ones entered through the widgets. Also: the ranking widget by keyboard alone, an untouched slider
that cannot be submitted, a mixed session (study 1 then intent_ranking), and the sound rule
(never two clips playing at once, study 1 included). SQLite and PostgreSQL, like test_browser.py.

Set GESTURELAB_SCREENSHOTS=DIR to keep a screenshot of each paradigm's trial page
(DIR/trial-intent_ranking.png, trial-pairwise_preference.png, trial-rating.png, at 1280x720, and
DIR/trial-<paradigm>-phone.png). The fixture clips are 64x48 test patterns: for the docs, point
GESTURELAB_SCREENSHOT_SETS at a directory holding one real built set per paradigm
(DIR/intent_ranking, ...; docs/study-app.md, "The set-based paradigms' pages"):

    GESTURELAB_SCREENSHOTS=docs/img GESTURELAB_SCREENSHOT_SETS=build/sets \
        .venv/bin/python -m pytest tests/study_app/test_browser_paradigms.py -k "screenshot and sqlite"
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
import requests

from study_app import create_app
from study_app.export import export_rows, export_set_rows
from study_app.models import Participant, Response, Trial
from study_app.state import app_state

pytestmark = [pytest.mark.browser, pytest.mark.slow]
SHOTS = os.environ.get("GESTURELAB_SCREENSHOTS")
SHOT_SETS = os.environ.get("GESTURELAB_SCREENSHOT_SETS")
PARADIGMS = ("intent_ranking", "pairwise_preference", "rating")
DESKTOP = {"viewport": {"width": 1280, "height": 720}}
PHONE = {"viewport": {"width": 390, "height": 844}, "device_scale_factor": 2, "is_mobile": True, "has_touch": True}
INSTRUCTIONS = {"intent_ranking": "Rank the clips by how well they fit.",
                "pairwise_preference": "Say which clip you prefer.", "rating": "Rate every clip."}

# Counts, every 15 ms, the moments at which more than one clip of the trial plays.
MONITOR = """(() => { window.__overlap = 0; window.__together = 0;
  setInterval(() => { const n = [...document.querySelectorAll('#step-set video, #step-trial video')]
      .filter(v => !v.paused && !v.ended && v.currentTime > 0).length;
    if (n > 1) { window.__overlap += 1; } }, 15); })();"""
# A browser's autoplay policy (this Chromium runs with no-user-gesture-required): no unmuted play()
# before the participant has pressed something in this document. (Chromium keeps the activation
# over a same-origin reload; a restored tab or a return from another site has none.)
POLICY = """(() => { const play = HTMLMediaElement.prototype.play; let touched = false;
  for (const ev of ['pointerdown', 'keydown']) { addEventListener(ev, () => { touched = true; }, true); }
  HTMLMediaElement.prototype.play = function () {
    if (!this.muted && !touched) { return Promise.reject(new DOMException('needs a gesture', 'NotAllowedError')); }
    return play.call(this); }; })();"""
# The test's ear for the sound check (as in test_browser.py: Chromium runs muted here).
EAR = """(() => { window.__beeps = 0; const C = window.AudioContext; const make = C.prototype.createOscillator;
  C.prototype.createOscillator = function () { const o = make.call(this); const start = o.start.bind(o);
    o.start = function (...a) { window.__beeps += 1; return start(...a); }; return o; }; })();"""


def helpers_question(paradigm: str) -> str:
    return {"intent_ranking": "Which fits best?", "pairwise_preference": "Which looks more natural?",
            "rating": "How natural?"}[paradigm]


def block_config(helpers: Any, paradigm: str, **block: Any) -> dict[str, Any]:
    cfg = helpers.study_config(practice_trials=1)
    cfg["blocks"] = [{"name": f"{paradigm}-block", "paradigm": paradigm, "instructions": INSTRUCTIONS[paradigm],
                      "practice_trials": 1, "trials": 2, **block}]
    return cfg


def sqlite_only(db_url: str) -> None:
    """Behaviour of the page itself (controls, playback, sound): once, on SQLite. What depends on
    the database (every paradigm stored and resumed, the mixed session) runs on both."""
    if "sqlite" not in db_url:
        pytest.skip("page behaviour: tested once, on SQLite")


@pytest.fixture()
def serve_app(db_url: str, helpers: Any) -> Any:
    made: list[Any] = []

    def serve(cfg: dict[str, Any], stimuli: Path) -> Any:
        app = create_app(cfg, stimuli_dir=stimuli, db_url=db_url, testing=True)
        srv = helpers.ServedApp(app)
        made.append(srv)
        return srv

    yield serve
    for s in made:
        s.close()
        app_state(s.app).db.dispose()


def press(page: Any, sel: str, tap: bool, **kw: Any) -> None:
    (page.tap if tap else page.click)(sel, **kw)


def join(page: Any, url: str, ext: str, tap: bool = False, sound: bool = False) -> None:
    """Pre-flight (a set-only study has no example clip to play: the page asks at once), consent
    and the (empty) demographics."""
    page.goto(f"{url}/?PROLIFIC_PID={ext}")
    page.wait_for_selector("#step-preflight:not([hidden])")
    if page.is_visible("#preflight-play"):
        press(page, "#preflight-play", tap)
    page.wait_for_selector("#preflight-yes:visible", timeout=20000)
    press(page, "#preflight-yes", tap)
    if sound:
        page.wait_for_selector("#step-sound:not([hidden])")
        page.evaluate("window.__beeps = 0")
        page.click("#sound-play")
        page.wait_for_selector("#sound-ask:not([hidden])", timeout=10000)
        page.click(f"#sound-choices button[data-count='{page.evaluate('window.__beeps')}']")
    page.wait_for_selector("#step-consent:not([hidden])")
    page.check("#consent-box")
    press(page, "#consent-go", tap)
    page.wait_for_selector("#step-demographics:not([hidden])")
    press(page, "#demo-go", tap)


def pid_of(app: Any, ext: str) -> str:
    with app_state(app).db.reading() as s:
        return str(s.query(Participant).filter_by(external_id=ext).one().id)


def first_unanswered(app: Any, pid: str) -> str:
    with app_state(app).db.reading() as s:
        answered = {r.trial_id for r in s.query(Response).filter_by(participant_id=pid)}
        trials = s.query(Trial).filter_by(participant_id=pid, video_failed=False).order_by(Trial.index).all()
        return next(t.id for t in trials if t.id not in answered)


def n_clips(page: Any) -> int:
    return int(page.locator("#set-clips .set-clip").count())


def fill(page: Any, paradigm: str, k: int, tap: bool) -> dict[str, Any]:
    """Answer the shown set trial through its widget (the k-th answer of the run, so answers
    differ between trials); returns the answer as the export should hold it."""
    n = n_clips(page)
    if paradigm == "intent_ranking":
        ranks = [(pos + k) % n + 1 for pos in range(n)]
        belief = [(pos + 2 * k) % 7 + 1 for pos in range(n)]
        has_belief = page.locator("input[name^=belief-]").count() > 0
        if page.locator("input[name=best]").count():
            press(page, f"label[for=best-{k % n}]", tap)
        for pos in range(n):
            if page.locator(f"input[name=rank-{pos}]").count():
                press(page, f"label[for=rank-{pos}-{ranks[pos]}]", tap)
            if has_belief:
                press(page, f"label[for=belief-{pos}-{belief[pos]}]", tap)
        return {"ranks": ranks, "believability": belief}
    if paradigm == "pairwise_preference":
        choice = [-2, 1, 0, 2, -1][k % 5]
        press(page, f"label[for=choice-{str(choice).replace('-', 'm')}]", tap)
        reasons = []
        if k % 2 == 0 and page.locator("#reason-0").count():
            press(page, "label[for=reason-0]", tap)
            reasons.append(page.get_attribute("#reason-0", "value"))
        return {"choice": choice, "reasons": reasons}
    ratings = []
    for pos in range(n):
        if not page.locator(f"#rate-{pos}[type=range]").count():  # a Likert scale
            scale = page.locator(f"input[name=rate-{pos}]").count()
            press(page, f"label[for=rate-{pos}-{(pos + k) % scale + 1}]", tap)
            ratings.append(float((pos + k) % scale + 1))
            continue
        box = page.locator(f"#rate-{pos}").bounding_box()
        frac = [0.1, 0.35, 0.6, 0.85][(pos + k) % 4]
        press(page, f"#rate-{pos}", tap, position={"x": box["width"] * frac, "y": box["height"] / 2})
        shown = page.inner_text(f"#rate-{pos}-out")
        assert shown.isdigit() and shown == page.input_value(f"#rate-{pos}")
        ratings.append(float(shown))
    return {"ratings": ratings}


def submit(page: Any, tap: bool) -> str:
    page.wait_for_selector("body[data-step=set][data-answerable]", timeout=20000)
    tid = page.get_attribute("body", "data-trial")
    press(page, "#set-submit", tap)
    page.wait_for_function("(t) => document.body.dataset.step !== 'set' || document.body.dataset.trial !== t",
                           arg=tid, timeout=10000)
    return str(tid)


def stored(app: Any, pid: str) -> list[Response]:
    with app_state(app).db.reading() as s:
        rows = (s.query(Response).join(Trial, Trial.id == Response.trial_id)
                .filter(Response.participant_id == pid).order_by(Trial.index).all())
        s.expunge_all()
        return rows


def check_export(db_url: str, paradigm: str, pid: str, entered: list[dict[str, Any]]) -> None:
    rows = [r for r in export_set_rows(db_url, paradigm) if r["participant_id"] == pid]
    trials = sorted({r["trial_index"] for r in rows})
    assert len(trials) == len(entered)
    for index, want in zip(trials, entered, strict=True):
        mine = sorted((r for r in rows if r["trial_index"] == index), key=lambda r: r.get("position", 0))
        if paradigm == "intent_ranking":
            assert [r["rank"] for r in mine] == want["ranks"]
            assert [r["believability"] for r in mine] == want["believability"]
            assert [r["best"] for r in mine] == [rank == 1 for rank in want["ranks"]]
        elif paradigm == "pairwise_preference":
            (row,) = mine
            assert row["choice"] == want["choice"] and row["reasons"] == ";".join(want["reasons"])
        else:
            assert [r["rating"] for r in mine] == want["ratings"]


@pytest.mark.parametrize("device", ["desktop", "phone"])
@pytest.mark.parametrize("paradigm", PARADIGMS)
def test_a_participant_answers_every_paradigm_with_a_reload(browser: Any, serve_app: Any, paradigm_dirs: Any,
                                                            helpers: Any, db_url: str, paradigm: str,
                                                            device: str) -> None:
    tap = device == "phone"
    n_test = 1 if tap else 2  # a phone plays the clips one after the other: fewer trials, same paths
    srv = serve_app(block_config(helpers, paradigm, trials=n_test), paradigm_dirs[paradigm])
    ctx = browser.new_context(**(PHONE if tap else DESKTOP))
    page = ctx.new_page()
    page.add_init_script(MONITOR)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    ext = f"{paradigm}-{device}"
    entered: list[dict[str, Any]] = []
    try:
        join(page, srv.url, ext, tap=tap)
        pid = pid_of(srv.app, ext)
        for k in range(1 + n_test):  # the practice trial, then the test trials
            if k == 0 or k == 1:  # the block's introduction: at its start, and again after the reload
                page.wait_for_selector("body[data-step=block]", timeout=10000)
                assert page.evaluate("document.activeElement.id") == "block-title"
                assert INSTRUCTIONS[paradigm] in page.inner_text("#step-block")
                assert ("practice" in page.inner_text("#block-practice")) == (k == 0)
                press(page, "#block-go", tap)
            page.wait_for_selector("body[data-step=set]")
            assert page.get_attribute("body", "data-trial") == first_unanswered(srv.app, pid)
            assert page.evaluate("document.activeElement.id") == "set-kind"
            heading = page.inner_text("#set-kind")
            assert heading.startswith("Practice 1 of 1") if k == 0 else heading.startswith(f"Trial {k} of {n_test}")
            assert page.inner_text("#set-question") == helpers_question(paradigm)
            if paradigm == "intent_ranking":
                assert "plain words" in page.inner_text("#set-label")
            n = n_clips(page)
            assert n == {"intent_ranking": 3, "pairwise_preference": 2, "rating": 4}[paradigm]
            assert page.is_disabled("#set-submit")
            if tap:  # a phone plays its stacked clips one after the other: watch, then answer
                page.wait_for_selector("body[data-watched]", timeout=20000)
            entered.append(fill(page, paradigm, k, tap))
            if tap:  # stacked, in screen order, no horizontal scrolling
                ys = [page.locator(f"#set-video-{i}").bounding_box()["y"] for i in range(n)]
                assert ys == sorted(ys) and len(set(ys)) == n
                assert page.evaluate("document.documentElement.scrollWidth") <= 390
            else:  # side by side
                ys = {round(page.locator(f"#set-video-{i}").bounding_box()["y"]) for i in range(n)}
                assert len(ys) == 1
            page.wait_for_selector("body[data-answerable]", timeout=20000)
            submit(page, tap)
            if k == 0:
                page.reload()
        page.wait_for_selector("#step-questionnaire:not([hidden])", timeout=10000)
        press(page, "#q-go", tap)
        page.wait_for_selector("#step-done:not([hidden])")
        assert page.inner_text("#completion-code") == "DONE123"
        overlap = page.evaluate("window.__overlap")
    finally:
        ctx.close()
    assert errors == []
    # a phone plays its stacked clips one after the other; a desktop side by side together
    assert (overlap == 0) if tap else (overlap > 0)
    check_export(db_url, paradigm, pid, entered)
    for r in stored(srv.app, pid):
        pb = r.playback
        assert min(pb["watched"]) >= 0.95 and min(pb["visible"]) >= 0.95, pb
        assert pb["replays"] == [0] * len(pb["replays"])
        assert r.rt_shown_ms >= r.rt_ms >= 0 and r.screen_width == (390 if tap else 1280)


def test_the_ranking_works_by_keyboard_alone(browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any,
                                             db_url: str) -> None:
    """Tab from control to control, Space and the arrow keys inside a radio group, Enter on a
    button: the whole ranking trial (believability included) without a pointer."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "intent_ranking", trials=1), paradigm_dirs["intent_ranking"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "keys")
        pid = pid_of(srv.app, "keys")

        def tab_to(selector: str) -> None:
            for _ in range(40):
                page.keyboard.press("Tab")
                if page.evaluate("(s) => document.activeElement.matches(s)", selector):
                    return
            raise AssertionError(f"Tab never reached {selector}")

        entered = []
        for k in range(2):
            page.wait_for_selector("body[data-step=block]" if k == 0 else "body[data-step=set]")
            if k == 0:
                tab_to("#block-go")
                page.keyboard.press("Enter")
                page.wait_for_selector("body[data-step=set]")
            page.wait_for_selector("body[data-watched]", timeout=20000)
            n = n_clips(page)
            ranks = [n - pos for pos in range(n)]  # the last clip fits best
            belief = [(pos + k) % 7 + 1 for pos in range(n)]
            for pos in range(n):
                # an unranked group: Tab focuses its first radio; Space picks it, each arrow the next
                tab_to(f"input[name=rank-{pos}]")
                if ranks[pos] == 1:
                    page.keyboard.press("Space")
                for _ in range(ranks[pos] - 1):
                    page.keyboard.press("ArrowRight")
                tab_to(f"input[name=belief-{pos}]")
                page.keyboard.press("Space")
                for _ in range(belief[pos] - 1):
                    page.keyboard.press("ArrowRight")
            assert [page.evaluate(f"document.querySelector('input[name=rank-{p}]:checked').value")
                    for p in range(n)] == [str(r) for r in ranks]
            tab_to("#set-submit")
            tid = page.get_attribute("body", "data-trial")
            page.keyboard.press("Enter")
            page.wait_for_function("(t) => document.body.dataset.trial !== t || document.body.dataset.step !== 'set'",
                                   arg=tid, timeout=10000)
            entered.append({"ranks": ranks, "believability": belief})
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    check_export(db_url, "intent_ranking", pid, entered)


def test_a_rank_taken_by_another_clip_is_moved_not_duplicated(browser: Any, serve_app: Any, paradigm_dirs: Any,
                                                               helpers: Any, db_url: str) -> None:
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "intent_ranking", trials=1), paradigm_dirs["intent_ranking"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "mover")
        page.click("#block-go")
        page.wait_for_selector("body[data-watched]", timeout=20000)
        for pos, rank in ((0, 1), (1, 2), (2, 3)):
            page.click(f"label[for=rank-{pos}-{rank}]")
            page.click(f"label[for=belief-{pos}-4]")
        assert not page.is_disabled("#set-submit")
        page.click("label[for=rank-2-1]")  # clip 3 takes rank 1: clip 1 loses it
        assert page.evaluate("document.querySelectorAll('input[name=rank-0]:checked').length") == 0
        assert page.is_disabled("#set-submit")
        assert "rank" in page.inner_text("#set-hint")
    finally:
        ctx.close()


def test_an_untouched_slider_cannot_be_submitted(browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any,
                                                 db_url: str) -> None:
    """The sliders start with no value (thumb hidden, value blank); with one left untouched the
    Submit stays disabled, and a forced submit stores nothing and names what is missing."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "rating", trials=1, practice_trials=0), paradigm_dirs["rating"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "slider")
        pid = pid_of(srv.app, "slider")
        page.click("#block-go")
        page.wait_for_selector("body[data-step=set]")
        n = n_clips(page)
        for pos in range(n):
            assert page.get_attribute(f"#rate-{pos}", "class") == "untouched"
            assert page.inner_text(f"#rate-{pos}-out") == "\u2013"
            assert page.get_attribute(f"#rate-{pos}", "aria-valuetext") == "not rated yet"
        page.wait_for_selector("body[data-watched]", timeout=20000)  # every clip played to its end
        for pos in range(n - 1):
            page.click(f"#rate-{pos}", position={"x": 10 + 20 * pos, "y": 14})
        assert page.is_disabled("#set-submit") and page.get_attribute("body", "data-answerable") is None
        assert "slider" in page.inner_text("#set-hint")
        page.evaluate("document.getElementById('set-form').requestSubmit()")
        page.wait_for_timeout(300)
        assert "slider" in page.inner_text("#set-error")
        assert stored(srv.app, pid) == []
        # by keyboard: the last slider, focused and moved with an arrow key, counts as touched
        page.focus(f"#rate-{n - 1}")
        page.keyboard.press("ArrowRight")
        assert page.inner_text(f"#rate-{n - 1}-out") == "51"
        entered = [float(page.input_value(f"#rate-{p}")) for p in range(n)]
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    check_export(db_url, "rating", pid, [{"ratings": entered}])


def test_a_422_shows_its_detail(browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any, db_url: str) -> None:
    """The server's refusal is shown (role=alert), and the answer can be sent again."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "pairwise_preference", trials=1, practice_trials=0),
                    paradigm_dirs["pairwise_preference"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    refused: list[str] = []

    def once(route: Any) -> None:
        if route.request.method == "POST" and not refused:
            refused.append(route.request.url)
            route.fulfill(status=422, content_type="application/json",
                          body=json.dumps({"error": "must_watch", "detail": "every clip must be watched (test)"}))
        else:
            route.continue_()

    try:
        page.route("**/api/v1/trials/*/response", once)
        join(page, srv.url, "refused")
        page.click("#block-go")
        page.wait_for_selector("body[data-watched]", timeout=20000)
        page.click("label[for=choice-1]")
        page.click("#set-submit")
        page.wait_for_selector("#set-error:has-text('every clip must be watched (test)')")
        assert page.get_attribute("#set-error", "role") == "alert"
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    assert len(refused) == 1


def test_a_mixed_session_study_1_then_intent_ranking_in_the_browser(browser: Any, paradigm_dirs: Any,
                                                                    stimuli_dir: Path, serve_app: Any,
                                                                    helpers: Any, db_url: str) -> None:
    cfg = helpers.study_config(trials_per_participant=2, practice_trials=1, catch_trials=0, attention_trials=0)
    cfg["blocks"] = [{"name": "study1", "paradigm": "dimension_choice", "instructions": "First part."},
                     {"name": "study2", "paradigm": "intent_ranking", "stimuli": str(paradigm_dirs["intent_ranking"]),
                      "practice_trials": 1, "trials": 1, "instructions": "Second part."}]
    srv = serve_app(cfg, stimuli_dir)
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "mixed")
        pid = pid_of(srv.app, "mixed")
        # study 1's introduction is its instructions step (the worked examples), as part 1 of 2
        page.wait_for_selector("#step-instructions:not([hidden])")
        assert page.inner_text("#instructions-title").startswith("Part 1 of 2")
        assert page.inner_text("#instructions-text") == "First part."
        page.click("#instructions-go")
        cfg1 = app_state(srv.app).cfg
        for _ in range(3):
            page.wait_for_selector("body[data-step=trial][data-answerable]", timeout=20000)
            tid = page.get_attribute("body", "data-trial")
            assert page.inner_text("#trial-kind").startswith("Part 1 of 2")
            dim, direction = helpers.answer_of(srv.app, tid)
            page.keyboard.press(next(o.key for o in cfg1.options if o.dimension == dim and o.direction == direction))
            page.wait_for_function("(t) => document.body.dataset.step !== 'trial' || document.body.dataset.trial !== t",
                                   arg=tid, timeout=10000)
            if page.get_attribute("body", "data-step") == "feedback":
                page.keyboard.press("Enter")
        page.wait_for_selector("body[data-step=block]")
        assert page.inner_text("#block-title").startswith("Part 2 of 2")
        assert "Second part." in page.inner_text("#block-text")
        page.click("#block-go")
        entered = []
        for k in range(2):
            page.wait_for_selector("body[data-step=set]")
            assert page.inner_text("#set-kind").startswith("Part 2 of 2")
            entered.append(fill(page, "intent_ranking", k, False))
            submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
        page.click("#q-go")
        page.wait_for_selector("#step-done:not([hidden])")
    finally:
        ctx.close()
    assert len([r for r in export_rows(db_url) if r["participant_id"] == pid]) == 3
    check_export(db_url, "intent_ranking", pid, entered)


@pytest.fixture()
def sound_sets(paradigm_dirs: Any, stimuli_dir: Path, tmp_path: Path, helpers: Any) -> Any:
    """The pairwise set and the study-1 set with every clip marked as carrying sound."""
    return {"pairwise_preference": helpers.with_sound(paradigm_dirs["pairwise_preference"], tmp_path / "pw"),
            "dimension_choice": helpers.with_sound(stimuli_dir, tmp_path / "s1")}


def test_with_sound_never_two_clips_play_at_once(browser: Any, serve_app: Any, sound_sets: Any,
                                                 helpers: Any, db_url: str) -> None:
    """A study with sound, desktop (side by side): the clips play one after the other, unmuted, and
    starting one pauses the other: on the set pages and on study 1's."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "pairwise_preference", trials=1, practice_trials=0),
                    sound_sets["pairwise_preference"])
    assert srv.app.test_client().get("/api/v1/study").get_json()["sound"] is True
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    page.add_init_script(EAR)
    page.add_init_script(MONITOR)
    state = "() => [0, 1].map(i => { const v = document.getElementById('set-video-' + i); " \
            "return {paused: v.paused, ended: v.ended, muted: v.muted, t: v.currentTime}; })"
    try:
        join(page, srv.url, "loud", sound=True)
        page.click("#block-go")
        page.wait_for_function("() => { const v = document.getElementById('set-video-0'); "
                               "return v && !v.paused && v.currentTime > 0; }", timeout=20000)
        first, second = page.evaluate(state)
        assert not first["muted"] and not second["muted"]
        assert second["paused"] and second["t"] == 0  # waits for the first
        page.wait_for_function("() => !document.getElementById('set-video-1').paused", timeout=20000)
        first, second = page.evaluate(state)
        assert first["paused"] and not second["paused"]
        # the participant starts clip 1 again while clip 2 plays: clip 2 pauses
        page.click("#set-play-0")
        page.wait_for_function("() => !document.getElementById('set-video-0').paused", timeout=5000)
        first, second = page.evaluate(state)
        assert second["paused"] and not first["paused"]
        page.click("#set-play-1")  # clip 2 had not ended: starting it again is watching, not a replay
        page.wait_for_selector("body[data-watched]", timeout=20000)
        page.click("label[for=choice-m2]")
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
        assert page.evaluate("window.__overlap") == 0
    finally:
        ctx.close()
    (r,) = stored(srv.app, pid_of(srv.app, "loud"))
    assert r.playback["replays"] == [1, 0] and json.loads(json.dumps(r.answer)) == {"choice": -2, "reasons": []}

    # study 1 with sound, side by side: A then B, never together; after a reload (no gesture yet,
    # so no unmuted autoplay) a button starts them
    srv1 = serve_app(helpers.study_config(trials_per_participant=1, practice_trials=0, catch_trials=0,
                                          attention_trials=0), sound_sets["dimension_choice"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    for script in (EAR, MONITOR, POLICY):
        page.add_init_script(script)
    playing = "(id) => { const v = document.getElementById(id); return !v.paused && v.currentTime > 0; }"
    try:
        join(page, srv1.url, "loud1", sound=True)
        page.wait_for_selector("#step-instructions:not([hidden])")
        page.click("#instructions-go")
        page.wait_for_function(playing, arg="video-left", timeout=20000)
        assert page.evaluate("() => [document.getElementById('video-right').paused, "
                             "document.getElementById('video-left').muted]") == [True, False]
        page.wait_for_function(playing, arg="video-right", timeout=20000)
        assert page.evaluate("document.getElementById('video-left').paused")
        page.reload()
        page.wait_for_selector("#start-clips:visible", timeout=10000)
        assert page.evaluate("document.getElementById('video-left').paused")
        page.click("#start-clips")
        page.wait_for_function(playing, arg="video-left", timeout=10000)
        page.wait_for_selector("body[data-answerable]", timeout=20000)
        assert page.is_hidden("#start-clips")
        assert page.evaluate("window.__overlap") == 0
    finally:
        ctx.close()


def test_clips_played_off_screen_must_be_watched_again_and_replays_are_limited_per_clip(
        browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any, db_url: str) -> None:
    """A tall element pushes the clips below the viewport while they play (and the test keeps the
    page scrolled up, against the page scrolling each clip into view): they "end", but the
    answer stays refused and the page names the clips to watch again; pressing their Play is not
    a replay. Then one replay of clip 1 uses up its limit (1) and only its own."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "rating", trials=1, practice_trials=0, instructions="Rate."),
                    paradigm_dirs["rating"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "pushed")
        pid = pid_of(srv.app, "pushed")
        page.evaluate("""() => { const d = document.createElement('div'); d.id = 'pusher';
                                 d.style.height = '3000px'; document.getElementById('step-set').prepend(d); }""")
        page.click("#block-go")
        # the page scrolls a clip into view as it starts it: keep scrolling back up while they play
        page.evaluate("() => { window.__pin = setInterval(() => window.scrollTo(0, 0), 10); }")
        n = 4
        page.wait_for_function("(n) => [...Array(n).keys()].every(i => document.getElementById('set-video-' + i).ended)",
                               arg=n, timeout=20000)
        page.wait_for_selector("body[data-offscreen]")
        assert "Clip 1, Clip 2, Clip 3, Clip 4 played while off the screen" in page.inner_text("#set-hint")
        # the clips have ended off the screen: stop pinning the scroll before clicking the sliders
        # (a page scrolled back every 10 ms moves them under the pointer: flaky under load)
        page.evaluate("() => clearInterval(window.__pin)")
        for pos in range(n):
            page.click(f"#rate-{pos}", position={"x": 30 + 10 * pos, "y": 14})
        assert page.is_disabled("#set-submit")
        page.evaluate("() => { document.getElementById('pusher').remove(); window.scrollTo(0, 0); }")
        for pos in range(n):  # one at a time: clips that did not fit the screen play one after the other
            assert page.inner_text(f"#set-play-{pos}") == "Play"
            page.click(f"#set-play-{pos}")
            page.wait_for_function("(i) => document.getElementById('set-video-' + i).ended", arg=pos, timeout=10000)
        page.wait_for_selector("body[data-watched]", timeout=20000)
        limit = app_state(srv.app).cfg.replay_limit
        for _ in range(limit):
            page.click("#set-play-0")
            page.wait_for_function("() => document.getElementById('set-video-0').ended", timeout=10000)
        assert page.is_disabled("#set-play-0") and "0 left" in page.inner_text("#set-play-0")
        assert not page.is_disabled("#set-play-1")
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    (r,) = stored(srv.app, pid)
    assert r.playback["replays"] == [limit, 0, 0, 0]
    assert min(r.playback["visible"]) >= 0.95 and min(r.playback["watched"]) >= 0.95


@pytest.mark.parametrize(("paradigm", "settings"), [
    ("intent_ranking", {"response": "best", "believability": False}),
    ("pairwise_preference", {"scale": "2afc", "reasons": []}),
    ("rating", {"scale": "likert7"}),
])
def test_the_other_scales(browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any, db_url: str,
                          tmp_path: Path, paradigm: str, settings: dict[str, Any]) -> None:
    """"best" instead of a ranking, 2AFC instead of five levels, a 7-point scale instead of the
    slider: no default either, and what is entered is stored."""
    sqlite_only(db_url)
    import shutil

    root = tmp_path / paradigm
    shutil.copytree(paradigm_dirs[paradigm], root)
    m = json.loads((root / "manifest.json").read_text())
    m["paradigm_settings"] = {**m["paradigm_settings"], **settings}
    (root / "manifest.json").write_text(json.dumps(m))
    srv = serve_app(block_config(helpers, paradigm, trials=1, practice_trials=0), root)
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    try:
        join(page, srv.url, "scales")
        pid = pid_of(srv.app, "scales")
        page.click("#block-go")
        page.wait_for_selector("body[data-step=set]")
        assert page.evaluate("document.querySelectorAll('#step-set input:checked').length") == 0
        n = n_clips(page)
        if paradigm == "intent_ranking":
            assert page.locator("input[name^=rank-], input[name^=belief-]").count() == 0
            assert page.locator("input[name=best]").count() == n
            page.click("label[for=best-1]")
            want: dict[str, Any] = {"best": 1}
        elif paradigm == "pairwise_preference":
            assert page.locator("input[name=choice]").count() == 2 and page.locator("#set-extra input").count() == 0
            page.click("label[for=choice-1]")
            want = {"choice": 1}  # no reasons to give: none sent
        else:
            assert page.locator("input[type=range]").count() == 0
            for pos in range(n):
                assert page.locator(f"input[name=rate-{pos}]").count() == 7
                page.click(f"label[for=rate-{pos}-{pos + 3}]")
            want = {"ratings": [pos + 3 for pos in range(n)]}
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    (r,) = stored(srv.app, pid)
    assert r.answer == want
    rows = [x for x in export_set_rows(db_url, paradigm) if x["participant_id"] == pid]
    if paradigm == "intent_ranking":
        assert [x["best"] for x in rows] == [pos == 1 for pos in range(n)] and all(x["rank"] is None for x in rows)
    elif paradigm == "rating":
        assert [x["rating"] for x in rows] == want["ratings"] and {x["scale"] for x in rows} == {"likert7"}


@pytest.mark.skipif(not SHOTS, reason="only with GESTURELAB_SCREENSHOTS=DIR")
@pytest.mark.parametrize("device", ["desktop", "phone"])
@pytest.mark.parametrize("paradigm", PARADIGMS)
def test_screenshot_of_each_paradigms_trial_page(browser: Any, serve_app: Any, paradigm_dirs: Any, helpers: Any,
                                                 db_url: str, paradigm: str, device: str) -> None:
    """A test trial of each paradigm, answered but not yet submitted, as DIR/trial-<paradigm>.png
    (desktop) and trial-<paradigm>-phone.png; from GESTURELAB_SCREENSHOT_SETS/<paradigm> if set."""
    if "sqlite" not in db_url:
        pytest.skip("screenshots once, on SQLite")
    stimuli = Path(SHOT_SETS) / paradigm if SHOT_SETS else paradigm_dirs[paradigm]
    srv = serve_app(block_config(helpers, paradigm, trials=1, practice_trials=0), stimuli)
    tap = device == "phone"
    ctx = browser.new_context(**(PHONE if tap else DESKTOP))
    page = ctx.new_page()
    sound = bool(requests.get(f"{srv.url}/api/v1/study", timeout=10).json()["sound"])  # a real set may speak
    if sound:
        page.add_init_script(EAR)
    try:
        join(page, srv.url, f"shot-{device}", tap=tap, sound=sound)
        press(page, "#block-go", tap)
        page.wait_for_selector("body[data-watched]", timeout=120000)
        fill(page, paradigm, 1, tap)
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=f"{SHOTS}/trial-{paradigm}{'-phone' if tap else ''}.png", full_page=True)
    finally:
        ctx.close()


def test_a_lost_answer_is_retried_and_a_video_that_did_not_play_is_replaced(browser: Any, serve_app: Any,
                                                                          paradigm_dirs: Any, helpers: Any, db_url: str) -> None:
    """"A video did not play" asks first, then the trial is replaced (appended); an answer POST
    that fails on the network is sent again by the page and stored once."""
    sqlite_only(db_url)
    srv = serve_app(block_config(helpers, "pairwise_preference", trials=2, practice_trials=0),
                    paradigm_dirs["pairwise_preference"])
    ctx = browser.new_context(**DESKTOP)
    page = ctx.new_page()
    posts: list[str] = []

    def flaky(route: Any) -> None:
        posts.append(route.request.url)
        if len(posts) == 1:
            route.abort("connectionreset")
        else:
            route.continue_()

    try:
        join(page, srv.url, "flaky")
        pid = pid_of(srv.app, "flaky")
        page.click("#block-go")
        page.wait_for_selector("body[data-step=set]")
        first = page.get_attribute("body", "data-trial")
        page.click("#set-failed")
        assert page.is_visible("#set-failed-confirm") and page.evaluate("document.activeElement.id") == "set-kind"
        page.keyboard.press("Escape")
        assert page.is_hidden("#set-failed-confirm")
        page.click("#set-failed")
        page.click("#set-failed-yes")
        page.wait_for_function("(t) => document.body.dataset.trial !== t", arg=first, timeout=10000)
        with app_state(srv.app).db.reading() as s:
            assert s.get(Trial, first).video_failed and s.query(Trial).filter_by(replaces=first).count() == 1
        page.route("**/api/v1/trials/*/response", flaky)
        page.wait_for_selector("body[data-watched]", timeout=20000)
        page.click("label[for=choice-m1]")
        submit(page, False)
        assert len(posts) == 2  # lost once, sent again
        page.wait_for_selector("body[data-watched]", timeout=20000)
        assert page.get_attribute("body", "data-trial") != first  # the replacement: same clips, new trial
        page.click("label[for=choice-2]")
        submit(page, False)
        page.wait_for_selector("#step-questionnaire:not([hidden])")
    finally:
        ctx.close()
    assert [r.answer["choice"] for r in stored(srv.app, pid)] == [-1, 2]
