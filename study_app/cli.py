"""Click commands `serve`, `export` and `admin` (looked up lazily by gesturelab/cli.py)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from .config import ConfigError
from .manifest import ManifestError

if TYPE_CHECKING:
    from flask import Flask

    from .config import StudyConfig
    from .manifest import Manifest


def _fail(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)
    sys.exit(2)


@click.command()
@click.option("--stimuli", "stimuli", type=click.Path(file_okay=False), help="Stimulus directory (with manifest.json).")
@click.option("--config", "config", type=click.Path(dir_okay=False), help="Study config TOML.")
@click.option("--db", "db", default=None, help="Database URL (default: sqlite:///gesturelab.db here).")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=5000, show_default=True, type=click.IntRange(1, 65535))
@click.option("--server", type=click.Choice(["gunicorn", "waitress"]), default=None,
              help="WSGI server [default: gunicorn on POSIX, else waitress].")
@click.option("--workers", default=None, type=click.IntRange(1, 64),
              help="Server processes sharing the port (one Python process uses one core) "
                   "[default: gunicorn 4 per core, at most 8; waitress 1].")
@click.option("--threads", default=4, show_default=True, type=click.IntRange(1, 256),
              help="Threads per server process.")
@click.option("--dev", is_flag=True, help="Use Flask's development server (reloader off, one process).")
def serve(stimuli: str | None, config: str | None, db: str | None, host: str, port: int, server: str | None,
          workers: int | None, threads: int, dev: bool) -> None:
    """Serve a study to participants (a production WSGI server, several processes and threads)."""
    from . import create_app
    from .serve import default_server, default_workers, run

    try:
        app = create_app(config, stimuli_dir=stimuli, db_url=db)
    except (ConfigError, ManifestError) as e:
        _fail(str(e))
        return
    except Exception as e:  # database URL problems and the like: one line, no traceback
        _fail(f"cannot start: {type(e).__name__}: {str(e).splitlines()[0]}")
        return
    if not _audit_passes(app):
        sys.exit(2)
    click.echo(f"participants: http://{host}:{port}/")
    click.echo("  (Prolific study URL: ...?PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}"
               "&SESSION_ID={{%SESSION_ID%}})")
    click.echo(f"researchers:  http://{host}:{port}/admin/   (set a password: gesturelab admin set-password)")
    if dev:
        app.run(host=host, port=port, threaded=True, use_reloader=False)
        return
    server = server or default_server()
    workers = workers or (default_workers() if server == "gunicorn" else 1)
    if server == "waitress" and workers > 1:
        _fail("waitress serves from one process; for several processes use --server gunicorn")
        return
    click.echo(f"serving with {server}: {workers} process(es) x {threads} thread(s)")
    run(app, host=host, port=port, threads=threads, workers=workers, server=server)


def _audit_passes(app: Flask, n_participants: int | None = None, margin: float | None = None,
                  verbose: bool = False) -> bool:
    """Run the design audit on the app's config and manifest; print the verdict (the table when
    it fails or when asked). False = a strategy beats chance: do not launch."""
    from .blocks import device_notes
    from .state import app_state

    st = app_state(app)
    for note in device_notes(st.cfg, st.blocks):
        click.echo(note)
    ok = True
    for block in st.blocks:
        if block.is_sets:
            ok = set_audit_passes(block, n_participants, margin, verbose) and ok
        else:
            ok = audit_passes(st.cfg, block.manifest, n_participants, margin, verbose) and ok
    return ok


def set_audit_passes(block: Any, n_participants: int | None = None, margin: float | None = None,
                     verbose: bool = False) -> bool:
    """The position audit of a set-based block (audit.audit_sets); prints its verdict."""
    from analysis.strategies import DEFAULT_MARGIN

    from .audit import audit_sets

    result = audit_sets(block, n_participants or 48, DEFAULT_MARGIN if margin is None else margin)
    text = result.summary()
    click.echo(text if (verbose or not result.passed) else text.splitlines()[0], err=not result.passed)
    if not result.passed:
        click.echo("error: a screen position shows one role or condition more often than chance; "
                   "a participant picking that position would score without looking", err=True)
    return result.passed


def audit_passes(cfg: StudyConfig, manifest: Manifest, n_participants: int | None = None,
                 margin: float | None = None, verbose: bool = False) -> bool:
    """`_audit_passes` on a config and manifest (no database needed)."""
    from analysis.strategies import DEFAULT_MARGIN

    from .audit import audit_design

    result = audit_design(cfg, manifest, n_participants,
                          DEFAULT_MARGIN if margin is None else margin)
    text = result.summary()
    if result.passed and not verbose:
        click.echo(text.splitlines()[0])
        for line in text.splitlines():
            if line.startswith("note: "):
                click.echo(line)
    else:
        click.echo(text, err=not result.passed)
    if not result.passed:
        click.echo("error: the design lets a response strategy beat chance (docs/study-app.md, "
                   "\"Design audit\"); fix the design or the study config before launching", err=True)
    return result.passed


@click.command()
@click.option("--stimuli", "stimuli", type=click.Path(file_okay=False), help="Stimulus directory (with manifest.json).")
@click.option("--config", "config", type=click.Path(dir_okay=False), help="Study config TOML.")
@click.option("--participants", "n", type=click.IntRange(4, 100_000), default=None,
              help="Trial lists to simulate [default: every pair through every counterbalancing group "
                   "twice, at least 48].")
@click.option("--margin", type=click.FloatRange(0, 0.5, max_open=True), default=None,
              help="Allowed excess over chance, pooled and per list (plus one trial per list) [default: 0.05].")
def audit(stimuli: str | None, config: str | None, n: int | None, margin: float | None) -> None:
    """Simulate strategy participants on the real assignment; exit 1 if one beats chance.

    The strategies: always "B is more"/"less", the left/right clip, the longer clip, the clip
    seen more/less often, always the same key, always "no difference". Prints their scores and
    each list's balance (directions as shown, A/B swaps, sides, dimensions, repeated clips)."""
    from .assign import check_design
    from .blocks import device_notes, resolve_blocks
    from .config import config_from
    from .manifest import load_manifest

    try:
        cfg = config_from(config)
        stim = stimuli or cfg.stimuli
        if stim is None and not (cfg.blocks and all(b.stimuli is not None for b in cfg.blocks)):
            raise ConfigError("no stimulus directory: pass --stimuli or set study.stimuli in --config")
        blocks = resolve_blocks(cfg, None if stim is None else load_manifest(stim), load_manifest)
        for block in blocks:
            if not block.is_sets:
                check_design(cfg, block.manifest)
    except (ConfigError, ManifestError, ValueError) as e:
        _fail(str(e))
        return
    for note in device_notes(cfg, blocks):
        click.echo(note)
    ok = True
    for block in blocks:
        ok = (set_audit_passes(block, n, margin, verbose=True) if block.is_sets
              else audit_passes(cfg, block.manifest, n, margin, verbose=True)) and ok
    sys.exit(0 if ok else 1)


@click.command()
@click.option("--db", "db", required=True, help="Database URL or SQLite file.")
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Output file, or - for standard output (the summary line then goes to standard error).")
@click.option("--format", "fmt", type=click.Choice(["csv", "json"]), default=None,
              help="Default: from the output file's extension, else csv.")
@click.option("--table", "table", type=click.Choice(["responses", "participants", "intent_ranking",
                                                     "pairwise_preference", "rating", "battles"]),
              default="responses", show_default=True,
              help="responses: one row per answered study-1 trial; participants: one row per participant; "
                   "intent_ranking, pairwise_preference, rating: the set-based paradigms' tables (docs/exports.md); "
                   "battles: one row per preference vote.")
@click.option("--participants", "participants", is_flag=True, help="Same as --table participants.")
def export(db: str, output: str, fmt: str | None, table: str, participants: bool) -> None:
    """Export a study database as CSV or JSON: the responses (one row per answered trial), the
    participants, or a set-based paradigm's table."""
    from .export import ExportError, export_text, write_export

    table = "participants" if participants else table
    fmt = fmt or ("json" if Path(output).suffix.lower() == ".json" else "csv")
    try:
        if output == "-":
            text, n = export_text(db, fmt, table)
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            n = write_export(db, output, fmt, table)
    except ExportError as e:
        _fail(str(e))
        return
    except OSError as e:
        _fail(f"{output}: cannot write: {e.strerror or e}")
        return
    what = "participant rows" if table == "participants" else "rows"
    click.echo(f"wrote {n} {what} to {'standard output' if output == '-' else output}", err=output == "-")


@click.group()
def admin() -> None:
    """Researcher accounts."""


@admin.command("set-password")
@click.option("--db", "db", default=None, help="Database URL (default: $GESTURELAB_DB or sqlite:///gesturelab.db).")
@click.option("--user", "user", default="admin", show_default=True)
@click.option("--password-stdin", is_flag=True, help="Read the password from standard input (scripts).")
def set_password_cmd(db: str | None, user: str, password_stdin: bool) -> None:
    """Create a researcher account or change its password (stored hashed)."""
    import os

    from .admin import set_password
    from .db import DEFAULT_DB_URL, Database

    if password_stdin:
        password = sys.stdin.readline().rstrip("\r\n")
    else:
        password = click.prompt("Password", hide_input=True, confirmation_prompt=True)
    try:
        database = Database(db or os.environ.get("GESTURELAB_DB") or DEFAULT_DB_URL)
        set_password(database, user, password)
    except ValueError as e:
        _fail(str(e))
        return
    except Exception as e:
        _fail(f"cannot open the database: {type(e).__name__}: {str(e).splitlines()[0]}")
        return
    database.dispose()
    click.echo(f"password set for {user!r}")
