"""gesturelab JSON: exact round trip, a documented schema, clear errors on bad files."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from synthesis import Animation, RealisedGesture, rest_animation
from synthesis.api import synthesize_gesture
from synthesis.export import jsonio, read_animation, read_json, write_json
from synthesis.skeleton import default_skeleton


@pytest.fixture(scope="module")
def anim() -> Animation:
    return synthesize_gesture("round_object", {"spc": 0.5, "pwr": 0.7})


def test_exact_round_trip(anim: Animation, tmp_path: Path) -> None:
    back = read_json(write_json(anim, tmp_path / "a.json"))
    assert back.skeleton is default_skeleton()
    assert back.fps == anim.fps and back.n_frames == anim.n_frames
    assert np.abs(back.global_positions - anim.global_positions).max() < 1e-9
    assert np.abs(back.rotations - anim.rotations).max() < 1e-12
    assert np.array_equal(back.root_positions, anim.root_positions)
    assert [g.as_dict() for g in back.gestures] == [g.as_dict() for g in anim.gestures]
    assert back.meta["profile"] == anim.meta["profile"]
    assert np.allclose(back.hand_closure("right"), anim.hand_closure("right"), atol=1e-12)
    assert read_animation(tmp_path / "a.json").n_frames == anim.n_frames


def test_schema_fields(anim: Animation, tmp_path: Path) -> None:
    doc = json.loads(write_json(anim, tmp_path / "a.json").read_text())
    assert doc["format"] == "gesturelab-animation" and doc["version"] == 1
    assert doc["fps"] == 25.0 and doc["n_frames"] == anim.n_frames
    assert [j["name"] for j in doc["joints"]] == list(anim.skeleton.names)
    assert doc["joints"][0]["parent"] is None
    assert np.array(doc["rotations"]).shape == (anim.n_frames, len(anim.skeleton), 4)
    assert np.array(doc["root_positions"]).shape == (anim.n_frames, 3)
    q = np.array(doc["rotations"])
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0)


def test_custom_skeleton_and_gestures_survive(tmp_path: Path) -> None:
    from synthesis.skeleton import Joint, Skeleton

    skel = Skeleton((Joint("pelvis", None, (0.0, 0.0, 0.0)), Joint("arm", "pelvis", (0.1, 0.2, 0.3))))
    rot = np.broadcast_to(np.eye(3), (3, 2, 3, 3)).copy()
    g = RealisedGesture("beat_down", "beat", "right", 2, {"start": 0.0, "end": 0.1},
                        (0.04, 0.08), "t1", {"spc": 0.5})
    a = Animation(rot, np.zeros((3, 3)), skeleton=skel, gestures=(g,), meta={"x": Path("/a")})
    back = read_json(write_json(a, tmp_path / "c.json"))
    assert back.skeleton == skel and back.gestures == (g,) and back.meta["x"] == "/a"


def _doc(tmp_path: Path) -> dict:
    return json.loads(write_json(rest_animation(0.2), tmp_path / "ok.json").read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(version=2), "unsupported version 2"),
        (lambda d: d.update(format="other"), "not a gesturelab animation"),
        (lambda d: d.pop("rotations"), "missing key 'rotations'"),
        (lambda d: d.update(fps=-25), "fps must be a positive number"),
        (lambda d: d["rotations"].pop(), "rotations has shape"),
        (lambda d: d["rotations"][0][0].__setitem__(3, 5.0), "not a unit quaternion"),
        (lambda d: d["joints"][1].update(parent="nowhere"), "not an earlier joint"),
        (lambda d: d["root_positions"][1].__setitem__(0, "x"), "not numeric"),
        (lambda d: d.update(gestures=[{"lexeme": "x"}]), "gestures\\[0\\]"),
    ],
)
def test_invalid_documents(tmp_path: Path, edit, message: str) -> None:
    doc = _doc(tmp_path)
    edit(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message) as exc:
        read_json(bad)
    assert str(exc.value).startswith(str(bad))


def test_malformed_json_names_line(tmp_path: Path) -> None:
    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "gesturelab-animation",\n "version": 1,\n "fps": }')
    with pytest.raises(ValueError, match=r"broken\.json:3:\d+: malformed JSON"):
        read_json(bad)


def test_write_is_atomic_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "keep.json"
    path.write_text("old")
    monkeypatch.setattr(jsonio, "quat_from_matrix", lambda m: (_ for _ in ()).throw(OSError("x")))
    with pytest.raises(OSError):
        write_json(rest_animation(0.2), path)
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["keep.json"]


def test_written_files_get_the_usual_permissions(tmp_path: Path) -> None:
    import stat

    mask = os.umask(0o022)
    os.umask(mask)
    p = write_json(rest_animation(0.1), tmp_path / "sub" / "p.json")  # parent folders created
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask  # not mkstemp's 0600
