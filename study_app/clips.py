"""Clip serving by opaque key (looked up in the manifest), with Range, ETag and long caching.

The key is matched against the manifest's table, never joined into a path: the file that is sent
was fixed and checked when the manifest was loaded. Clip content never changes under a key (the key
is a prefix of the content hash), so caches may keep it for a year ("immutable").
"""

from __future__ import annotations

import re
from pathlib import Path

from flask import Blueprint, Response, current_app, send_file
from flask.typing import ResponseReturnValue

from .security import ApiError
from .state import app_state

bp = Blueprint("clips", __name__)
KEY = re.compile(r"[0-9a-f]{32}")
ONE_YEAR = 365 * 24 * 3600


@bp.get("/clips/<key>.mp4")
def clip(key: str) -> ResponseReturnValue:
    c = app_state().manifest.by_key(key) if KEY.fullmatch(key) else None
    if c is None:
        raise ApiError(404, "not_found", "no such clip")
    resp = _send(c.path, c.id, "video/mp4", etag=c.sha256)
    resp.headers["Cache-Control"] = f"public, max-age={ONE_YEAR}, immutable"
    resp.headers["Accept-Ranges"] = "bytes"
    resp.headers.pop("Content-Disposition", None)  # it would name the file, i.e. the condition
    return resp


@bp.get("/clips/<key>.png")
def poster(key: str) -> ResponseReturnValue:
    """The clip's poster frame (manifest field `poster`), shown before the video plays."""
    c = app_state().manifest.by_key(key) if KEY.fullmatch(key) else None
    if c is None or c.poster is None:
        raise ApiError(404, "not_found", "no such poster")
    resp = _send(c.poster, c.id, "image/png")
    resp.headers["Cache-Control"] = f"public, max-age={ONE_YEAR}, immutable"
    resp.headers.pop("Content-Disposition", None)
    return resp


def _send(path: Path, clip_id: str, mimetype: str, etag: str | bool = True) -> Response:
    """Send a file the manifest lists; gone from disk, that is the server's fault and temporary.

    503 (not 404) with no-store: a proxy or CDN in front must not remember the failure once the
    stimulus directory is back, and the participant can report the trial as not playing.
    """
    try:
        return send_file(path, mimetype=mimetype, conditional=True, etag=etag, max_age=ONE_YEAR,
                         last_modified=None)
    except OSError:  # deleted, renamed or unreadable while serving (also between check and open)
        current_app.logger.error("clip %s: file %s is missing or unreadable", clip_id, path)
        raise ApiError(503, "clip_unavailable", f"clip {clip_id} is listed in the manifest but its file "
                       "cannot be read on the server; please retry later") from None
