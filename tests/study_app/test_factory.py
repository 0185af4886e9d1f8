"""The app factory: config sources (argument, file, environment), schema creation and versions, CLI errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from sqlalchemy import create_engine, inspect, text

from study_app import ConfigError, ManifestError, create_app
from study_app.cli import admin as admin_cmd
from study_app.cli import serve as serve_cmd
from study_app.db import Database
from study_app.models import SCHEMA_VERSION
from study_app.state import app_state


def test_schema_created_with_version_and_reopened(db_url: str, stimuli_dir: Path, helpers: Any) -> None:
    app = create_app(helpers.study_config(), stimuli_dir=stimuli_dir, db_url=db_url)
    eng = create_engine(db_url)
    names = set(inspect(eng).get_table_names())
    assert {"schema_version", "studies", "participants", "trials", "responses", "admins"} <= names
    with eng.connect() as c:
        assert c.execute(text("select max(version) from schema_version")).scalar() == SCHEMA_VERSION
    app_state(app).db.dispose()
    # opening again neither fails nor adds a version row; data survive
    app2 = create_app(helpers.study_config(), stimuli_dir=stimuli_dir, db_url=db_url)
    helpers.new_participant(app2.test_client())
    app_state(app2).db.dispose()
    app3 = create_app(helpers.study_config(), stimuli_dir=stimuli_dir, db_url=db_url)
    with eng.connect() as c:
        # one row per version the migrations applied (1, 2, 3), none added by reopening
        assert c.execute(text("select count(*) from schema_version")).scalar() == SCHEMA_VERSION
        assert c.execute(text("select count(*) from participants")).scalar() == 1
    app_state(app3).db.dispose()
    # a database from newer software is refused, not silently used
    with eng.begin() as c:
        c.execute(text("insert into schema_version (version, applied_at) values (:v, CURRENT_TIMESTAMP)"),
                  {"v": SCHEMA_VERSION + 1})
    eng.dispose()
    with pytest.raises(RuntimeError, match="newer than this software"):
        Database(db_url)


def test_sqlite_pragmas(tmp_path: Path) -> None:
    db = Database(f"sqlite:///{tmp_path / 'p.db'}")
    with db.engine.connect() as c:
        assert c.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert c.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert c.exec_driver_sql("PRAGMA busy_timeout").scalar() == 30000
    db.dispose()


def test_config_file_and_environment(tmp_path: Path, stimuli_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'[study]\nname = "envstudy"\ntitle = "From a file"\nstimuli = "{stimuli_dir}"\n')
    monkeypatch.setenv("GESTURELAB_CONFIG", str(cfg))
    monkeypatch.setenv("GESTURELAB_DB", f"sqlite:///{tmp_path / 'env.db'}")
    monkeypatch.setenv("GESTURELAB_ALLOW_BOTS", "1")
    app = create_app()
    st = app_state(app)
    assert st.cfg.title == "From a file" and st.cfg.allow_bots is True
    assert (tmp_path / "env.db").exists()
    st.db.dispose()
    monkeypatch.delenv("GESTURELAB_CONFIG")
    monkeypatch.setenv("GESTURELAB_STIMULI", str(stimuli_dir))
    app = create_app({"study": {"title": "Mapping"}})
    assert app_state(app).cfg.title == "Mapping"
    app_state(app).db.dispose()


def test_factory_errors(tmp_path: Path, stimuli_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("GESTURELAB_STIMULI", raising=False)
    monkeypatch.delenv("GESTURELAB_CONFIG", raising=False)
    with pytest.raises(ConfigError, match="no stimulus directory"):
        create_app({}, db_url=f"sqlite:///{tmp_path / 'x.db'}")
    with pytest.raises(ManifestError, match="cannot read"):
        create_app({}, stimuli_dir=tmp_path, db_url=f"sqlite:///{tmp_path / 'x.db'}")
    with pytest.raises(ConfigError, match="unknown key"):
        create_app({"study": {"titel": "x"}}, stimuli_dir=stimuli_dir)


def test_two_apps_in_one_process_are_independent(tmp_path: Path, stimuli_dir: Path, helpers: Any) -> None:
    a = create_app(helpers.study_config(name="one"), stimuli_dir=stimuli_dir, db_url=f"sqlite:///{tmp_path / 'a.db'}")
    b = create_app(helpers.study_config(name="two"), stimuli_dir=stimuli_dir, db_url=f"sqlite:///{tmp_path / 'b.db'}")
    pid, h = helpers.new_participant(a.test_client())
    assert b.test_client().get(f"/api/v1/participants/{pid}/next", headers=h).status_code == 401
    for x in (a, b):
        app_state(x).db.dispose()


def test_serve_cli_errors_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nreplay_limit = -3\n")
    r = CliRunner().invoke(serve_cmd, ["--config", str(bad), "--stimuli", str(tmp_path), "--db",
                                       f"sqlite:///{tmp_path / 'x.db'}"])
    assert r.exit_code == 2 and f"{bad}:2" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(serve_cmd, ["--stimuli", str(tmp_path / "nowhere"), "--db", f"sqlite:///{tmp_path / 'x.db'}"])
    assert r.exit_code == 2 and "manifest.json" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(serve_cmd, ["--help"])
    assert r.exit_code == 0 and "--threads" in r.output and "--dev" in r.output


def test_set_password_prompt(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'pw.db'}"
    r = CliRunner().invoke(admin_cmd, ["set-password", "--db", url], input="a long password\na long password\n")
    assert r.exit_code == 0 and "password set for 'admin'" in r.output
    r = CliRunner().invoke(admin_cmd, ["set-password", "--db", url], input="a long password\ndifferent one\n"
                           "x\nx\n")
    assert r.exit_code != 0 or "match" in r.output.lower()


def test_db_module_imports_and_serialises_writers_without_fcntl(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Where fcntl is missing (Windows; waitress) study_app.db still imports, and writers of one
    process still queue on the in-process lock (no flock file is created)."""
    import importlib
    import sys
    import threading
    import time

    import study_app

    monkeypatch.setitem(sys.modules, "fcntl", None)  # "import fcntl" now raises ImportError
    monkeypatch.delitem(sys.modules, "study_app.db")
    monkeypatch.setattr(study_app, "db", study_app.db, raising=False)  # restored after the test
    fresh = importlib.import_module("study_app.db")
    assert fresh._fcntl() is None
    db = fresh.Database(f"sqlite:///{tmp_path / 'w.db'}")
    try:
        inside, most = 0, 0
        guard = threading.Lock()

        def writer() -> None:
            nonlocal inside, most
            for _ in range(5):
                with db._lock:  # the writers' lock itself (SQLite's BEGIN IMMEDIATE would also queue)
                    with guard:
                        inside += 1
                        most = max(most, inside)
                    time.sleep(0.002)
                    with guard:
                        inside -= 1

        threads = [threading.Thread(target=writer) for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert most == 1  # never two writers inside at once
        assert isinstance(db._lock, fresh._WriteLock)
        with db.writing() as s:  # a full write session works
            s.execute(text("CREATE TABLE t (x INTEGER)"))
            s.execute(text("INSERT INTO t VALUES (1)"))
        with db.reading() as s:
            assert s.execute(text("SELECT x FROM t")).scalar() == 1
        assert not (tmp_path / "w.db.writelock").exists()
    finally:
        db.dispose()
