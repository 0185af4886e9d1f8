"""`gesturelab`: one command, subcommands loaded lazily from the package that owns them.

Lazy loading keeps `gesturelab synth` from importing Flask or the renderer, and keeps each package's
command next to the code it drives. This module is the only place that composes packages.
"""

from __future__ import annotations

import importlib

import click

from . import __version__

# name -> ("module", "attribute", "one-line help")
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "lexicon": ("synthesis.cli", "lexicon", "List or check the gesture lexicon."),
    "synth": ("synthesis.cli", "synth", "Synthesise a gesture or an utterance to BVH/glTF/BAP/JSON."),
    "features": ("synthesis.cli", "features", "Objective motion features of an animation file."),
    "presets": ("synthesis.cli", "presets", "List the qualitative expressivity presets (--json for machines)."),
    "stimuli": ("stimuli.cli", "stimuli", "Build, check and preview stimulus sets."),
    "serve": ("study_app.cli", "serve", "Serve a study to participants (production WSGI server)."),
    "export": ("study_app.cli", "export", "Export the responses of a study database as CSV/JSON."),
    "admin": ("study_app.cli", "admin", "Researcher accounts (set-password)."),
    "audit": ("study_app.cli", "audit", "Strategy participants on a study's real assignment (confound check)."),
    "analyze": ("gesturelab.compose", "analyze", "Recognition rates, statistics and a report."),
    "demo": ("gesturelab.demo", "demo", "Build the smoke stimuli, serve the demo study, simulate."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported only when used."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(SUBCOMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in SUBCOMMANDS:
            return None
        module, attr, _ = SUBCOMMANDS[cmd_name]
        cmd = getattr(importlib.import_module(module), attr)
        if not isinstance(cmd, click.Command):
            raise TypeError(f"{module}.{attr} is not a click command")
        if cmd_name == "stimuli" and isinstance(cmd, click.Group) and "audit" not in cmd.commands:
            # `gesturelab stimuli audit` is the study app's audit: stimuli cannot import study_app,
            # so the two are joined here, where packages are composed
            from study_app.cli import audit

            cmd.add_command(audit, "audit")
        return cmd

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # Help text from the table, so `gesturelab --help` imports nothing heavy.
        rows = [(name, SUBCOMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gesturelab")
def main() -> None:
    """gesturelab: expressive gesture synthesis and perceptual studies of it."""


if __name__ == "__main__":  # pragma: no cover
    main()
