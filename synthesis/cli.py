"""`gesturelab lexicon | synth | features`: the synthesis commands (loaded lazily by gesturelab.cli).

Every failure (bad lexeme, malformed file, out-of-range value, impossible timing) becomes a
``click.ClickException`` with the message that names file, line and cause: no traceback. Outputs
are built in memory and written by the exporters through a temporary file and one rename, so an
error never leaves a partial file at ``-o``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import click

T = TypeVar("T")


class EmptyAnimationError(click.ClickException):
    """An utterance whose function tags match no lexicon gesture: exit code 2 (bad input)."""

    exit_code = 2


@contextmanager
def _user_errors() -> Iterator[None]:
    """Turn input errors into one-line CLI errors."""
    from .errors import UnmatchedFunctionsError
    from .lexicon import UnknownLexemeError

    try:
        yield
    except UnmatchedFunctionsError as exc:
        raise EmptyAnimationError(str(exc).replace("allow_empty / --allow-empty", "--allow-empty")) from None
    except UnknownLexemeError as exc:
        raise click.ClickException(str(exc)) from None
    except (ValueError, OSError) as exc:  # SynthesisInputError is a ValueError
        raise click.ClickException(str(exc)) from None
    except KeyError as exc:
        raise click.ClickException(str(exc.args[0]) if exc.args else "unknown key") from None


def _call(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    with _user_errors():
        return fn(*args, **kwargs)


def parse_settings(items: tuple[str, ...], preset: str | None = None) -> dict[str, float]:
    """``--preset`` values overlaid by ``--set code=value`` pairs, validated (codes and ranges)."""
    from .expressivity import check_value
    from .presets import preset as find_preset

    out: dict[str, float] = {}
    if preset:
        try:
            out.update(find_preset(preset).values)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint="--preset") from None
    for item in items:
        if "=" not in item:
            raise click.BadParameter(f"{item!r}: expected code=value, e.g. spc=0.5",
                                     param_hint="--set")
        code, value = (s.strip() for s in item.split("=", 1))
        try:
            out[code] = check_value(code, value)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint="--set") from None
    return out


def _is_utterance(target: str) -> bool:
    return target.lstrip().startswith("<") or target.lower().endswith(".xml")


def _synthesise(target: str, agent: str | None, settings: dict[str, float], profile: str | None,
                fps: float, lexicon: str | None, drop: bool, allow_empty: bool = False) -> Any:
    from .api import synthesize_gesture, synthesize_utterance

    if _is_utterance(target):
        return synthesize_utterance(target, agent=agent, expressivity=settings, profile=profile,
                                    fps=fps, lexicon=lexicon,
                                    conflicts="drop" if drop else "error", allow_empty=allow_empty)
    return synthesize_gesture(target, expressivity=settings, profile=profile, agent=agent,
                              fps=fps, lexicon=lexicon)


_COMMON = [
    click.option("--agent", type=click.Path(dir_okay=False), help="Agent profile TOML."),
    click.option("--preset", default=None, metavar="NAME",
                 help="Qualitative preset (abrupt, calm, expansive, hesitant); --set overrides it."),
    click.option("--set", "settings", multiple=True, metavar="CODE=VALUE",
                 help="Expressivity value, repeatable (e.g. --set spc=0.5 --set tmp=-1)."),
    click.option("--profile", default=None,
                 help="Mapping profile name (paper-2005, refined) or TOML path "
                      "[default: the agent's, else paper-2005]."),
    click.option("--fps", type=float, default=25.0, show_default=True, help="Frame rate."),
    click.option("--lexicon", "lexicon_path", type=click.Path(exists=True),
                 help="Lexicon directory or gesture file instead of the shipped one."),
    click.option("--drop-conflicts", is_flag=True,
                 help="Drop a gesture whose stroke cannot be reached instead of failing."),
]


def _common(fn: Callable[..., Any]) -> Callable[..., Any]:
    for opt in reversed(_COMMON):
        fn = opt(fn)
    return fn


@click.command("lexicon")
@click.option("--check", "check", type=click.Path(), default=None,
              help="Validate a lexicon directory or gesture file and report the first problem.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
def lexicon(check: str | None, as_json: bool) -> None:
    """List the gestures of the lexicon (name, category, side, functions) or check a file."""
    from .lexicon import load_lexicon

    lex = _call(load_lexicon, check)
    rows = [(g.name, g.category, g.side, ", ".join(g.functions)) for g in
            (lex[n] for n in lex.names())]
    if as_json:
        click.echo(json.dumps([{"name": r[0], "category": r[1], "side": r[2],
                                "functions": list(lex[r[0]].functions),
                                "fixed": sorted(lex[r[0]].fixed_features())} for r in rows],
                              indent=2))
        return
    if check:
        click.echo(f"{check}: OK, {len(lex)} gesture(s)")
    w = [max(len(r[i]) for r in rows + [("name", "category", "side", "functions")])
         for i in range(3)]
    click.echo(f"{'name':<{w[0]}}  {'category':<{w[1]}}  {'side':<{w[2]}}  functions")
    for r in rows:
        click.echo(f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]}")


@click.command("presets")
@click.option("--json", "as_json", is_flag=True,
              help="Print a JSON list of {name, source, description, expressivity} instead of a table.")
def presets(as_json: bool) -> None:
    """List the qualitative expressivity presets: name, source (paper or gesturelab), values."""
    from .presets import load_presets
    from .vocab import DIMENSIONS

    table = _call(load_presets)
    if as_json:
        click.echo(json.dumps([{"name": p.name, "source": p.source, "description": p.description,
                                "expressivity": {c: p.values[c] for c in DIMENSIONS}}
                               for p in table.values()], indent=2))
        return
    w = max(len(n) for n in table) if table else 4
    click.echo(f"{'name':<{w}}  {'source':<10}  " + "  ".join(f"{c:>5}" for c in DIMENSIONS) + "  description")
    for p in table.values():
        click.echo(f"{p.name:<{w}}  {p.source:<10}  " + "  ".join(f"{p.values[c]:>5.2f}" for c in DIMENSIONS)
                   + f"  {p.description}")


@click.command("synth")
@click.argument("target")
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True,
              help="Output file; its suffix (.bvh .glb .bap .json) picks the format.")
@click.option("--format", "fmt", type=click.Choice(["bvh", "gltf", "bap", "json"]), default=None,
              help="Output format [default: from the -o suffix].")
@click.option("--allow-empty", is_flag=True,
              help="Write the animation (rest pose) with a warning when no function tag of the utterance "
                   "matches a lexicon gesture, instead of failing with exit code 2.")
@_common
def synth(target: str, output: str, fmt: str | None, allow_empty: bool, agent: str | None, preset: str | None,
          settings: tuple[str, ...], profile: str | None, fps: float,
          lexicon_path: str | None, drop_conflicts: bool) -> None:
    """Synthesise TARGET (a lexeme name or an utterance .xml) to BVH, glTF, BAP or JSON."""
    from .export import FORMATS, write_animation

    values = parse_settings(settings, preset)
    if fmt is None:
        by_suffix = {v: k for k, v in FORMATS.items()} | {".gltf": "gltf"}
        fmt = by_suffix.get(Path(output).suffix.lower())
        if fmt is None:
            raise click.BadParameter(
                f"cannot tell the format from {output!r}; use a suffix among "
                f"{', '.join(FORMATS.values())} or --format", param_hint="-o")
    anim = _call(_synthesise, target, agent, values, profile, fps, lexicon_path,
                 drop_conflicts, allow_empty)
    unmatched = list(anim.meta.get("unmatched_tags") or [])
    if unmatched:
        what = "no gesture in the animation" if not anim.gestures else "the other tags were gestured"
        click.echo(f"warning: {target}: function tag(s) matching no lexicon gesture: {', '.join(unmatched)} "
                   f"({what})", err=True)
    path = _call(write_animation, anim, output, fmt)
    g = len(anim.gestures)
    click.echo(f"wrote {path} ({fmt}, {anim.n_frames} frames, {anim.duration:.2f} s, "
               f"{g} gesture{'s' if g != 1 else ''}, profile {anim.meta.get('profile')})")


@click.command("features")
@click.argument("target")
@click.option("--json", "as_json", is_flag=True, help="Print the features as JSON.")
@_common
def features(target: str, as_json: bool, agent: str | None, preset: str | None,
             settings: tuple[str, ...],
             profile: str | None, fps: float, lexicon_path: str | None,
             drop_conflicts: bool) -> None:
    """Objective motion features of TARGET: an animation .json/.bvh, a lexeme or an utterance."""
    from .features import compute_features

    values = parse_settings(settings, preset)
    suffix = Path(target).suffix.lower()
    if suffix in (".json", ".bvh"):
        from .export import read_animation

        anim = _call(read_animation, target)
    else:
        anim = _call(_synthesise, target, agent, values, profile, fps, lexicon_path,
                     drop_conflicts)
    feats = _call(compute_features, anim)
    if as_json:
        click.echo(json.dumps(feats, indent=2, sort_keys=True))
        return
    w = max(len(k) for k in feats)
    for k in sorted(feats):
        click.echo(f"{k:<{w}}  {feats[k]:.6g}")
