"""A participant's run: creation with a reserved design slot, next trial, answers, video failures.

Every function takes the app `State` and works in its own database transaction, so each answer is
committed before the next trial can be served, and a crash loses nothing that was acknowledged.
Errors are raised as `ApiError` with the HTTP status the API returns.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any, NamedTuple

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from . import hotsql, schemas
from .assign import plan_trials
from .config import StudyConfig
from .db import Database
from .manifest import Manifest
from .models import Participant, Response, Study, Trial, utcnow
from .security import ApiError, LoginLimiter, hash_token, new_token


@dataclass
class State:
    """Everything a request needs; lives in app.extensions["gesturelab"], never at module level."""

    cfg: StudyConfig
    manifest: Manifest
    db: Database
    study_id: int
    login_limiter: LoginLimiter = field(init=False, repr=False)  # in the database: shared by all processes
    # JSON fragments every trial carries, built once (the config and manifest never change while
    # the app runs): the answer options and each clip's description.
    options_json: list[dict[str, Any]] = field(init=False, repr=False)
    clips_json: dict[tuple[str, str], dict[str, Any]] = field(init=False, repr=False)
    sql: hotsql.Statements = field(init=False, repr=False)  # the hot path's prepared statements
    address_key: bytes = b""  # keys participants.address_hash (see address_key)

    def __post_init__(self) -> None:
        self.login_limiter = LoginLimiter(self.db)
        self.sql = hotsql.Statements(self.db.engine.dialect)
        self.options_json = [o.as_json() for o in self.cfg.options]
        self.clips_json = {}
        for cid, c in self.manifest.clips.items():
            for role in ("A", "B"):
                d: dict[str, Any] = {"role": role, "url": f"/clips/{c.key}.mp4", "duration_s": c.duration_s,
                                     "width": c.width, "height": c.height}
                if c.poster is not None:
                    d["poster"] = f"/clips/{c.key}.png"
                self.clips_json[role, cid] = d

    @property
    def timeout(self) -> timedelta:
        return timedelta(minutes=self.cfg.reservation_timeout_min)


def ensure_study(db: Database, name: str) -> int:
    with db.writing() as s:
        sid = s.scalar(select(Study.id).where(Study.name == name))
        if sid is None:
            st = Study(name=name)
            s.add(st)
            s.flush()
            sid = st.id
        return int(sid)


def address_key(db: Database, study_id: int, secret: str | None) -> bytes:
    """The HMAC key of participants.address_hash, the same in every process and after restarts.

    It is derived from $GESTURELAB_SECRET_KEY (`secret`) when that is set, which a leaked
    database does not contain, so its hashes cannot be reversed by trying all 2**32 IPv4
    addresses; without it, from the study's name and creation time alone (still stable across
    processes and restarts, still no raw address stored, but reversible by whoever holds the
    database). Deployments with several processes set the secret anyway (sessions need it)."""
    with db.reading() as s:
        name, created = s.execute(select(Study.name, Study.created_at).where(Study.id == study_id)).one()
    salt = f"gesturelab address hash v1\n{name}\n{created.isoformat() if created else ''}".encode()
    return hmac.new((secret or "").encode("utf-8"), salt, hashlib.sha256).digest()


def hash_address(key: bytes, address: str | None) -> str | None:
    """HMAC-SHA256 of a client address (hex, 64 characters); None without an address."""
    if not address:
        return None
    return hmac.new(key, address.encode("utf-8", "replace"), hashlib.sha256).hexdigest()


def _payload(body: Any) -> Any:
    """The parsed body: the API passes a callable (api.Body) that raises its parse error only
    when asked, so authenticated endpoints answer 401 before judging the body."""
    return body() if callable(body) else body


def is_paused(state: State) -> bool:
    with state.db.reading() as s:
        return bool(s.scalar(select(Study.paused).where(Study.id == state.study_id)))


def set_paused(state: State, paused: bool) -> None:
    with state.db.writing() as s:
        s.execute(update(Study).where(Study.id == state.study_id).values(paused=paused))


def _clean(value: Any, name: str, limit: int = 128) -> str | None:
    if value is None or value == "":
        return None
    if not isinstance(value, str) or len(value) > limit or any(ord(c) < 32 for c in value):
        raise ApiError(400, "invalid_body", f"{name} must be a printable string of at most {limit} characters")
    return value


def create_participant(state: State, body: Any, bearer: str | None, user_agent: str | None,
                       address: str | None = None) -> tuple[int, dict[str, Any]]:
    """POST /participants: (status, payload). Same external id again: resume (own token) or 409.

    New runs from one client `address` are limited to [study] max_joins_per_address per
    join_window_hours (429), counted in the database so every server process shares the count."""
    body = schemas.validate("Join", _payload(body))
    ext = _clean(body.get("external_id"), "external_id")
    study_ext = _clean(body.get("study_id"), "study_id")
    session_ext = _clean(body.get("session_id"), "session_id")
    preflight = validate_preflight(state.cfg, body.get("preflight"), state.manifest.has_sound)
    sql, sid = state.sql, state.study_id
    addr = hash_address(state.address_key, address)
    limit, window = state.cfg.max_joins_per_address, timedelta(hours=state.cfg.join_window_hours)
    agent = (user_agent or "").replace("\x00", "")[:512] or None

    def create(cur: Any) -> tuple[int, dict[str, Any]]:
        # Only what picks the design row runs under the study lock (from lock_study to the
        # commit); an external id taken meanwhile by another join is caught by its unique index.
        now = utcnow()
        if ext is not None:
            old = sql.participant_by_external.run(cur, {"study_id": sid, "external_id": ext}).fetchone()
            if old is not None:
                if bearer and secrets.compare_digest(hash_token(bearer), old[1]):
                    _touch_core(cur, state, _Who(old[0], old[2], old[3], old[4], True), now)
                    return 200, {"participant_id": old[0], "token": bearer, "resumed": True}
                raise ApiError(409, "already_started",
                               f"a run for external_id {ext!r} exists; continue it in the browser "
                               "where it was started (its token is required to resume)")
        if sql.lock_study.run(cur, {"study_id": sid}).fetchone()[0]:
            raise ApiError(503, "paused", "the study is paused; please try again later")
        sql.expire_reservations.run(cur, {"study_id": sid, "active": "active", "now": now,
                                          "v_abandoned": "abandoned", "v_none": None})
        if limit and addr is not None:
            n, oldest = sql.joins_from_address.run(cur, {"study_id": sid, "address_hash": addr,
                                                          "since": now - window}).fetchone()
            if n >= limit:
                wait = max(1, int(((_as_datetime(oldest) or now) + window - now).total_seconds()) + 1)
                raise ApiError(429, "too_many_joins",
                               f"{n} runs were started from this network address in the last "
                               f"{state.cfg.join_window_hours:g} h (the study allows {limit}); "
                               "try again later", headers={"Retry-After": str(wait)})
        held, first_free = sql.held_and_first_free.run(cur, {"study_id": sid}).fetchone()
        if held >= state.cfg.target_participants:
            raise ApiError(503, "study_full", "the study has all the participants it needs")
        slot = int(first_free)
        token, pid = new_token(), secrets.token_hex(8)
        seed = secrets.randbelow(2**31 - 1)
        sql.insert_participant.run(cur, {
            "v_id": pid, "v_study_id": sid, "v_external_id": ext, "v_study_ext": study_ext,
            "v_session_ext": session_ext, "v_token_hash": hash_token(token), "v_seed": seed, "v_slot": slot,
            "v_held_slot": slot, "v_status": "active", "v_n_options": state.cfg.n_options, "v_created_at": now,
            "v_last_seen_at": now, "v_reserved_until": now + state.timeout,
            "v_user_agent": agent, "v_preflight": preflight, "v_address_hash": addr})
        sql.insert_trial.run_many(cur, [
            {"v_id": secrets.token_hex(10), "v_participant_id": pid, "v_index": i, "v_kind": t.kind,
             "v_pair_id": t.pair_id, "v_base": t.base, "v_swapped": t.swapped, "v_left_role": t.left_role,
             "v_clip_a": t.clip_a, "v_clip_b": t.clip_b, "v_true_dimension": t.true_dimension,
             "v_true_direction": t.true_direction, "v_magnitude": t.magnitude,
             "v_expected_dimension": t.expected_dimension, "v_expected_direction": t.expected_direction,
             "v_video_failed": False, "v_replaces": None,
             "v_duration_a_s": t.duration_a_s, "v_duration_b_s": t.duration_b_s}
            for i, t in enumerate(plan_trials(state.cfg, state.manifest, slot, seed))])
        return 201, {"participant_id": pid, "token": token}

    for _attempt in range(20):
        try:
            return state.db.run_write(create)
        except state.db.integrity_errors:
            continue  # the same external id joined meanwhile (looked up before the lock): look again
    raise ApiError(503, "busy", "could not reserve a place in the design; please retry")


def _as_datetime(v: Any) -> datetime | None:
    """A DB-API timestamp (SQLite hands aggregate results back as text)."""
    if v is None or isinstance(v, datetime):
        return v
    return datetime.fromisoformat(str(v))


# The pre-flight check's result as the page sends it with the join (known keys only, bounded).
PREFLIGHT_KEYS: dict[str, tuple[type, Any]] = {
    "clip_played": (bool, None),          # the test clip reached its end
    "saw_motion": (bool, None),           # the participant confirmed seeing it move
    "first_frame_ms": (int, (0, 600_000)),  # from play() to the first frame shown
    "viewport_width": (int, (1, 100_000)),
    "viewport_height": (int, (1, 100_000)),
    "device_class": (str, ("desktop", "tablet", "phone")),
    "pointer": (str, ("fine", "coarse", "none")),
    "audio_heard": (bool, None),          # studies with sound: the beep count was answered right
    "audio_attempts": (int, (0, 10)),     # sound checks taken (a new random count each time)
}


def validate_preflight(cfg: StudyConfig, value: Any, sound: bool = False) -> dict[str, Any] | None:
    """The optional `preflight` object of a join, checked against the study's device rules
    (and, where the study has sound, that the sound check was passed).

    The page refuses a failing device before joining; the server repeats the rules on what the
    page reports, so a page out of date cannot let such a run in (it cannot see the device itself).
    """
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ApiError(400, "invalid_body", "preflight must be an object")
    out: dict[str, Any] = {}
    for k, v in value.items():
        if k not in PREFLIGHT_KEYS:
            raise ApiError(400, "invalid_body", f"unknown preflight field {k!r}; expected {', '.join(PREFLIGHT_KEYS)}")
        typ, allowed = PREFLIGHT_KEYS[k]
        if v is None:
            continue
        ok = isinstance(v, typ) and not (typ is int and isinstance(v, bool))
        if ok and typ is int:
            ok = allowed[0] <= v <= allowed[1]
        elif ok and typ is str:
            ok = v in allowed
        if not ok:
            raise ApiError(400, "invalid_body", f"preflight.{k} has an invalid value {v!r}")
        out[k] = v
    w, h = out.get("viewport_width"), out.get("viewport_height")
    if (out.get("saw_motion") is False or (sound and out.get("audio_heard") is not True)
            or (cfg.desktop_only and out.get("device_class") in ("tablet", "phone"))
            or (w is not None and w < cfg.min_viewport_width)
            or (h is not None and h < cfg.min_viewport_height)):
        raise ApiError(422, "preflight_failed", "this device or window does not meet the study's requirements")
    return out


def authenticate(state: State, s: Session, bearer: str | None) -> Participant:
    if not bearer:
        raise ApiError(401, "unauthorized", "send Authorization: Bearer <token>")
    p = s.scalar(select(Participant).where(Participant.token_hash == hash_token(bearer),
                                           Participant.study_id == state.study_id))
    if p is None:
        raise ApiError(401, "unauthorized", "unknown or revoked token")
    return p


def own(state: State, s: Session, bearer: str | None, participant_id: str) -> Participant:
    p = authenticate(state, s, bearer)
    if p.id != participant_id:
        exists = s.get(Participant, participant_id) is not None
        if exists:
            raise ApiError(403, "forbidden", "this token belongs to another participant")
        raise ApiError(404, "not_found", f"no participant {participant_id!r}")
    return p


def _touch(s: Session, state: State, p: Participant, now: datetime) -> None:
    """Extend the reservation; an abandoned run that comes back re-takes its slot if still free."""
    p.last_seen_at = now
    p.reserved_until = now + state.timeout
    if p.status == "abandoned":
        taken = s.scalar(select(func.count()).select_from(Participant).where(
            Participant.study_id == p.study_id, Participant.held_slot == p.slot))
        p.status = "active"
        p.held_slot = p.slot if not taken else None


def _pending(s: Session, p: Participant) -> list[Trial]:
    answered = select(Response.trial_id).where(Response.participant_id == p.id)
    return list(s.scalars(select(Trial).where(Trial.participant_id == p.id, Trial.video_failed.is_(False),
                                              Trial.id.not_in(answered)).order_by(Trial.index)))


def clip_json(state: State, role: str, clip_id: str) -> dict[str, Any]:
    """A clip as the API shows it (a fresh copy of the precomputed dict, safe to modify)."""
    return dict(state.clips_json[role, clip_id])


def trial_json(state: State, t: Any, position: int, total: int, n_practice: int) -> dict[str, Any]:
    d: dict[str, Any] = {
        "trial_id": t.id, "index": position, "total": total, "kind": t.kind,
        # shared precomputed dicts: the response is serialised at once and never modified
        "clips": [state.clips_json["A", t.clip_a], state.clips_json["B", t.clip_b]],
        "options": state.options_json,
        "left_role": t.left_role, "practice_total": n_practice,
        "replay_limit": state.cfg.replay_limit, "must_watch": state.cfg.must_watch,
    }
    if t.kind == "attention":
        label = state.cfg.label_of(t.expected_dimension, t.expected_direction)
        d["attention"] = {"dimension": t.expected_dimension, "direction": t.expected_direction,
                          "label": label,
                          "text": f"Attention check: whatever you see, please answer \u201c{label}\u201d."}
    return d


@dataclass(frozen=True)
class _Who:
    """The authenticated participant's columns the hot paths use."""

    id: str
    status: str
    slot: int
    held_slot: int | None
    stale: bool          # the reservation is due for extending (see _fresh_until)


class _Row(NamedTuple):
    """One trial of the participant's list with its answer (r_id None while unanswered).

    A NamedTuple, not a dataclass: 28 of these are built per request."""

    id: str
    kind: str
    clip_a: str
    clip_b: str
    left_role: str
    true_dimension: str | None
    true_direction: int | None
    expected_dimension: str | None
    expected_direction: int | None
    video_failed: int           # 0/1 on SQLite, bool on PostgreSQL: read it as a truth value
    r_id: str | None
    r_dim: str | None
    r_dir: int | None


def _fresh_until(state: State, now: datetime) -> datetime:
    """Reservations are extended at most every minute (or tenth of the timeout), so most reads
    stay reads: one ending before this instant is stale."""
    return now + state.timeout - min(timedelta(seconds=60), state.timeout / 10)


def _auth_core(cur: Any, state: State, bearer: str | None, now: datetime, participant_id: str | None = None
               ) -> tuple[_Who, list[_Row]]:
    """(participant, its trials in order with their answers) for a bearer token, in one query."""
    if not bearer:
        raise ApiError(401, "unauthorized", "send Authorization: Bearer <token>")
    sql = state.sql
    rows = sql.participant_trials.run(cur, {"token_hash": hash_token(bearer), "study_id": state.study_id,
                                            "fresh": _fresh_until(state, now)}).fetchall()
    if not rows:
        raise ApiError(401, "unauthorized", "unknown or revoked token")
    r0 = rows[0]
    p = _Who(r0[0], r0[1], r0[2], r0[3], r0[1] == "abandoned" or bool(r0[4]))
    if participant_id is not None and p.id != participant_id:
        if sql.participant_exists.run(cur, {"pid": participant_id}).fetchone() is not None:
            raise ApiError(403, "forbidden", "this token belongs to another participant")
        raise ApiError(404, "not_found", f"no participant {participant_id!r}")
    make = _Row._make
    return p, [make(r[5:]) for r in rows if r[5] is not None]


def _slot_taken(cur: Any, state: State, slot: int) -> bool:
    return bool(state.sql.slot_taken.run(cur, {"study_id": state.study_id, "slot": slot}).fetchone()[0])


def _touch_core(cur: Any, state: State, p: _Who, now: datetime) -> None:
    """Extend the reservation; an abandoned run that comes back re-takes its slot if still free."""
    vals: dict[str, Any] = {"pid": p.id, "v_now": now, "v_until": now + state.timeout}
    if p.status == "abandoned":
        state.sql.revive.run(cur, {**vals, "v_status": "active",
                                   "v_held": None if _slot_taken(cur, state, p.slot) else p.slot})
    else:
        state.sql.touch.run(cur, vals)


def _complete_core(cur: Any, state: State, p: _Who, now: datetime) -> None:
    vals: dict[str, Any] = {"pid": p.id, "v_now": now, "v_status": "completed"}
    if p.held_slot is None:  # an abandoned run finishing late gets its slot back if it is free
        state.sql.complete_reclaim.run(cur, {**vals, "v_held": None if _slot_taken(cur, state, p.slot) else p.slot})
    else:
        state.sql.complete.run(cur, vals)


def next_trial(state: State, bearer: str | None, participant_id: str) -> dict[str, Any]:
    """The first unanswered trial (read-only unless the reservation needs extending)."""
    now = utcnow()
    with state.db.read_cursor() as cur:
        p, trials = _auth_core(cur, state, bearer, now, participant_id)
    if p.status == "returned":
        raise ApiError(409, "returned", "this run was returned and cannot continue")
    live = [t for t in trials if not t.video_failed]
    pending = [t for t in live if t.r_id is None]
    if not pending:
        if p.status != "completed":
            state.db.run_write(lambda cur: _complete_core(cur, state, p, now))
        return {"done": True, "completion_code": state.cfg.completion_code, "redirect_url": _redirect(state)}
    if p.stale:
        state.db.run_write(lambda cur: _touch_core(cur, state, p, now))
    t = pending[0]
    n_practice = sum(1 for x in live if x.kind == "practice")
    d = trial_json(state, t, live.index(t), len(live), n_practice)
    if len(pending) > 1:
        nxt = pending[1]
        d["prefetch"] = [state.clips_json["A", nxt.clip_a]["url"], state.clips_json["B", nxt.clip_b]["url"]]
    return {"done": False, "trial": d}


def _redirect(state: State) -> str | None:
    url = state.cfg.redirect_url
    return url.replace("{code}", state.cfg.completion_code) if url else None


def _int(body: dict[str, Any], key: str, lo: int, hi: int, required: bool = False) -> int | None:
    v = body.get(key)
    if v is None:
        if required:
            raise ApiError(400, "invalid_body", f"{key} is required")
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ApiError(400, "invalid_body", f"{key} must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def validate_answer(cfg: StudyConfig, body: Any) -> dict[str, Any]:
    """An answer body: the shared schema (schemas.ANSWER), then what depends on the study."""
    body = schemas.validate("Answer", body)
    dim, direction = body.get("dimension", "missing"), body.get("direction", "missing")
    if dim == "missing" or direction == "missing":
        raise ApiError(400, "invalid_body", "dimension and direction are required (null = no difference)")
    if dim is None:
        if direction is not None:
            raise ApiError(400, "invalid_body", "direction must be null when dimension is null")
        if not cfg.no_difference:
            raise ApiError(422, "invalid_answer", "this study has no 'no difference' option")
    else:
        if dim not in cfg.dimensions:
            raise ApiError(422, "invalid_answer", f"dimension {dim!r} is not one of {', '.join(cfg.dimensions)}")
        if isinstance(direction, bool) or direction not in (1, -1):
            raise ApiError(422, "invalid_answer", f"direction must be 1 or -1, got {direction!r}")
    cov = _fraction(body, "watch_coverage")
    vis_a, vis_b = _fraction(body, "visible_a"), _fraction(body, "visible_b")
    out = {"dimension": dim, "direction": direction,
           "rt_ms": _int(body, "rt_ms", 0, 3_600_000, required=True),
           "replays_a": _int(body, "replays_a", 0, 1000) or 0,
           "replays_b": _int(body, "replays_b", 0, 1000) or 0,
           "watch_coverage": cov, "visible_a": vis_a, "visible_b": vis_b,
           "rt_shown_ms": _int(body, "rt_shown_ms", 0, 3_600_000),
           "blur_count": _int(body, "blur_count", 0, 100_000) or 0,
           "screen_width": _int(body, "screen_width", 1, 100_000),
           "screen_height": _int(body, "screen_height", 1, 100_000)}
    if max(out["replays_a"], out["replays_b"]) > cfg.replay_limit:
        raise ApiError(422, "replay_limit", f"at most {cfg.replay_limit} replays are allowed")
    if cfg.must_watch and out["watch_coverage"] is not None and out["watch_coverage"] < 0.95:
        raise ApiError(422, "must_watch", "both clips must be watched to the end before answering")
    # A clip that "ended" off-screen was not watched: the page reports the share of each clip's
    # playback that was in view, and must-watch holds it to the same 95 % as the coverage.
    if cfg.must_watch and any(v is not None and v < 0.95 for v in (vis_a, vis_b)):
        raise ApiError(422, "must_watch", "both clips must be watched while visible on the screen")
    return out


def _fraction(body: dict[str, Any], key: str) -> float | None:
    """An optional number in [0, 1] (a share of a clip's playback), as a float."""
    v = body.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1:
        raise ApiError(400, "invalid_body", f"{key} must be a number in [0, 1], got {v!r}")
    return float(v)


def _expected(t: Any) -> tuple[str | None, int | None]:
    if t.kind == "catch":
        return None, None
    if t.kind == "attention":
        return t.expected_dimension, t.expected_direction
    return t.true_dimension, t.true_direction


def _own_trial(state: State, s: Session, p: Participant, trial_id: str) -> Trial:
    t = s.get(Trial, trial_id)
    if t is None or t.participant_id != p.id:
        raise ApiError(404, "not_found", f"no trial {trial_id!r} for this participant")
    return t


def submit_response(state: State, bearer: str | None, trial_id: str, body: Any) -> tuple[int, dict[str, Any]]:
    """Store an answer: idempotent for the same answer, 409 for a different one or out of order.

    The checks read a snapshot outside the write lock; the write transaction itself only confirms
    that the participant's answer count is still the snapshot's (else it starts again), inserts
    and, on the last trial, completes the run. Keeping the locked section short is what lets many
    server threads share one SQLite file (bench/app.py).
    """
    answer: dict[str, Any] | None = None
    sql = state.sql
    for _attempt in range(5):
        now = utcnow()
        with state.db.read_cursor() as cur:
            p, trials = _auth_core(cur, state, bearer, now)
        if answer is None:  # after the token (401 first), once
            answer = validate_answer(state.cfg, _payload(body))
            values = {f"v_{k}": answer[k] for k in hotsql.ANSWER_COLUMNS}
        if p.status == "returned":
            raise ApiError(409, "returned", "this run was returned and cannot continue")
        t = next((x for x in trials if x.id == trial_id), None)
        if t is None:
            raise ApiError(404, "not_found", f"no trial {trial_id!r} for this participant")
        if t.r_id is not None:
            if t.r_dim == answer["dimension"] and t.r_dir == answer["direction"]:
                return 200, {"trial_id": trial_id, "stored": False, **_feedback(state, t, answer)}
            raise ApiError(409, "already_answered", "this trial already has a different answer")
        if t.video_failed:
            raise ApiError(409, "trial_replaced", "this trial was reported as not playing and replaced")
        pending = [x for x in trials if not x.video_failed and x.r_id is None]
        if pending[0].id != t.id:
            raise ApiError(409, "not_current", "answer the trials in order: this is not the current trial")
        n_answered = sum(1 for x in trials if x.r_id is not None)
        last = len(pending) == 1
        row = {**values, "v_trial_id": t.id, "v_pid": p.id, "v_now": now, "v_failed": False}

        def write(cur: Any, p: _Who = p, now: datetime = now, last: bool = last, n_answered: int = n_answered,
                  row: dict[str, Any] = row) -> None:
            if sql.count_answers.run(cur, {"pid": p.id}).fetchone()[0] != n_answered:
                raise _Changed
            sql.insert_answer.run(cur, row)
            if last:
                _complete_core(cur, state, p, now)
            elif p.stale:
                _touch_core(cur, state, p, now)

        try:
            state.db.run_write(write)
        except _Changed:
            continue  # another answer of this participant landed in between: look again
        except state.db.integrity_errors:
            continue  # the same trial was answered concurrently: the next pass compares
        return 201, {"trial_id": trial_id, "stored": True, **_feedback(state, t, answer)}
    raise ApiError(503, "busy", "the answer could not be stored; please retry")


class _Changed(Exception):
    """The participant's answers changed between the snapshot and the write."""


def _feedback(state: State, t: Any, answer: dict[str, Any]) -> dict[str, Any]:
    if t.kind != "practice" or not state.cfg.practice_feedback:
        return {}
    dim, direction = _expected(t)
    ok = answer["dimension"] == dim and answer["direction"] == direction
    return {"feedback": {"correct": ok, "expected": {"dimension": dim, "direction": direction,
                                                     "label": state.cfg.label_of(dim, direction)}}}


def report_video_failure(state: State, bearer: str | None, trial_id: str, body: Any) -> dict[str, Any]:
    """Mark the trial failed (not the participant's fault) and append a replacement if allowed."""
    with state.db.writing() as s:
        p = authenticate(state, s, bearer)
        schemas.validate("VideoFailed", _payload(body))
        t = _own_trial(state, s, p, trial_id)
        if t.video_failed:
            rep = s.scalar(select(Trial.id).where(Trial.replaces == t.id))
            return {"trial_id": t.id, "replaced": rep is not None, "stored": False}
        if s.get(Response, trial_id) is not None:
            raise ApiError(409, "already_answered", "this trial was already answered")
        pending = _pending(s, p)
        if not pending or pending[0].id != t.id:
            raise ApiError(409, "not_current", "only the current trial can be reported")
        _touch(s, state, p, utcnow())
        t.video_failed = True
        n_failed = s.scalar(select(func.count()).select_from(Trial).where(
            Trial.participant_id == p.id, Trial.video_failed.is_(True))) or 0
        replaced = n_failed <= state.cfg.max_video_failures
        if replaced:
            last = s.scalar(select(func.max(Trial.index)).where(Trial.participant_id == p.id)) or 0
            s.add(Trial(id=secrets.token_hex(10), participant_id=p.id, index=last + 1, kind=t.kind,
                        pair_id=t.pair_id, base=t.base, swapped=t.swapped, left_role=t.left_role,
                        clip_a=t.clip_a, clip_b=t.clip_b, true_dimension=t.true_dimension,
                        true_direction=t.true_direction, magnitude=t.magnitude,
                        expected_dimension=t.expected_dimension,
                        expected_direction=t.expected_direction, replaces=t.id,
                        duration_a_s=t.duration_a_s, duration_b_s=t.duration_b_s))
        return {"trial_id": t.id, "replaced": replaced, "stored": True}


def oracle(state: State, bearer: str | None, trial_id: str) -> dict[str, Any]:
    """The expected answer, for simulated participants only (study config allow_bots = true)."""
    if not state.cfg.allow_bots:
        raise ApiError(404, "not_found", "no such endpoint")
    with state.db.reading() as s:
        p = authenticate(state, s, bearer)
        t = _own_trial(state, s, p, trial_id)
        dim, direction = _expected(t)
        return {"kind": t.kind, "dimension": dim, "direction": direction}


DEMOGRAPHIC_KEYS = {"age": (int, 16, 120), "gender": (str, 0, 64), "handedness": (str, 0, 32),
                    "native_language": (str, 0, 64), "device": (str, 0, 64),
                    "screen_width": (int, 1, 100000), "screen_height": (int, 1, 100000)}
QUESTIONNAIRE_KEYS = {"difficulty": (int, 1, 5), "videos_ok": (bool, 0, 1), "strategy": (str, 0, 2000),
                      "comments": (str, 0, 2000)}


def _validate_form(body: Any, spec: dict[str, tuple[type, int, int]]) -> dict[str, Any]:
    if not isinstance(body, dict):
        raise ApiError(400, "invalid_body", "expected a JSON object")
    out: dict[str, Any] = {}
    for k, v in body.items():
        if k not in spec:
            raise ApiError(400, "invalid_body", f"unknown field {k!r}; expected {', '.join(spec)}")
        typ, lo, hi = spec[k]
        if v is None or v == "":
            continue
        if typ is int and (isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi):
            raise ApiError(422, "invalid_value", f"{k} must be an integer in [{lo}, {hi}]")
        if typ is str and (not isinstance(v, str) or len(v) > hi):
            raise ApiError(422, "invalid_value", f"{k} must be text of at most {hi} characters")
        if typ is bool and not isinstance(v, bool):
            raise ApiError(422, "invalid_value", f"{k} must be true or false")
        out[k] = v
    return out


def save_form(state: State, bearer: str | None, participant_id: str, which: str, body: Any) -> dict[str, Any]:
    with state.db.writing() as s:
        p = own(state, s, bearer, participant_id)
        raw = schemas.validate("Demographics" if which == "demographics" else "Questionnaire", _payload(body))
        data = _validate_form(raw, DEMOGRAPHIC_KEYS if which == "demographics" else QUESTIONNAIRE_KEYS)
        _touch(s, state, p, utcnow())
        setattr(p, which, data)
    return {"stored": True}


def participant_status(state: State, bearer: str | None, participant_id: str) -> dict[str, Any]:
    with state.db.reading() as s:
        p = own(state, s, bearer, participant_id)
        live = s.scalar(select(func.count()).select_from(Trial).where(
            Trial.participant_id == p.id, Trial.video_failed.is_(False))) or 0
        answered = s.scalar(select(func.count()).select_from(Response).where(
            Response.participant_id == p.id)) or 0
        return {"participant_id": p.id, "status": p.status, "answered": answered, "total": live,
                "demographics_done": p.demographics is not None,
                "questionnaire_done": p.questionnaire is not None}
