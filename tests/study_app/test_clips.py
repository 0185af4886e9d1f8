"""Clip serving: by manifest key only, Range (206), ETag / If-None-Match (304), long cache."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pytest

from study_app.manifest import ManifestError, load_manifest
from study_app.state import app_state


def clip_url(client: Any, helpers: Any) -> tuple[str, bytes]:
    pid, h = helpers.new_participant(client)
    t = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()["trial"]
    return t["clips"][0]["url"], b""


def test_full_range_and_conditional(client: Any, helpers: Any, stimuli_dir: Path) -> None:
    url, _ = clip_url(client, helpers)
    r = client.get(url)
    assert r.status_code == 200 and r.mimetype == "video/mp4"
    body = r.data
    digest = hashlib.sha256(body).hexdigest()
    assert url == f"/clips/{digest[:32]}.mp4"  # the key is the content hash: the same bytes
    assert "immutable" in r.headers["Cache-Control"] and "max-age=31536000" in r.headers["Cache-Control"]
    assert r.headers["ETag"].strip('"') == digest
    assert "Content-Disposition" not in r.headers  # would name the file
    part = client.get(url, headers={"Range": "bytes=10-109"})
    assert part.status_code == 206 and part.data == body[10:110]
    assert part.headers["Content-Range"] == f"bytes 10-109/{len(body)}"
    tail = client.get(url, headers={"Range": "bytes=-50"})
    assert tail.status_code == 206 and tail.data == body[-50:]
    bad = client.get(url, headers={"Range": f"bytes={len(body) + 10}-"})
    assert bad.status_code == 416
    cached = client.get(url, headers={"If-None-Match": r.headers["ETag"]})
    assert cached.status_code == 304 and cached.data == b""


def test_unknown_and_hostile_keys(client: Any) -> None:
    for path in ("/clips/" + "0" * 32 + ".mp4", "/clips/beat_neutral.mp4", "/clips/..%2fmanifest.json.mp4",
                 "/clips/%2e%2e%2f%2e%2e%2fetc%2fpasswd.mp4", "/clips/../manifest.json"):
        r = client.get(path)
        assert r.status_code == 404, path
        assert b"clips" not in r.data or r.is_json


def test_manifest_rejects_paths_outside_the_directory(tmp_path: Path, stimuli_dir: Path) -> None:
    import json

    data = json.loads((stimuli_dir / "manifest.json").read_text())
    data["clips"][0]["file"] = "../../etc/passwd"
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ManifestError, match=r"clips\[0\].*outside"):
        load_manifest(tmp_path)


@pytest.mark.parametrize(("mutate", "words"), [
    (lambda d: d["pairs"][0].update(clip_b="nope"), "not in the manifest"),
    (lambda d: d["pairs"][0].update(kind="weird"), "kind"),
    (lambda d: d["pairs"][0].update(direction=5), "direction"),
    (lambda d: d["clips"][1].pop("sha256"), "clips[1]"),
    (lambda d: d.pop("pairs"), "lists"),
    (lambda d: d.update(paradigm="ranking"), "paradigm 'ranking' is not one of dimension_choice"),
    (lambda d: d.update(trial_sets=[{"id": "s", "kind": "test", "paradigm": "dimension_choice",
                                     "clips": []}]), "trial_sets[0]: a trial set shows at least two clips"),
])
def test_manifest_errors_name_the_entry(tmp_path: Path, stimuli_dir: Path, mutate: Any, words: str) -> None:
    import json

    data = json.loads((stimuli_dir / "manifest.json").read_text())
    mutate(data)
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ManifestError) as e:
        load_manifest(tmp_path)
    assert words in str(e.value) and "manifest.json" in str(e.value)


def test_malformed_manifest_json_names_line(tmp_path: Path) -> None:
    (tmp_path / "manifest.json").write_text('{\n "clips": [\n')
    with pytest.raises(ManifestError, match=r"manifest.json:3: invalid JSON"):
        load_manifest(tmp_path)


def test_posters(client: Any, app: Any, stimuli_dir: Path) -> None:
    m = app_state(app).manifest
    with_poster = m.clips["beat_neutral"]
    r = client.get(f"/clips/{with_poster.key}.png")
    assert r.status_code == 200 and r.mimetype == "image/png"
    assert r.data == (stimuli_dir / "clips" / "beat_neutral.png").read_bytes()
    assert "immutable" in r.headers["Cache-Control"]
    assert client.get(f"/clips/{m.clips['beat_neutral_copy'].key}.png").status_code == 404
    d = client.get("/api/v1/study").get_json()
    assert all(c["poster"].endswith(".png") for e in d["examples"].values() for c in e["clips"])


def test_poster_outside_directory_rejected(tmp_path: Path, stimuli_dir: Path) -> None:
    import json

    data = json.loads((stimuli_dir / "manifest.json").read_text())
    data["clips"][0]["poster"] = "/etc/hostname"
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ManifestError, match="poster"):
        load_manifest(tmp_path)
