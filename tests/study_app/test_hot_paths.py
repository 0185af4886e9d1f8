"""The lean hot paths keep their behaviour: shared precomputed JSON is never mutated, one-query
auth still rejects wrong tokens and foreign ids, the cached session serializer follows the key."""

from __future__ import annotations

from typing import Any

from study_app.state import app_state


def test_trial_json_is_stable_over_a_whole_run(app: Any, client: Any, helpers: Any) -> None:
    """Every trial's clips/options equal the manifest's and the config's, and serving one trial does
    not leak into the next (the fragments are shared between responses)."""
    st = app_state(app)
    pid, h = helpers.new_participant(client)
    options = [{"dimension": o.dimension, "direction": o.direction, "label": o.label, "key": o.key}
               for o in st.cfg.options]
    seen = 0
    prefetched: list[str] | None = None
    while True:
        d = client.get(f"/api/v1/participants/{pid}/next", headers=h).get_json()
        if d["done"]:
            break
        t = d["trial"]
        assert t["options"] == options
        urls = [c["url"] for c in t["clips"]]
        if prefetched is not None:
            assert urls == prefetched  # the previous trial announced exactly these
        prefetched = t.get("prefetch")
        for c, role in zip(t["clips"], ("A", "B"), strict=True):
            assert c["role"] == role and set(c) >= {"url", "duration_s", "width", "height"}
            assert "prefetch" not in c
        r = client.post(f"/api/v1/trials/{t['trial_id']}/response", headers=h,
                        json={"dimension": None, "direction": None, "rt_ms": 1000, "watch_coverage": 1.0})
        assert r.status_code == 201
        seen += 1
    assert seen > 0
    from study_app.runs import clip_json

    clip = next(iter(st.manifest.clips.values()))
    fresh = clip_json(st, "A", clip.id)
    fresh["url"] = "tampered"
    assert st.clips_json["A", clip.id]["url"] == f"/clips/{clip.key}.mp4"


def test_one_query_auth_errors(client: Any, helpers: Any) -> None:
    pid, h = helpers.new_participant(client)
    other, h2 = helpers.new_participant(client)
    assert client.get(f"/api/v1/participants/{pid}/next").status_code == 401
    bad = {"Authorization": "Bearer " + "x" * 43}
    assert client.get(f"/api/v1/participants/{pid}/next", headers=bad).status_code == 401
    assert client.get(f"/api/v1/participants/{other}/next", headers=h).status_code == 403
    assert client.get("/api/v1/participants/nobody/next", headers=h).status_code == 404
    t = client.get(f"/api/v1/participants/{other}/next", headers=h2).get_json()["trial"]
    r = client.post(f"/api/v1/trials/{t['trial_id']}/response", headers=h,
                    json={"dimension": None, "direction": None, "rt_ms": 1000})
    assert r.status_code == 404  # another participant's trial


def test_session_serializer_is_cached_and_follows_the_secret_key(app: Any) -> None:
    si = app.session_interface
    s1 = si.get_signing_serializer(app)
    assert si.get_signing_serializer(app) is s1
    signed = s1.dumps({"admin": "x"})
    app.secret_key = "another key"
    s2 = si.get_signing_serializer(app)
    assert s2 is not s1
    assert s2.loads(s2.dumps({"a": 1})) == {"a": 1}
    import itsdangerous
    import pytest

    with pytest.raises(itsdangerous.BadSignature):
        s2.loads(signed)  # a cookie signed with the old key is refused, as with the stock interface
