"""`gesturelab demo` as `make demo` runs it, taken by a person in Chromium (test_demo.py runs the
scripted demo with simulated participants). Nothing is mocked.
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from demo_testlib import EAR, ROOT, free_port, reduced_smoke

pytestmark = [pytest.mark.render, pytest.mark.slow]


@pytest.mark.browser
def test_a_person_takes_the_demo_study_in_chromium(tmp_path: Path, browser: object, clip_cache: Path) -> None:
    """`gesturelab demo` as `make demo` runs it (its own process, real clips, no simulation): a
    person goes from the printed participant URL to the completion code in Chromium, then the
    researcher logs in with the printed password, sees the run and downloads the export."""
    import io
    import os
    import signal
    import subprocess
    import sys

    study = (ROOT / "examples" / "studies" / "smoke.toml").read_text()
    study = re.sub(r"trials_per_participant = \d+", "trials_per_participant = 2", study)
    study = re.sub(r"practice_trials = \d+", "practice_trials = 1", study)
    study = re.sub(r"catch_trials = \d+", "catch_trials = 1", study)
    config = tmp_path / "study.toml"
    config.write_text(study)
    work = tmp_path / "demo"
    log = (tmp_path / "demo.stderr").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-c", "from gesturelab.cli import main; main()", "demo", "--design",
         str(reduced_smoke(tmp_path, speech=False)), "--config", str(config), "--workdir", str(work),
         "--port", str(free_port())],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=log, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1", GESTURELAB_CACHE=str(clip_cache)))
    printed: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            printed.append(line)
            if line.startswith("Press Ctrl+C"):
                break
        out = "".join(printed)
        assert "Press Ctrl+C" in out, out + (tmp_path / "demo.stderr").read_text()
        participant_url = re.search(r"participant: (\S+)", out).group(1)  # type: ignore[union-attr]
        admin_url, password = re.search(r"researcher:\s+(\S+)\s+\(user admin, password (\S+)\)", out).groups()  # type: ignore[union-attr]
        external_id = participant_url.split("PROLIFIC_PID=")[1]

        page = browser.new_page()  # type: ignore[attr-defined]
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        # the smoke study speaks: the sound check counts beeps, which the test hears here
        # (Chromium runs muted) by counting the oscillators the page starts
        page.add_init_script(EAR)
        page.goto(participant_url)
        page.click("#preflight-play")  # the pre-flight: the test clip plays, the person saw it move
        page.click("#preflight-yes", timeout=30000)
        page.wait_for_selector("#step-sound:not([hidden]), #step-consent:not([hidden])")
        if page.is_visible("#step-sound"):
            page.evaluate("window.__beeps = 0")
            page.click("#sound-play")
            page.wait_for_selector("#sound-ask:not([hidden])", timeout=10000)
            page.click(f"#sound-choices button[data-count='{page.evaluate('window.__beeps')}']")
        page.check("#consent-box")
        page.click("#consent-go")
        page.wait_for_selector("#step-demographics:not([hidden])")
        page.click("#demo-go")
        page.wait_for_selector("#step-instructions:not([hidden])")
        page.click("#instructions-go")
        answered = 0
        while True:
            page.wait_for_selector("body[data-step=trial][data-answerable], #step-questionnaire:not([hidden])",
                                   timeout=60000)
            if page.get_attribute("body", "data-step") != "trial":
                break
            tid = page.get_attribute("body", "data-trial")
            page.keyboard.press("n")  # "no difference": any answer will do for a person
            page.wait_for_function(
                "(t) => document.body.dataset.step !== 'trial' || document.body.dataset.trial !== t",
                arg=tid, timeout=10000)
            answered += 1
            if page.get_attribute("body", "data-step") == "feedback":
                page.keyboard.press("Enter")
        page.click("#q-go")
        page.wait_for_selector("#step-done:not([hidden])")
        assert page.inner_text("#completion-code") == "GLSMOKE1"
        assert errors == [] and answered == 5  # 2 test + 1 practice + 1 catch + 1 attention

        page.goto(admin_url)
        page.fill("input[name=password]", password)
        page.click("button[type=submit]")
        page.wait_for_selector("#rates")
        assert page.inner_text("[data-k='by_status.completed']") == "1"
        assert external_id in page.inner_text("#flags")
        with page.expect_download() as dl_info:
            page.click("#dl-csv")
        csv = pd.read_csv(io.StringIO(Path(dl_info.value.path()).read_text()))
        assert len(csv) == answered and set(csv["external_id"]) == {external_id}
        assert set(csv["participant_status"]) == {"completed"}
        page.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        finally:
            proc.kill()
            log.close()
    assert proc.returncode == 0
