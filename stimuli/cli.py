"""`gesturelab stimuli build|check|preview`: the researcher's commands for stimulus sets.

Errors in inputs (design file, manifest, pair id) print one line and exit 2; failing quality
checks print every reason and exit 1.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from common.vocabulary import PERCEPTIBILITY_FIGURES


@click.group("stimuli")
def stimuli() -> None:
    """Build, check and preview stimulus sets (pairs of rendered clips)."""


@stimuli.command("build")
@click.argument("design", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(file_okay=False,
              path_type=Path), help="Output folder (clips/ and manifest.json).")
@click.option("-j", "--workers", type=click.IntRange(1, 256), default=None,
              help="Worker processes (default: the machine's cores).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run render jobs on a Dask distributed scheduler, e.g. tcp://host:8786.")
@click.option("--cache", "cache_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Clip cache folder (default $GESTURELAB_CACHE or OUT/.cache).")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def build(design: Path, out_dir: Path, workers: int | None, scheduler: str | None,
          cache_dir: Path | None, no_progress: bool) -> None:
    """Build the stimulus set of DESIGN into OUT (cached; resumes after an interruption)."""
    from .build import build_stimuli
    from .design import DesignError

    try:
        report = build_stimuli(design, out_dir, workers=workers, scheduler=scheduler,
                               progress=not no_progress, cache_dir=cache_dir)
    except (DesignError, RuntimeError, ValueError, OSError) as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        click.echo("interrupted: finished clips are cached; run the same command to resume",
                   err=True)
        sys.exit(130)
    click.echo(str(report))
    if report.reconciled:
        click.echo(f"  {len(report.reconciled)} pairs not listed: they repeat another pair's clips "
                   f"reversed (one pair is kept and shown in both orders), e.g. "
                   f"{report.reconciled[0][1]} = {report.reconciled[0][0]}")
    for w in report.warnings + (report.check.warnings() if report.check is not None else []):
        click.echo(f"warning: {w}", err=True)
    if not report.passed and report.check is not None:
        for line in report.check.lines():
            click.echo(f"  FAIL {line}", err=True)
        sys.exit(1)


@stimuli.command("check")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--mark/--no-mark", default=True, show_default=True,
              help="Write the results into manifest.json.")
def check(out_dir: Path, mark: bool) -> None:
    """Verify hashes, formats, pair equality and the manipulation checks of a stimulus set."""
    from .check import check_stimuli, mark_manifest
    from .manifest import ManifestError

    try:
        report = check_stimuli(out_dir)
        if mark:
            mark_manifest(out_dir, report)
    except (ManifestError, ValueError, OSError) as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(2)
    n = len(report.pair_results)
    for w in report.warnings():
        click.echo(f"warning: {w}", err=True)
    if report.passed:
        click.echo(f"{out_dir}: all checks passed ({n} pairs"
                   + (f"; {len(report.dropped_examples)} examples not shown" if report.dropped_examples else "")
                   + ")")
        return
    for line in report.lines():
        click.echo(f"FAIL {line}", err=True)
    click.echo(f"{out_dir}: {len(report.clip_problems)} clip problems, "
               f"{len(report.failed_pairs)} of {n} pairs failed", err=True)
    sys.exit(1)


PAIR_TABLE_COLUMNS = ("pair_id", "base", "kind", "dimension", "direction", "magnitude",
                      "check_passed", *PERCEPTIBILITY_FIGURES, "perceptible")
"""`gesturelab stimuli pairs`: one row per pair, for relating recognition to perceptibility
(`gesturelab analyze EXPORT --pairs PAIRS.csv`)."""


def pair_rows(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The manifest's pairs as flat rows (PAIR_TABLE_COLUMNS); figures empty where not measured."""
    rows = []
    for p in manifest["pairs"]:
        q = p.get("perceptibility") or {}
        check = p.get("check") or {}
        rows.append({"pair_id": p["id"], "base": p.get("base", ""), "kind": p.get("kind", ""),
                     "dimension": p.get("dimension") or "", "direction": p.get("direction"),
                     "magnitude": p.get("magnitude"), "check_passed": check.get("passed"),
                     **{f: q.get(f) for f in PERCEPTIBILITY_FIGURES}, "perceptible": q.get("passed")})
    return rows


@stimuli.command("pairs")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("-o", "--out", "dest", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the table here (default: standard output).")
@click.option("--json", "as_json", is_flag=True, help="JSON instead of CSV.")
def pairs(out_dir: Path, dest: Path | None, as_json: bool) -> None:
    """The pairs of a stimulus set with their check result and perceptibility figures."""
    import csv
    import io
    import json

    from .manifest import ManifestError, read_manifest

    try:
        rows = pair_rows(read_manifest(out_dir))
    except (ManifestError, ValueError, OSError, KeyError) as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(2)
    if as_json:
        text = json.dumps(rows, indent=1)
    else:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=PAIR_TABLE_COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
        text = buf.getvalue()
    if dest is None:
        click.echo(text, nl=False)
    else:
        dest.write_text(text, encoding="utf-8")
        click.echo(f"{len(rows)} pairs -> {dest}")


@stimuli.command("preview")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@click.argument("pair_id")
@click.option("-o", "--out", "dest", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Folder for the previews (default OUT_DIR/previews).")
@click.option("--frames", type=click.IntRange(2, 20), default=6, show_default=True)
def preview(out_dir: Path, pair_id: str, dest: Path | None, frames: int) -> None:
    """Write a contact sheet PNG and a side-by-side MP4 of PAIR_ID."""
    from .manifest import ManifestError
    from .preview import PreviewError, contact_sheet, side_by_side

    try:
        sheet = contact_sheet(out_dir, pair_id, dest / f"{pair_id}.png" if dest else None, frames)
        video = side_by_side(out_dir, pair_id, dest / f"{pair_id}.mp4" if dest else None)
    except (ManifestError, PreviewError, OSError) as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(2)
    click.echo(f"{sheet}\n{video}")
