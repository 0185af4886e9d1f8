"""Researcher side: set-password, login (CSRF, rate limit), dashboard, pause/resume, downloads."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from study_app.cli import admin as admin_cmd
from study_app.cli import export as export_cmd
from study_app.models import Admin
from study_app.state import app_state

PASSWORD = "correct horse battery"


def csrf(client: Any, path: str = "/admin/login") -> str:
    html = client.get(path).get_data(as_text=True)
    m = re.search(r'name="csrf_token" value="([^"]+)"', html)
    assert m, html[:500]
    return m.group(1)


def set_pw(db_url: str, password: str = PASSWORD, user: str = "admin") -> Any:
    return CliRunner().invoke(admin_cmd, ["set-password", "--db", db_url, "--user", user, "--password-stdin"],
                              input=password + "\n")


def login(client: Any, password: str = PASSWORD) -> Any:
    return client.post("/admin/login", data={"username": "admin", "password": password,
                                             "csrf_token": csrf(client)})


def test_set_password_stores_a_hash(app: Any, db_url: str) -> None:
    r = set_pw(db_url)
    assert r.exit_code == 0, r.output
    with app_state(app).db.reading() as s:
        a = s.get(Admin, "admin")
        assert a is not None and PASSWORD not in a.password_hash and a.password_hash.startswith(("scrypt:", "pbkdf2:"))
    short = set_pw(db_url, "short")
    assert short.exit_code == 2 and "at least 8" in short.output and "Traceback" not in short.output
    # changing the password replaces the hash
    assert set_pw(db_url, "another password").exit_code == 0
    c = app.test_client()
    assert login(c).status_code == 401
    assert login(c, "another password").status_code == 302


def test_login_flow_and_protection(app: Any, db_url: str) -> None:
    set_pw(db_url)
    c = app.test_client()
    r = c.get("/admin/")
    assert r.status_code == 302 and "/admin/login" in r.headers["Location"]
    assert c.get("/admin/status.json").status_code == 401
    assert c.get("/admin/export.csv").status_code == 302
    # no CSRF token: refused even with the right password
    r = c.post("/admin/login", data={"username": "admin", "password": PASSWORD})
    assert r.status_code == 400
    assert login(c, "wrong password").status_code == 401
    r = login(c)
    assert r.status_code == 302 and r.headers["Location"].endswith("/admin/")
    page = c.get("/admin/")
    assert page.status_code == 200 and b"dashboard" in page.data
    assert c.get("/admin/status.json").get_json()["paused"] is False
    # logging out needs the CSRF token too
    assert c.post("/admin/logout").status_code == 400
    assert c.post("/admin/logout", data={"csrf_token": csrf(c, "/admin/")}).status_code == 302
    assert c.get("/admin/").status_code == 302


def test_login_rate_limited(app: Any, db_url: str) -> None:
    set_pw(db_url)
    c = app.test_client()
    codes = [login(c, f"guess {i}").status_code for i in range(5)]
    assert codes == [401] * 5
    r = login(c)  # even the right password is refused while blocked
    assert r.status_code == 429 and b"Too many" in r.data


def test_pause_resume_needs_login_and_csrf(app: Any, db_url: str) -> None:
    set_pw(db_url)
    c = app.test_client()
    assert c.post("/admin/pause").status_code == 302  # not logged in: to the login page
    login(c)
    assert c.post("/admin/pause").status_code == 400   # no CSRF token
    assert c.get("/api/v1/study").get_json()["paused"] is False
    assert c.post("/admin/pause", data={"csrf_token": csrf(c, "/admin/")}).status_code == 302
    assert c.get("/api/v1/study").get_json()["paused"] is True
    assert c.post("/api/v1/participants", json={"consent": True}).status_code == 503
    assert b"Resume the study" in c.get("/admin/").data
    assert c.post("/admin/resume", data={"csrf_token": csrf(c, "/admin/")}).status_code == 302
    assert c.post("/api/v1/participants", json={"consent": True}).status_code == 201


def test_dashboard_counts_flags_and_downloads(app: Any, db_url: str, helpers: Any, tmp_path: Path) -> None:
    set_pw(db_url)
    c = app.test_client()
    # participant 1: everything right, slowly; participant 2: fast, always "no difference"
    for fast in (False, True):
        pid, h = helpers.new_participant(c)
        while True:
            d = c.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
            if d["done"]:
                break
            t = d["trial"]
            dim, direction = (None, None) if fast else helpers.answer_of(app, t["trial_id"])
            c.post(f"/api/v1/trials/{t['trial_id']}/response",
                   json={"dimension": dim, "direction": direction, "rt_ms": 200 if fast else 2500}, headers=h)
    helpers.new_participant(c)  # one active, nothing answered
    login(c)
    d = c.get("/admin/status.json").get_json()
    assert d["by_status"] == {"active": 1, "completed": 2, "abandoned": 0, "returned": 0}
    assert d["trials_answered"] == 32  # two complete lists of 16
    rates = {r["dimension"]: r for r in d["rates"]}
    # 11 test pairs, each dimension twice per participant (oac once: its two pairs are one reversed):
    # the careful one got them all, the fast one none
    assert all(rates[k]["n"] == (2 if k == "oac" else 4) and rates[k]["correct"] == rates[k]["n"] // 2
               for k in rates)
    flags = sorted(d["flags"], key=lambda f: f["speeder_fraction"])
    assert flags[0]["flags"] == [] and flags[0]["catch_accuracy"] == 1.0
    assert "speeder" in flags[1]["flags"] and flags[1]["speeder_fraction"] == 1.0
    # rates, flags and exclusions come from the analysis package (same code as the report)
    assert d["analysis_error"] is None and "analysis.recognition" in d["rates_source"]
    assert all("ci_low" in r and "p_adjusted" in r for r in d["rates"])
    excluded = {e["participant_id"] for e in d["excluded"]}
    assert flags[1]["participant_id"] in excluded and flags[0]["participant_id"] not in excluded
    assert [f["excluded"] for f in flags] == [False, True]
    import pandas as pd

    from analysis.exclude import participant_flags

    out = tmp_path / "for-analysis.csv"
    assert CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out)]).exit_code == 0
    pf = participant_flags(pd.read_csv(out), app_state(app).cfg.exclusions)
    for f in flags:  # the dashboard shows exactly what the analysis computes from the export
        assert f["catch_accuracy"] == pf.loc[f["participant_id"], "catch_accuracy"]
        assert f["attention_accuracy"] == pf.loc[f["participant_id"], "attention_accuracy"]
        assert f["speeder_fraction"] == pf.loc[f["participant_id"], "speeder_fraction"]
    html = c.get("/admin/").get_data(as_text=True)
    assert "speeder" in html and "trials answered" in html
    for fmt in ("csv", "json"):
        dl = c.get(f"/admin/export.{fmt}")
        assert dl.status_code == 200 and "attachment" in dl.headers["Content-Disposition"]
        out = tmp_path / f"r.{fmt}"
        assert CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out), "--format", fmt]).exit_code == 0
        assert dl.data == out.read_bytes()
    assert c.get("/admin/export.xml").status_code == 404


def test_dashboard_stays_up_when_the_analysis_fails(app: Any, db_url: str, helpers: Any,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import analysis.exclude

    def broken(*_a: Any, **_k: Any) -> None:
        raise RuntimeError("planted failure")

    monkeypatch.setattr(analysis.exclude, "participant_flags", broken)
    set_pw(db_url)
    c = app.test_client()
    pid, h = helpers.new_participant(c)
    t = c.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    c.post(f"/api/v1/trials/{t['trial_id']}/response", json={"dimension": None, "direction": None, "rt_ms": 900},
           headers=h)
    login(c)
    d = c.get("/admin/status.json").get_json()
    assert d["analysis_error"] == "RuntimeError: planted failure"
    assert d["flags"][0]["participant_id"] == pid and d["flags"][0]["answered"] == 1
    page = c.get("/admin/")
    assert page.status_code == 200 and "planted failure" in page.get_data(as_text=True)


def test_left_right_streak_flag(make_app: Any, db_url: str, helpers: Any) -> None:
    app = make_app(streak_flag=4, catch_trials=0, attention_trials=0, practice_trials=0)
    set_pw(db_url)
    c = app.test_client()
    pid, h = helpers.new_participant(c)
    while True:
        d = c.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
        if d["done"]:
            break
        t = d["trial"]
        # always "the clip on the left moves more": B more (+1) when B is on the left, else -1
        direction = 1 if t["left_role"] == "B" else -1
        c.post(f"/api/v1/trials/{t['trial_id']}/response", json={"dimension": "spc", "direction": direction,
                                                                   "rt_ms": 3000}, headers=h)
    login(c)
    f = c.get("/admin/status.json").get_json()["flags"][0]
    assert f["longest_side_streak"] == 11 and any("same side 11" in x for x in f["flags"])


def test_mark_returned_frees_the_slot(make_app: Any, db_url: str, helpers: Any) -> None:
    app = make_app(target_participants=1)
    set_pw(db_url)
    c = app.test_client()
    pid, h = helpers.new_participant(c)
    c.post(f"/api/v1/trials/{c.get(f'/api/v1/participants/{pid}/next', headers=h).get_json()['trial']['trial_id']}"
           "/response", json={"dimension": None, "direction": None, "rt_ms": 900}, headers=h)
    assert c.post("/api/v1/participants", json={"consent": True}).status_code == 503  # full
    login(c)
    assert c.post(f"/admin/participants/{pid}/returned").status_code == 400  # CSRF
    assert c.post(f"/admin/participants/{pid}/returned", data={"csrf_token": csrf(c, "/admin/")}).status_code == 302
    assert c.post("/admin/participants/nobody/returned", data={"csrf_token": csrf(c, "/admin/")}).status_code == 404
    assert c.get(f"/api/v1/participants/{pid}/next", headers=h).status_code == 409
    with app_state(app).db.reading() as s:
        from study_app.models import Trial
        later = s.query(Trial).filter_by(participant_id=pid, index=1).one().id
    r = c.post(f"/api/v1/trials/{later}/response", json={"dimension": None, "direction": None, "rt_ms": 9}, headers=h)
    assert r.status_code == 409 and r.get_json()["error"] == "returned"
    assert c.post("/api/v1/participants", json={"consent": True}).status_code == 201  # the place is free
    rows = [r for r in c.get("/admin/status.json").get_json()["flags"] if r["participant_id"] == pid]
    assert rows[0]["status"] == "returned"


def _login_from(c: Any, password: str, **environ: str) -> Any:
    """A login attempt from a given client address (REMOTE_ADDR) and/or X-Forwarded-For."""
    headers = {"X-Forwarded-For": environ.pop("xff")} if "xff" in environ else {}
    return c.post("/admin/login", data={"username": "admin", "password": password, "csrf_token": csrf(c)},
                  headers=headers, environ_base=environ)


def test_login_limit_is_per_account_and_address(app: Any, db_url: str) -> None:
    """An attacker who exhausts the limit from their address does not lock the admin out elsewhere."""
    set_pw(db_url)
    attacker, admin = app.test_client(), app.test_client()
    assert [_login_from(attacker, f"guess {i}", REMOTE_ADDR="203.0.113.9").status_code for i in range(5)] == [401] * 5
    assert _login_from(attacker, PASSWORD, REMOTE_ADDR="203.0.113.9").status_code == 429
    assert _login_from(admin, PASSWORD, REMOTE_ADDR="198.51.100.7").status_code == 302
    # without a trusted proxy, X-Forwarded-For is ignored: a forged header does not reset the count
    assert _login_from(attacker, PASSWORD, REMOTE_ADDR="203.0.113.9", xff="192.0.2.1").status_code == 429
    # per account: another researcher at the attacker's address (one NAT) is not blocked by it
    assert set_pw(db_url, "alice's password", user="alice").exit_code == 0
    r = attacker.post("/admin/login", data={"username": "alice", "password": "alice's password",
                                            "csrf_token": csrf(attacker)}, environ_base={"REMOTE_ADDR": "203.0.113.9"})
    assert r.status_code == 302


def _proxied_app(stimuli_dir: Path, db_url: str, helpers: Any, **server: Any) -> Any:
    from study_app import create_app

    cfg = helpers.study_config()
    if server:
        cfg["server"] = server
    return create_app(cfg, stimuli_dir=stimuli_dir, db_url=db_url, testing=True)


def test_trusted_proxy_keys_the_limit_on_the_forwarded_client(stimuli_dir: Path, db_url: str, helpers: Any,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Behind one trusted proxy every request comes from the proxy's address; the client it forwards
    is the limiter's key, so one client's failures do not block the others."""
    proxy = {"REMOTE_ADDR": "10.0.0.2"}
    untrusted = _proxied_app(stimuli_dir, db_url, helpers)
    try:
        set_pw(db_url)
        c = untrusted.test_client()
        for i in range(5):
            _login_from(c, f"guess {i}", xff="203.0.113.9", **proxy)
        # default 0: X-Forwarded-For not trusted, so everyone behind the proxy is one key
        assert _login_from(c, PASSWORD, xff="198.51.100.7", **proxy).status_code == 429
    finally:
        app_state(untrusted).db.dispose()
    trusted = _proxied_app(stimuli_dir, db_url, helpers, trusted_proxies=1)
    try:
        c = trusted.test_client()
        for i in range(5):
            assert _login_from(c, f"guess {i}", xff="203.0.113.9", **proxy).status_code == 401
        assert _login_from(c, PASSWORD, xff="203.0.113.9", **proxy).status_code == 429
        assert _login_from(c, PASSWORD, xff="198.51.100.7", **proxy).status_code == 302
        # one proxy trusted: a client-forged first hop does not help the attacker
        assert _login_from(c, PASSWORD, xff="192.0.2.1, 203.0.113.9", **proxy).status_code == 429
    finally:
        app_state(trusted).db.dispose()
    monkeypatch.setenv("GESTURELAB_TRUSTED_PROXIES", "1")
    by_env = _proxied_app(stimuli_dir, db_url, helpers)
    try:
        c = by_env.test_client()
        for i in range(5):
            _login_from(c, f"guess {i}", xff="203.0.113.9", **proxy)
        assert _login_from(c, PASSWORD, xff="198.51.100.7", **proxy).status_code == 302
    finally:
        app_state(by_env).db.dispose()
    from study_app import ConfigError

    monkeypatch.setenv("GESTURELAB_TRUSTED_PROXIES", "yes")
    with pytest.raises(ConfigError, match="GESTURELAB_TRUSTED_PROXIES='yes'"):
        _proxied_app(stimuli_dir, db_url, helpers)
    monkeypatch.delenv("GESTURELAB_TRUSTED_PROXIES")
    with pytest.raises(ConfigError, match="server.trusted_proxies"):
        _proxied_app(stimuli_dir, db_url, helpers, trusted_proxies=-1)


def test_participant_page(app: Any, db_url: str, helpers: Any, tmp_path: Path) -> None:
    """The run of one participant, escaped (free text is typed by participants), flags from the analysis."""
    from study_app.models import Participant, Response

    set_pw(db_url)
    c = app.test_client()
    pid, h = helpers.new_participant(c, "ext-<i>x</i>")
    while True:
        d = c.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
        if d["done"]:
            break
        t = d["trial"]  # always "no difference", fast: a speeder who fails attention
        c.post(f"/api/v1/trials/{t['trial_id']}/response", json={"dimension": None, "direction": None,
                                                                   "rt_ms": 150}, headers=h)
    assert c.post(f"/api/v1/participants/{pid}/questionnaire", headers=h,
                  json={"difficulty": 2, "comments": '<script>alert("x")</script> & <b>bold</b>'}).status_code == 200
    assert c.post(f"/api/v1/participants/{pid}/demographics", headers=h,
                  json={"age": 40, "gender": "<img src=x onerror=alert(1)>"}).status_code == 200
    with app_state(app).db.writing() as s:
        s.get(Participant, pid).preflight = {"clip_played": True, "device": "<svg/onload=alert(1)>",
                                             "viewport_width": 1024}
        s.get(Participant, pid).user_agent = "UA <u>underlined</u>"
        first = s.query(Response).filter(Response.participant_id == pid).first()
        first.rt_shown_ms, first.visible_a, first.visible_b = 4321, 0.75, 0.25
    idle, _ = helpers.new_participant(c)
    assert c.get(f"/admin/participants/{pid}").status_code == 302  # login first
    login(c)
    page = c.get(f"/admin/participants/{pid}")
    assert page.status_code == 200
    html = page.get_data(as_text=True)
    for raw in ("<script>alert", "<b>bold", "<img src=x", "<svg/onload", "<u>underlined", "<i>x</i>"):
        assert raw not in html, raw
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt; &amp; &lt;b&gt;bold&lt;/b&gt;" in html
    assert "&lt;img src=x onerror=alert(1)&gt;" in html and "UA &lt;u&gt;underlined&lt;/u&gt;" in html
    assert "&lt;svg/onload=alert(1)&gt;" in html and "viewport_width" in html
    assert "Excluded by the study" in html and "speeder" in html and "attention" in html
    assert ">4321<" in html and ">0.75<" in html and ">0.25<" in html and "completed" in html
    assert html.count("<tr><td>") >= 12  # one row per trial
    # the dashboard links each participant row to its page, and the idle participant's page works
    assert f'href="/admin/participants/{pid}"' in c.get("/admin/").get_data(as_text=True)
    idle_page = c.get(f"/admin/participants/{idle}").get_data(as_text=True)
    assert "No answered trial yet" in idle_page and "not answered" in idle_page
    assert c.get("/admin/participants/nobody").status_code == 404
    # the second download is the CLI's participant table, byte for byte
    for fmt in ("csv", "json"):
        dl = c.get(f"/admin/participants.{fmt}")
        assert dl.status_code == 200 and "participants." + fmt in dl.headers["Content-Disposition"]
        out = tmp_path / f"p.{fmt}"
        assert CliRunner().invoke(export_cmd, ["--db", db_url, "-o", str(out), "--participants"]).exit_code == 0
        assert dl.data == out.read_bytes()
    assert b"participants.csv" in c.get("/admin/").data


def test_login_limit_is_shared_by_every_app_on_the_database(make_app: Any, db_url: str) -> None:
    """Several app instances on one database are what several server processes are: they share
    one count (in memory each allowed its own 5, i.e. 40 guesses with 8 processes)."""
    apps = [make_app() for _ in range(3)]
    set_pw(db_url)
    clients = [a.test_client() for a in apps]
    codes = [_login_from(clients[i % 3], f"guess {i}", REMOTE_ADDR="203.0.113.9").status_code for i in range(9)]
    assert codes == [401] * 5 + [429] * 4
    assert _login_from(make_app().test_client(), PASSWORD, REMOTE_ADDR="203.0.113.9").status_code == 429
    # a success forgets the key's failures: four wrong, one right, then five more wrong are checked
    for i in range(4):
        assert _login_from(clients[i % 3], f"typo {i}", REMOTE_ADDR="198.51.100.7").status_code == 401
    assert _login_from(clients[1], PASSWORD, REMOTE_ADDR="198.51.100.7").status_code == 302
    assert [_login_from(clients[i % 3], f"typo {i}", REMOTE_ADDR="198.51.100.7").status_code
            for i in range(6)] == [401] * 5 + [429]


def test_login_limit_holds_under_concurrent_guesses(make_app: Any, db_url: str) -> None:
    """Guesses arriving at once through several apps: the count and the record are one
    transaction, so no more than 5 passwords are checked."""
    from concurrent.futures import ThreadPoolExecutor

    apps = [make_app() for _ in range(3)]
    set_pw(db_url)
    clients = [a.test_client() for a in apps]
    tokens = [csrf(c) for c in clients]

    def guess(i: int) -> int:
        return int(clients[i % 3].post("/admin/login", data={"username": "admin", "password": f"g{i}",
                                                             "csrf_token": tokens[i % 3]},
                                       environ_base={"REMOTE_ADDR": "203.0.113.50"}).status_code)

    with ThreadPoolExecutor(6) as ex:
        codes = sorted(ex.map(guess, range(12)))
    assert codes == [401] * 5 + [429] * 7


def test_old_login_attempts_are_pruned(app: Any, db_url: str) -> None:
    from datetime import timedelta

    from study_app.models import LoginAttempt, utcnow

    set_pw(db_url)
    db = app_state(app).db
    with db.writing() as s:  # a lot of failures from an hour ago: they neither count nor stay
        s.add_all([LoginAttempt(key=f"old-{i}", attempted_at=utcnow() - timedelta(hours=1)) for i in range(50)])
        s.add_all([LoginAttempt(key="203.0.113.9\nadmin", attempted_at=utcnow() - timedelta(minutes=6))
                   for _ in range(5)])
    assert _login_from(app.test_client(), "guess", REMOTE_ADDR="203.0.113.9").status_code == 401
    with db.reading() as s:
        assert [r.key for r in s.query(LoginAttempt).all()] == ["203.0.113.9\nadmin"]


def _steal(c: Any, app: Any) -> Any:
    """Another client holding a copy of `c`'s session cookie."""
    thief = app.test_client()
    cookie = c.get_cookie("session")
    assert cookie is not None
    thief.set_cookie("session", cookie.value)
    return thief


def _thief_is_out(thief: Any, app: Any, token: str) -> None:
    assert thief.get("/admin/status.json").status_code == 401
    r = thief.get("/admin/export.csv")
    assert r.status_code == 302 and "/admin/login" in r.headers["Location"]
    r = thief.post("/admin/pause", data={"csrf_token": token})
    assert r.status_code == 302 and "/admin/login" in r.headers["Location"]
    assert app.test_client().get("/api/v1/study").get_json()["paused"] is False


def test_log_out_voids_every_copy_of_the_session(app: Any, db_url: str) -> None:
    set_pw(db_url)
    c = app.test_client()
    assert login(c).status_code == 302
    token = csrf(c, "/admin/")
    thief = _steal(c, app)
    assert thief.get("/admin/status.json").status_code == 200  # the copy works while logged in
    assert thief.get("/admin/export.csv").status_code == 200
    assert c.post("/admin/logout", data={"csrf_token": token}).status_code == 302
    _thief_is_out(thief, app, token)
    assert login(c).status_code == 302  # a fresh log-in works, and only it
    assert c.get("/admin/status.json").status_code == 200
    assert thief.get("/admin/status.json").status_code == 401


def test_password_change_voids_sessions(app: Any, db_url: str) -> None:
    set_pw(db_url)
    c = app.test_client()
    assert login(c).status_code == 302
    token = csrf(c, "/admin/")
    thief = _steal(c, app)
    assert thief.get("/admin/status.json").status_code == 200
    assert set_pw(db_url, "a brand new password").exit_code == 0  # gesturelab admin set-password
    _thief_is_out(thief, app, token)
    assert c.get("/admin/status.json").status_code == 401  # the researcher's own session too
    assert login(c, "a brand new password").status_code == 302
    assert c.get("/admin/status.json").status_code == 200


def _session_cookie_header(resp: Any) -> str:
    cookies = [h for h in resp.headers.getlist("Set-Cookie") if h.startswith("session=")]
    assert cookies, resp.headers
    return str(cookies[0])


def test_session_cookie_secure_behind_a_trusted_https_proxy(stimuli_dir: Path, db_url: str, helpers: Any,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """TLS ends at the proxy: the cookie is Secure when the trusted proxy says the request was
    HTTPS, and an untrusted X-Forwarded-Proto is not believed."""
    via_proxy = {"headers": {"X-Forwarded-Proto": "https", "X-Forwarded-For": "203.0.113.9"},
                 "environ_base": {"REMOTE_ADDR": "10.0.0.2"}}
    made = []
    try:
        trusted = _proxied_app(stimuli_dir, db_url, helpers, trusted_proxies=1)
        made.append(trusted)
        set_pw(db_url)
        c = trusted.test_client()
        assert "; Secure" in _session_cookie_header(c.get("/admin/login", **via_proxy))
        r = c.post("/admin/login", data={"username": "admin", "password": PASSWORD, "csrf_token": csrf(c)},
                   **via_proxy)
        assert r.status_code == 302 and "; Secure" in _session_cookie_header(r)
        plain = trusted.test_client().get("/admin/login", environ_base={"REMOTE_ADDR": "10.0.0.2"},
                                          headers={"X-Forwarded-Proto": "http"})
        assert "Secure" not in _session_cookie_header(plain)
        untrusted = _proxied_app(stimuli_dir, db_url, helpers)
        made.append(untrusted)
        assert "Secure" not in _session_cookie_header(untrusted.test_client().get("/admin/login", **via_proxy))
        monkeypatch.setenv("GESTURELAB_SECURE_COOKIES", "1")
        forced = _proxied_app(stimuli_dir, db_url, helpers)
        made.append(forced)
        assert "; Secure" in _session_cookie_header(forced.test_client().get("/admin/login"))
    finally:
        for a in made:
            app_state(a).db.dispose()


def test_login_limit_across_gunicorn_processes(stimuli_dir: Path, tmp_path: Path) -> None:
    """The real thing: `gesturelab serve --server gunicorn --workers 3` on a SQLite file; 10 wrong
    passwords through fresh connections (spread over the workers) -> 5 checked, then 429."""
    import os
    import signal
    import socket
    import subprocess
    import sys
    import time

    import requests

    db = f"sqlite:///{tmp_path / 'study.db'}"
    assert set_pw(db).exit_code == 0
    cfg = tmp_path / "study.toml"
    cfg.write_text('[study]\nname = "test-study"\ntitle = "Test study"\npractice_trials = 2\ncatch_trials = 2\n'
                   'attention_trials = 1\nreplay_limit = 2\ntarget_participants = 1000\n'
                   'completion_code = "DONE123"\n[exclusions]\nrt_floor_ms = 800\n')
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    env = {**os.environ, "GESTURELAB_SECRET_KEY": "k" * 32, "PYTHONPATH": str(Path(__file__).parents[2])}
    proc = subprocess.Popen([sys.executable, "-m", "gesturelab.cli", "serve", "--server", "gunicorn",
                             "--workers", "3", "--threads", "2", "--port", str(port), "--db", db,
                             "--stimuli", str(stimuli_dir), "--config", str(cfg)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
            try:
                if requests.get(f"{url}/healthz", timeout=2).status_code == 200:
                    break
            except requests.ConnectionError:
                pass
            assert time.monotonic() < deadline, "gunicorn did not come up within 30 s"
            time.sleep(0.2)
        codes = []
        for i in range(10):
            with requests.Session() as s:  # a new connection each time: gunicorn spreads them
                page = s.get(f"{url}/admin/login", timeout=10)
                token = re.search(r'name="csrf_token" value="([^"]+)"', page.text).group(1)  # type: ignore[union-attr]
                r = s.post(f"{url}/admin/login", timeout=10, data={"username": "admin", "password": f"guess {i}",
                                                                   "csrf_token": token})
                codes.append(r.status_code)
        assert codes == [401] * 5 + [429] * 5, codes
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)
