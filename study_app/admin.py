"""Researcher side: login, live dashboard, pause/resume, CSV/JSON download.

Rates and exclusions come from the analysis package (the same code the final analysis runs), so
the dashboard and the report cannot disagree; until analysis is importable the dashboard shows
raw counts and says so. Data-quality flags the analysis does not define (left/right streaks,
video failures) are computed here.
"""

from __future__ import annotations

import dataclasses
import functools
import io
from collections import Counter, defaultdict
from collections.abc import Callable
from typing import Any

from flask import (
    Blueprint,
    Response,
    abort,
    current_app,
    jsonify,
    redirect,
    render_template,
    request,
    session,
    url_for,
)
from sqlalchemy import func, select
from werkzeug.security import check_password_hash, generate_password_hash

from . import export, runs
from .db import Database
from .models import Admin, Participant, utcnow
from .models import Response as Answer
from .security import check_csrf, csrf_token

bp = Blueprint("admin", __name__, url_prefix="/admin")
MIN_PASSWORD = 8


def set_password(db: Database, username: str, password: str) -> None:
    """Create or update a researcher account (werkzeug's salted scrypt/pbkdf2 hash)."""
    if not username or len(username) > 64:
        raise ValueError("username must be 1 to 64 characters")
    if len(password) < MIN_PASSWORD:
        raise ValueError(f"password must be at least {MIN_PASSWORD} characters")
    with db.writing() as s:
        a = s.get(Admin, username)
        h = generate_password_hash(password)
        if a is None:
            s.add(Admin(username=username, password_hash=h))
        else:
            a.password_hash, a.updated_at = h, utcnow()


def state() -> runs.State:
    return current_app.extensions["gesturelab"]


def login_required(view: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(view)
    def wrapped(*a: Any, **kw: Any) -> Any:
        if not session.get("admin"):
            if request.path.endswith(".json"):
                return jsonify(error="unauthorized", detail="log in at /admin/login"), 401
            return redirect(url_for("admin.login", next=request.path))
        return view(*a, **kw)
    return wrapped


@bp.app_context_processor
def _inject() -> dict[str, Any]:
    return {"csrf_token": csrf_token}


@bp.route("/login", methods=["GET", "POST"])
def login():  # type: ignore[no-untyped-def]
    st = state()
    error = None
    if request.method == "POST":
        check_csrf()
        ip = request.remote_addr or "?"
        if st.login_limiter.blocked(ip):
            return render_template("login.html", cfg=st.cfg,
                                   error="Too many failed attempts; wait a few minutes."), 429
        user = request.form.get("username", "")
        pw = request.form.get("password", "")
        with st.db.reading() as s:
            a = s.get(Admin, user) if user else None
            ok = a is not None and check_password_hash(a.password_hash, pw)
        if ok:
            session.clear()
            session["admin"] = user
            nxt = request.args.get("next", "")
            return redirect(nxt if nxt.startswith("/admin") else url_for("admin.dashboard"))
        st.login_limiter.hit(ip)
        error = "Wrong username or password."
        return render_template("login.html", cfg=st.cfg, error=error), 401
    return render_template("login.html", cfg=st.cfg, error=error)


@bp.post("/logout")
def logout():  # type: ignore[no-untyped-def]
    check_csrf()
    session.clear()
    return redirect(url_for("admin.login"))


@bp.post("/pause")
@login_required
def pause():  # type: ignore[no-untyped-def]
    check_csrf()
    runs.set_paused(state(), True)
    return redirect(url_for("admin.dashboard"))


@bp.post("/resume")
@login_required
def resume():  # type: ignore[no-untyped-def]
    check_csrf()
    runs.set_paused(state(), False)
    return redirect(url_for("admin.dashboard"))


@bp.post("/participants/<participant_id>/returned")
@login_required
def mark_returned(participant_id: str):  # type: ignore[no-untyped-def]
    """Prolific "returned" a submission: the run stops and its design slot is freed for a newcomer."""
    check_csrf()
    st = state()
    with st.db.writing() as s:
        p = s.get(Participant, participant_id)
        if p is None or p.study_id != st.study_id:
            abort(404)
        p.status, p.held_slot = "returned", None
    return redirect(url_for("admin.dashboard"))


@bp.get("/")
@login_required
def dashboard():  # type: ignore[no-untyped-def]
    st = state()
    return render_template("dashboard.html", cfg=st.cfg, d=dashboard_data(st))


@bp.get("/status.json")
@login_required
def status_json():  # type: ignore[no-untyped-def]
    return jsonify(dashboard_data(state()))


@bp.get("/export.<fmt>")
@login_required
def download(fmt: str):  # type: ignore[no-untyped-def]
    if fmt not in export.FORMATS:
        abort(404)
    st = state()
    text = export.render(export.export_rows(st.db.engine), fmt)
    mime = "text/csv" if fmt == "csv" else "application/json"
    return Response(text, mimetype=mime, headers={
        "Content-Disposition": f"attachment; filename=responses.{fmt}"})


def _analysis() -> tuple[Any, Any, Any] | None:
    try:
        from analysis.exclude import ExclusionRules, apply_exclusions  # type: ignore[import-not-found]
        from analysis.recognition import recognition_table  # type: ignore[import-not-found]
    except Exception:
        return None
    return ExclusionRules, apply_exclusions, recognition_table


def raw_rates(rows: list[dict[str, Any]], dims: tuple[str, ...]) -> list[dict[str, Any]]:
    """Per-dimension n / correct / rate over answered test trials (the fallback, strict criterion)."""
    n: Counter[str] = Counter()
    c: Counter[str] = Counter()
    for r in rows:
        if r["kind"] == "test" and not r["video_failed"] and r["true_dimension"]:
            n[r["true_dimension"]] += 1
            c[r["true_dimension"]] += int(r["correct"] or 0)
    return [{"dimension": d, "n": n[d], "correct": c[d], "rate": (c[d] / n[d]) if n[d] else None}
            for d in dims]


def quality_flags(rows: list[dict[str, Any]], cfg: Any) -> list[dict[str, Any]]:
    """Per participant: catch accuracy, speeder fraction, longest same-side streak, video failures."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["participant_id"]].append(r)
    out = []
    ex = cfg.exclusions
    for pid, rs in by.items():
        catch = [r for r in rs if r["kind"] == "catch" and not r["video_failed"]]
        tests = [r for r in rs if r["kind"] == "test" and not r["video_failed"]]
        catch_acc = sum(r["correct"] for r in catch) / len(catch) if catch else None
        speed = sum(1 for r in tests if r["rt_ms"] is not None and r["rt_ms"] < ex.rt_floor_ms)
        speed_frac = speed / len(tests) if tests else None
        longest, run_len, last = 0, 0, None
        for r in sorted(tests, key=lambda r: r["trial_index"]):
            if r["response_direction"] is None:
                run_len, last = 0, None
                continue
            role_more = "B" if r["response_direction"] == 1 else "A"
            side = "left" if role_more == r["left_role"] else "right"
            run_len = run_len + 1 if side == last else 1
            last = side
            longest = max(longest, run_len)
        failures = sum(1 for r in rs if r["video_failed"])
        flags = []
        if catch_acc is not None and ex.min_catch_accuracy and catch_acc < ex.min_catch_accuracy:
            flags.append("failed catch trials")
        if speed_frac is not None and speed_frac > ex.max_speeder_fraction:
            flags.append("speeder")
        if longest >= cfg.streak_flag:
            flags.append(f"same side {longest} times in a row")
        if failures:
            flags.append(f"{failures} video failure(s)")
        out.append({"participant_id": pid, "external_id": rs[0]["external_id"],
                    "status": rs[0]["participant_status"], "answered": sum(1 for r in rs if not r["video_failed"]),
                    "catch_accuracy": catch_acc, "speeder_fraction": speed_frac, "longest_side_streak": longest,
                    "video_failures": failures, "flags": flags})
    return out


def _plain(v: Any) -> Any:
    """numpy/pandas scalars -> JSON-able Python values (counts stay integers)."""
    import numbers

    import pandas as pd

    if v is None or (not isinstance(v, str) and pd.isna(v)):
        return None
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, numbers.Real):
        f = float(v)
        return int(f) if f.is_integer() and abs(f) < 2**53 and not isinstance(v, float) else f
    return v


def dashboard_data(st: runs.State) -> dict[str, Any]:
    cfg = st.cfg
    with st.db.reading() as s:
        by_status = dict(s.execute(select(Participant.status, func.count()).where(
            Participant.study_id == st.study_id).group_by(Participant.status)).all())
        answered = s.scalar(select(func.count()).select_from(Answer).join(
            Participant, Answer.participant_id == Participant.id).where(
            Participant.study_id == st.study_id)) or 0
    rows = export.export_rows(st.db.engine, study=cfg.name)
    d: dict[str, Any] = {
        "paused": runs.is_paused(st), "target": cfg.target_participants,
        "by_status": {k: int(by_status.get(k, 0)) for k in ("active", "completed", "abandoned", "returned")},
        "trials_answered": int(answered), "rates": raw_rates(rows, cfg.dimensions),
        "rates_source": "raw counts (analysis package not available)",
        "excluded": [], "flags": quality_flags(rows, cfg), "analysis_error": None,
    }
    an = _analysis()
    if an is not None and rows:
        rules_cls, apply_exclusions, recognition_table = an
        try:
            import pandas as pd

            df = pd.read_csv(io.StringIO(export.to_csv(rows)))
            rules = rules_cls.from_mapping(dataclasses.asdict(cfg.exclusions))
            res = apply_exclusions(df, rules)
            d["excluded"] = res.log.to_dict("records")
            tests = df[(df["kind"] == "test") & (df["video_failed"] == 0)]
            table = recognition_table(tests) if len(tests) else None
            if table is not None:
                d["rates"] = [{k: _plain(v) for k, v in rec.items()} for rec in table.to_dict("records")]
                d["rates_source"] = "analysis.recognition (all answered test trials, before exclusions)"
        except Exception as e:  # keep the dashboard up whatever the data look like
            d["analysis_error"] = f"{type(e).__name__}: {e}"
    return d
