"""Tokens, CSRF, security headers, a login rate limiter and JSON errors.

Participant tokens are `secrets.token_urlsafe(32)` (256 bits); only their SHA-256 is stored, so a
leaked database does not let anyone answer for a participant. A fast hash is enough for random
256-bit secrets (slow hashes are for guessable passwords, which is what admin passwords get).
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import secrets
import threading
import time
from collections import deque
from datetime import timedelta
from typing import TYPE_CHECKING

from flask import Flask, Response, abort, has_request_context, jsonify, request, session
from flask.sessions import SecureCookieSessionInterface
from flask.typing import ResponseReturnValue
from itsdangerous import URLSafeTimedSerializer
from sqlalchemy import delete, func, select, text
from sqlalchemy import exc as sa_exc
from werkzeug.exceptions import HTTPException

from .models import LoginAttempt, utcnow

if TYPE_CHECKING:
    from .db import Database

log = logging.getLogger(__name__)

CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
       "media-src 'self'; connect-src 'self'; object-src 'none'; base-uri 'none'; "
       "form-action 'self'; frame-ancestors 'none'")


def new_token() -> str:
    return secrets.token_urlsafe(32)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


class ApiError(Exception):
    """Raised by views; rendered as {"error", "detail"} with the status code."""

    def __init__(self, status: int, error: str, detail: str, headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status, self.error, self.detail = status, error, detail
        self.headers = dict(headers or {})  # e.g. Retry-After of a 429


def login_key(username: str, address: str | None) -> str:
    """The login limiter's key: account AND client address.

    Per address alone, everyone behind one (untrusted) proxy shares a key; per account alone, one
    attacker locks the admin out from everywhere. `address` is `request.remote_addr`, which is
    the X-Forwarded-For client only when the app trusts its proxies ([server] trusted_proxies).
    """
    return f"{address or '?'}\n{username[:64]}"


class RateLimiter:
    """At most `limit` events per `window` seconds per key (in memory, per app instance)."""

    MAX_KEYS = 10_000  # past this many keys, idle ones are dropped (key spraying must not grow memory)

    def __init__(self, limit: int, window: float) -> None:
        self.limit, self.window = limit, window
        self._events: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def hit(self, key: str) -> bool:
        """Record an event; False if the key is over its limit (the event is still counted)."""
        now = time.monotonic()
        with self._lock:
            if key not in self._events and len(self._events) >= self.MAX_KEYS:
                self._events = {k: q for k, q in self._events.items() if q and q[-1] > now - self.window}
            q = self._events.setdefault(key, deque())
            while q and q[0] <= now - self.window:
                q.popleft()
            q.append(now)
            return len(q) <= self.limit

    def blocked(self, key: str) -> bool:
        now = time.monotonic()
        with self._lock:
            q = self._events.get(key, deque())
            return sum(1 for t in q if t > now - self.window) >= self.limit


class LoginLimiter:
    """At most `limit` failed log-ins per `window` seconds per key, counted in the database.

    Kept in the `login_attempts` table so that every server process (gunicorn forks several) and
    every app on the same database share one count: in memory, each of 8 processes allowed its
    own 5. `reserve` counts and records an attempt in one serialised transaction BEFORE the
    password is checked, so concurrent guesses from several processes cannot all slip in under
    the limit; a successful log-in then clears the key (`succeeded`), a failure keeps its row.
    """

    def __init__(self, db: Database, limit: int = 5, window: float = 300.0) -> None:
        self.db, self.limit, self.window = db, limit, window
        self._pg = not db.url.startswith("sqlite")

    def reserve(self, key: str) -> int | None:
        """Record an attempt for `key`; its row id, or None if the key is at its limit (nothing recorded)."""
        now = utcnow()
        since = now - timedelta(seconds=self.window)
        with self.db.writing() as s:  # SQLite: BEGIN IMMEDIATE plus the write lock serialise it
            if self._pg:  # PostgreSQL: one key's attempts queue on a transaction-scoped lock
                s.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _lock_id(key)})
            n = s.scalar(select(func.count()).select_from(LoginAttempt).where(
                LoginAttempt.key == key, LoginAttempt.attempted_at > since)) or 0
            if n >= self.limit:
                return None
            # old rows go as new ones come (indexed on attempted_at, so cheap): the table holds
            # at most one window's failures
            s.execute(delete(LoginAttempt).where(LoginAttempt.attempted_at <= since))
            row = LoginAttempt(key=key, attempted_at=now)
            s.add(row)
            s.flush()
            return int(row.id)

    def succeeded(self, key: str) -> None:
        """The password was right: the key's failures are forgiven (the reserved row too)."""
        with self.db.writing() as s:
            s.execute(delete(LoginAttempt).where(LoginAttempt.key == key))

    def blocked(self, key: str) -> bool:
        """Whether `key` is at its limit now (read only)."""
        since = utcnow() - timedelta(seconds=self.window)
        with self.db.reading() as s:
            n = s.scalar(select(func.count()).select_from(LoginAttempt).where(
                LoginAttempt.key == key, LoginAttempt.attempted_at > since)) or 0
        return n >= self.limit


def _lock_id(key: str) -> int:
    """A signed 64-bit advisory-lock id for `key`."""
    return int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:8], "big", signed=True)


def csrf_token() -> str:
    tok = session.get("csrf")
    if not tok:
        tok = secrets.token_urlsafe(24)
        session["csrf"] = tok
    return tok


def check_csrf() -> None:
    """Abort 400 unless the form carries this session's CSRF token."""
    sent = request.form.get("csrf_token", "")
    good = session.get("csrf", "")
    if not good or not hmac.compare_digest(sent, good):
        abort(400, description="missing or wrong CSRF token (reload the page and try again)")


class CachedSerializerSessionInterface(SecureCookieSessionInterface):
    """Flask's signed-cookie sessions, with the signing serializer built once per secret key.

    The stock interface builds it on every request, API calls included (which never use the
    session); the cookies, signatures and checks are exactly the stock ones.
    """

    _cached: tuple[tuple[object, ...], URLSafeTimedSerializer | None] | None = None

    def get_cookie_secure(self, app: Flask) -> bool:
        """`Secure` when configured (GESTURELAB_SECURE_COOKIES) or when this request came over
        HTTPS: behind a trusted proxy that is X-Forwarded-Proto (ProxyFix), never an untrusted header."""
        return bool(app.config["SESSION_COOKIE_SECURE"]) or (has_request_context() and request.is_secure)

    def get_signing_serializer(self, app: Flask) -> URLSafeTimedSerializer | None:
        key = (app.secret_key, tuple(app.config.get("SECRET_KEY_FALLBACKS") or ()))
        cached = self._cached
        if cached is None or cached[0] != key:
            cached = (key, super().get_signing_serializer(app))
            self._cached = cached
        return cached[1]


def database_errors() -> tuple[type[Exception], ...]:
    """What a database that is down, read-only or full raises, through SQLAlchemy or the DB-API.

    Not IntegrityError, ProgrammingError or DataError: those are conflicts or bugs, not outages.
    """
    import sqlite3

    errs: list[type[Exception]] = [sa_exc.OperationalError, sa_exc.InternalError, sa_exc.InterfaceError,
                                       sa_exc.TimeoutError, sa_exc.DisconnectionError,
                                       sqlite3.OperationalError, sqlite3.InternalError, sqlite3.InterfaceError]
    try:
        import psycopg2
    except ImportError:  # SQLite only
        pass
    else:
        errs += [psycopg2.OperationalError, psycopg2.InternalError, psycopg2.InterfaceError]
    return tuple(errs)


def database_reason(e: BaseException) -> str:
    """A participant-readable reason for a database outage (the driver's text stays in the log)."""
    msg = str(e).lower()
    if "read-only" in msg or "readonly" in msg or "read only" in msg:
        return "the database is read-only at the moment"
    if "full" in msg or "no space" in msg:
        return "the database is full at the moment"
    if "locked" in msg or "timeout" in msg or "timed out" in msg:
        return "the database is busy at the moment"
    return "the database cannot be reached at the moment"


def install(app: Flask) -> None:
    """Security headers and JSON errors on every response of `app`."""

    app.session_interface = CachedSerializerSessionInterface()

    @app.after_request
    def _headers(resp: Response) -> Response:
        resp.headers.setdefault("Content-Security-Policy", CSP)
        resp.headers["X-Frame-Options"] = "DENY"
        resp.headers["X-Content-Type-Options"] = "nosniff"
        resp.headers["Referrer-Policy"] = "no-referrer"
        resp.headers.setdefault("Cross-Origin-Opener-Policy", "same-origin")
        if request.path.startswith(("/api/", "/admin")) and "Cache-Control" not in resp.headers:
            resp.headers["Cache-Control"] = "no-store"
        return resp

    @app.errorhandler(ApiError)
    def _api_error(e: ApiError) -> ResponseReturnValue:
        resp = jsonify(error=e.error, detail=e.detail)
        resp.status_code = e.status
        resp.headers.update(e.headers)  # e.g. Retry-After of a 429
        if e.status == 503:
            resp.headers["Retry-After"] = "5"
            resp.headers["Cache-Control"] = "no-store"  # a clip's 503 must not be cached with it
        return resp

    def _database_down(e: BaseException) -> ResponseReturnValue:
        # Nothing was stored by the failed request (its transaction rolled back) and everything
        # committed before is untouched; the page retries 5xx, so say 503 and why.
        log.error("database unavailable on %s %s: %s: %s", request.method, request.path, type(e).__name__, e)
        detail = f"{database_reason(e)}; answers already stored are safe, please retry in a moment"
        if request.path.startswith("/api/") or request.path.endswith(".json") or \
                request.accept_mimetypes.best == "application/json":
            resp = jsonify(error="database_unavailable", detail=detail)
        else:
            resp = Response(f"Service unavailable: {detail}.", mimetype="text/plain")
        resp.status_code = 503
        resp.headers["Retry-After"] = "5"
        resp.headers["Cache-Control"] = "no-store"
        return resp

    for err in database_errors():
        app.register_error_handler(err, _database_down)

    @app.errorhandler(HTTPException)
    def _http_error(e: HTTPException) -> ResponseReturnValue:
        name = (e.name or "error").lower().replace(" ", "_")
        if request.path.startswith("/api/") or request.accept_mimetypes.best == "application/json":
            resp = jsonify(error=name, detail=e.description or e.name)
            resp.status_code = e.code or 500
            # keep what the exception says about itself: Allow of a 405 (RFC 9110), Retry-After...
            for k, v in e.get_headers():
                if k.lower() != "content-type":
                    resp.headers[k] = v
            return resp
        return e
