"""Tokens, CSRF, security headers, a login rate limiter and JSON errors.

Participant tokens are `secrets.token_urlsafe(32)` (256 bits); only their SHA-256 is stored, so a
leaked database does not let anyone answer for a participant. A fast hash is enough for random
256-bit secrets (slow hashes are for guessable passwords, which is what admin passwords get).
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import deque

from flask import Flask, Response, abort, jsonify, request, session
from flask.sessions import SecureCookieSessionInterface
from itsdangerous import URLSafeTimedSerializer
from werkzeug.exceptions import HTTPException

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

    def get_signing_serializer(self, app: Flask) -> URLSafeTimedSerializer | None:
        key = (app.secret_key, tuple(app.config.get("SECRET_KEY_FALLBACKS") or ()))
        cached = self._cached
        if cached is None or cached[0] != key:
            cached = (key, super().get_signing_serializer(app))
            self._cached = cached
        return cached[1]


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
    def _api_error(e: ApiError):  # type: ignore[no-untyped-def]
        return jsonify(error=e.error, detail=e.detail), e.status, e.headers

    @app.errorhandler(HTTPException)
    def _http_error(e: HTTPException):  # type: ignore[no-untyped-def]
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
