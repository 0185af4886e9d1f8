"""Clip serving by opaque key (looked up in the manifest), with Range, ETag and long caching.

The key is matched against the manifest's table, never joined into a path: the file that is sent
was fixed and checked when the manifest was loaded. Clip content never changes under a key (the key
is a prefix of the content hash), so caches may keep it for a year ("immutable").
"""

from __future__ import annotations

import re

from flask import Blueprint, current_app, send_file

from .security import ApiError

bp = Blueprint("clips", __name__)
KEY = re.compile(r"[0-9a-f]{32}")
ONE_YEAR = 365 * 24 * 3600


@bp.get("/clips/<key>.mp4")
def clip(key: str):  # type: ignore[no-untyped-def]
    state = current_app.extensions["gesturelab"]
    c = state.manifest.by_key(key) if KEY.fullmatch(key) else None
    if c is None:
        raise ApiError(404, "not_found", "no such clip")
    if not c.path.is_file():
        raise ApiError(404, "clip_missing", f"clip {c.id} is listed in the manifest but its file is missing")
    resp = send_file(c.path, mimetype="video/mp4", conditional=True, etag=c.sha256, max_age=ONE_YEAR,
                     last_modified=None)
    resp.headers["Cache-Control"] = f"public, max-age={ONE_YEAR}, immutable"
    resp.headers["Accept-Ranges"] = "bytes"
    resp.headers.pop("Content-Disposition", None)  # it would name the file, i.e. the condition
    return resp


@bp.get("/clips/<key>.png")
def poster(key: str):  # type: ignore[no-untyped-def]
    """The clip's poster frame (manifest field `poster`), shown before the video plays."""
    state = current_app.extensions["gesturelab"]
    c = state.manifest.by_key(key) if KEY.fullmatch(key) else None
    if c is None or c.poster is None or not c.poster.is_file():
        raise ApiError(404, "not_found", "no such poster")
    resp = send_file(c.poster, mimetype="image/png", conditional=True, max_age=ONE_YEAR, last_modified=None)
    resp.headers["Cache-Control"] = f"public, max-age={ONE_YEAR}, immutable"
    resp.headers.pop("Content-Disposition", None)
    return resp
