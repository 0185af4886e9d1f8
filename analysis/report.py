"""The whole analysis in one call, and its report folder.

``analyze(source)`` loads and validates the export, applies the study's exclusions, computes every
table, model and diagnostic, and (with ``out_dir``) writes ``recognition.csv`` (exactly the
docs/contracts.md columns), the other CSV tables, ``summary.json``, figures as PNG and SVG, and
``report.html`` (self-contained: figures embedded as base64 SVG, no external asset) plus
``report.md`` (figures linked from ``figures/``).
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import math
import platform
import time
import tomllib
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from string import Template
from typing import Any

import numpy as np
import pandas as pd

from .bootstrap import cluster_bootstrap
from .confusion import ConfusionResult, confusion_analysis
from .diagnostics import Diagnostics, run_diagnostics
from .exclude import ExclusionResult, ExclusionRules, apply_exclusions
from .figures import FigureFile, write_figures
from .load import load_responses
from .models import ModelResult, fit_models
from .perceptibility import PerceptibilityResult, recognition_vs_perceptibility
from .recognition import (
    BREAKDOWNS,
    BY_COLUMNS,
    CONTRACT_COLUMNS,
    check_chance,
    recognition_breakdowns,
    recognition_table,
)
from .strategies import StrategyAudit, audit_strategies

TEMPLATES = Path(__file__).with_name("templates")
MIXED_AUTO_MAX_TRIALS = 10000
"""``mixed=None`` fits the mixed model only up to this many test trials (its Laplace fit takes
~7 s at 30 000 trials here, more than the rest of the report); the GEE is always fitted."""


class AnalysisError(ValueError):
    """The data cannot give a report (e.g. no test trial left after exclusions)."""


class NoParticipantLeftError(AnalysisError):
    """Every participant was excluded. With an ``out_dir``, ``analyze`` has still written a report
    saying so and why (``paths``), because "nobody passed the rules" is a result a study must see."""

    def __init__(self, message: str, paths: dict[str, Path] | None = None) -> None:
        super().__init__(message)
        self.paths = paths or {}


def write_nobody_left(out_dir: str | Path, source: str, raw: pd.DataFrame, excl: ExclusionResult,
                      config: dict[str, object] | None, versions: dict[str, str]) -> dict[str, Path]:
    """report.html/.md, summary.json, exclusions.csv and participants.csv when nobody remained."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    total = int(raw["participant_id"].nunique())
    reasons = {str(k): int(v) for k, v in excl.log["reason"].value_counts().items()}
    why = ", ".join(f"{k}: {v}" for k, v in reasons.items()) or "no reason logged"
    headline = (f"No participant remained after exclusions: all {total} participant(s) were excluded "
                f"(participants per reason: {why}). No recognition rate, model or figure was computed.")
    paths = {"exclusions": out / "exclusions.csv", "participants": out / "participants.csv"}
    excl.log.to_csv(paths["exclusions"], index=False)
    excl.participants.reset_index().to_csv(paths["participants"], index=False)
    rules = excl.rules.as_dict()
    blocks: list[tuple] = [
        ("h2", "No participant remained"), ("p", headline),
        ("h2", "Exclusions"), ("p", "Rules: " + ", ".join(f"{k} = {v}" for k, v in rules.items()) + "."),
        ("table", excl.log if len(excl.log) else pd.DataFrame({"note": ["nobody excluded"]})),
        ("h3", "Per participant"), ("table", excl.participants.reset_index()),
        ("h2", "Software and study config"),
        ("table", pd.DataFrame({"item": list(versions), "version": list(versions.values())}))]
    if config:
        blocks.append(("table", pd.DataFrame({"item": list(config), "value": [str(v) for v in config.values()]})))
    meta = {"title": "gesturelab recognition report", "source": source,
            "generated": datetime.now(UTC).isoformat(timespec="seconds")}
    paths["report_html"] = out / "report.html"
    paths["report_html"].write_text(render_html(blocks, meta), encoding="utf-8")
    paths["report_md"] = out / "report.md"
    paths["report_md"].write_text(render_markdown(blocks, meta, out), encoding="utf-8")
    summary = {"source": source, "generated": meta["generated"], "software": versions, "study_config": config,
               "exclusion_rules": rules, "no_participant_remained": True, "note": headline,
               "participants": {"total": total, "excluded": len(excl.excluded_ids), "kept": 0},
               "exclusion_reasons": reasons, "exclusions": excl.log.to_dict("records")}
    paths["summary"] = out / "summary.json"
    paths["summary"].write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return paths


def software_versions() -> dict[str, str]:
    """Exact versions of the interpreter and the libraries the numbers depend on."""
    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "statsmodels", "pandas", "matplotlib", "gesturelab"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def study_config_info(path: str | Path) -> dict[str, object]:
    """Path, SHA-256 and (when the TOML gives them) name and version of a study config."""
    path = Path(path)
    raw = path.read_bytes()
    info: dict[str, object] = {"path": str(path), "sha256": hashlib.sha256(raw).hexdigest()}
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return info
    study = data.get("study")
    if not isinstance(study, dict):
        study = {}
    for key in ("name", "title", "id", "version"):
        value = study.get(key, data.get(key))
        if isinstance(value, str | int | float):
            info[key] = value
    return info


@dataclass
class AnalysisResult:
    """Every table and model of one analysis; ``write`` makes the report folder."""

    source: str
    raw: pd.DataFrame
    exclusions: ExclusionResult
    recognition: pd.DataFrame
    breakdowns: pd.DataFrame
    confusion: ConfusionResult
    models: ModelResult
    bootstrap: pd.DataFrame
    diagnostics: Diagnostics
    chance_override: float | None
    config: dict[str, object] | None
    versions: dict[str, str]
    timings: dict[str, float] = field(default_factory=dict)
    seed: int = 0
    strategies: StrategyAudit | None = None  # rule-based answerers on the export's own lists
    perceptibility: PerceptibilityResult | None = None  # with a pairs table (--pairs)

    @property
    def data(self) -> pd.DataFrame:
        """Rows of the participants kept after exclusions."""
        return self.exclusions.kept

    def table(self, breakdown: str = "dimension", criterion: str = "strict") -> pd.DataFrame:
        """One breakdown/criterion of the stacked recognition tables, without empty columns."""
        t = self.breakdowns[(self.breakdowns["breakdown"] == breakdown) & (self.breakdowns["criterion"] == criterion)]
        t = t.drop(columns=["breakdown", "criterion"])
        keep = [c for c in t.columns if c not in BY_COLUMNS or t[c].notna().any()] if len(t) else [
            c for c in t.columns if c not in BY_COLUMNS or c in BREAKDOWNS.get(breakdown, ())]
        return t[keep].reset_index(drop=True)

    def summary_dict(self) -> dict[str, Any]:
        """All headline numbers, JSON-ready (summary.json)."""
        raw, kept = self.raw, self.data
        kinds = kept["kind"].value_counts().to_dict()

        def rates(criterion: str) -> dict[str, dict[str, object]]:
            t = self.table("dimension", criterion)
            return {r["dimension"]: {k: _num(r[k]) for k in ("n", "correct", "rate", "ci_low", "ci_high",
                                                               "wilson_low", "wilson_high", "chance", "p_value",
                                                               "p_adjusted", "p_adjusted_bh")}
                    for _, r in t.iterrows()}

        boot = {r["dimension"]: {k: _num(r[k]) for k in ("rate", "boot_low", "boot_high", "boot_se")}
                for _, r in self.bootstrap.iterrows()}
        c = self.confusion
        return {
            "source": self.source,
            "generated": datetime.now(UTC).isoformat(timespec="seconds"),
            "software": self.versions,
            "study_config": self.config,
            "studies": sorted(x for x in raw["study"].unique() if x),
            "exclusion_rules": self.exclusions.rules.as_dict(),
            "participants": {"total": int(raw["participant_id"].nunique()),
                             "excluded": len(self.exclusions.excluded_ids), "kept": int(kept["participant_id"].nunique())},
            "exclusion_reasons": self.exclusions.log["reason"].value_counts().to_dict(),
            "trials": {"kept": len(kept), "by_kind": {k: int(v) for k, v in kinds.items()},
                       "video_failed_dropped": int(raw.attrs.get("video_failed_dropped", 0)),
                       "speeder_trials_kept": int(kept["speeder"].sum())},
            "chance": {"override": self.chance_override,
                       "n_options": sorted(int(x) for x in kept["n_options"].unique())},
            "overall": {"strict_rate": _num(self._overall("correct")), "dimension_rate": _num(self._overall("correct_dimension"))},
            "recognition": {"strict": rates("strict"), "dimension": rates("dimension"), "direction": rates("direction")},
            "bootstrap": {"rounds": int(self.bootstrap["rounds"].iloc[0]) if len(self.bootstrap) else 0,
                          "seed": self.seed, "strict": boot},
            "confusion": {"chi2": _num(c.chi2), "dof": c.dof, "p_value": _num(c.p_value), "cramers_v": _num(c.cramers_v),
                          "top": [{k: _num(v) if not isinstance(v, str) else v for k, v in r.items()}
                                  for r in c.top.to_dict("records")]},
            "models": {m: {r["term"]: {k: _num(r[k]) for k in ("estimate", "std_error", "p_value", "p_above_chance",
                                                                 "rate", "rate_low", "rate_high")}
                           for _, r in self.models.table[self.models.table["model"] == m].iterrows()}
                       for m in self.models.table["model"].unique()},
            "model_notes": list(self.models.notes),
            "diagnostics": _jsonable(self.diagnostics.as_dict()),
            "strategies": None if self.strategies is None else {
                "passed": self.strategies.passed, "lists_balanced": self.strategies.lists_balanced,
                "systematic": sorted({f"{r['strategy']} {r['criterion']}"
                                      for _, r in self.strategies.systematic.iterrows()}),
                "margin": self.strategies.margin, "lists": self.strategies.n_participants,
                "above_chance": [{k: _num(v) if not isinstance(v, str) else v for k, v in r.items()}
                                 for r in self.strategies.failures[["strategy", "criterion", "chance", "pooled",
                                                                    "worst"]].to_dict("records")]},
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
        }

    def _overall(self, col: str) -> float:
        t = self.data[(self.data["kind"] == "test") & (self.data["true_dimension"] != "")]
        return float(t[col].mean()) if len(t) else float("nan")

    def summary(self) -> str:
        """A short plain-text summary: who was kept and each dimension's rate against chance."""
        s = self.summary_dict()
        p = s["participants"]
        lines = [f"{p['kept']} of {p['total']} participants kept ({p['excluded']} excluded), "
                 f"{s['trials']['by_kind'].get('test', 0)} test trials.",
                 "dimension  n      rate   95% CI           chance  p (Holm)"]
        for _, r in self.recognition.iterrows():
            lines.append(f"{r['dimension']:<9}  {r['n']:<5}  {r['rate']:.3f}  [{r['ci_low']:.3f}, {r['ci_high']:.3f}]"
                         f"   {r['chance']:.3f}   {_fmt_p(r['p_adjusted'])}")
        c = self.confusion
        lines.append(f"confusion: chi2({c.dof}) = {c.chi2:.1f}, p = {_fmt_p(c.p_value)}, Cramér's V = {c.cramers_v:.3f}")
        return "\n".join(lines)

    def write(self, out_dir: str | Path) -> dict[str, Path]:
        """Write the report folder; returns the paths written by name."""
        t0 = time.perf_counter()
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths: dict[str, Path] = {}

        def csv(name: str, df: pd.DataFrame) -> None:
            paths[name] = out / f"{name}.csv"
            df.to_csv(paths[name], index=False)

        csv("recognition", self.recognition[list(CONTRACT_COLUMNS)])
        csv("recognition_detail", self.breakdowns)
        csv("confusion", self.confusion.long())
        csv("models", self.models.table)
        csv("bootstrap", self.bootstrap)
        csv("exclusions", self.exclusions.log)
        csv("participants", self.exclusions.participants.reset_index())
        csv("position_bias", self.diagnostics.position)
        csv("reaction_times", self.diagnostics.rt)
        if self.strategies is not None:
            csv("strategies", self.strategies.table)
            csv("list_balance", self.strategies.balance)
        if self.perceptibility is not None:
            csv("perceptibility", self.perceptibility.pairs)
            csv("perceptibility_correlations", self.perceptibility.correlations)
        tests = self.data[(self.data["kind"] == "test") & (self.data["true_dimension"] != "")]
        figs = write_figures(
            out / "figures", strict=self.recognition, dimension_only=self.table("dimension", "dimension"),
            counts=self.confusion.counts, proportions=self.confusion.proportions,
            by_magnitude=self.table("dimension_magnitude", "strict"), tests=tests,
            floor_ms=self.exclusions.rules.rt_floor_ms,
            perceptibility=None if self.perceptibility is None else self.perceptibility.pairs)
        for name, f in figs.items():
            paths[f"figure_{name}_png"], paths[f"figure_{name}_svg"] = f.png, f.svg
        self.timings["figures"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        blocks = self._blocks(figs)
        meta = {"title": "gesturelab recognition report", "source": self.source,
                "generated": datetime.now(UTC).isoformat(timespec="seconds")}
        paths["report_html"] = out / "report.html"
        paths["report_html"].write_text(render_html(blocks, meta), encoding="utf-8")
        paths["report_md"] = out / "report.md"
        paths["report_md"].write_text(render_markdown(blocks, meta, out), encoding="utf-8")
        self.timings["report"] = time.perf_counter() - t1
        paths["summary"] = out / "summary.json"
        paths["summary"].write_text(json.dumps(_jsonable(self.summary_dict()), indent=2, allow_nan=False) + "\n", encoding="utf-8")
        return paths

    def _blocks(self, figs: dict[str, FigureFile]) -> list[tuple]:
        s = self.summary_dict()
        p, c, d = s["participants"], self.confusion, self.diagnostics
        b: list[tuple] = [("h2", "Overview"), ("p",
             f"{p['total']} participants, {p['excluded']} excluded, {p['kept']} analysed; "
             f"{s['trials']['by_kind'].get('test', 0)} test trials "
             f"({s['trials']['video_failed_dropped']} trials reported as not playing were dropped). "
             f"Strict criterion: dimension and direction right; chance = 1 / number of answer options "
             f"({', '.join(map(str, s['chance']['n_options']))})"
             + (f", overridden to {self.chance_override:.4g}" if self.chance_override else "") + ".")]
        b += [("h2", "Recognition per dimension (strict criterion)"),
              ("p", "Exact (Clopper-Pearson) 95 % intervals, exact one-sided binomial test against chance, "
                    "Holm adjustment over the dimensions (recognition.csv)."),
              ("table", self.recognition[list(CONTRACT_COLUMNS)])]
        if "recognition" in figs:
            b.append(("figure", figs["recognition"]))
        b += [("h2", "Other criteria and breakdowns"),
              ("p", "Dimension only (chance 2 / options), direction given the right dimension (chance 1/2); "
                    "Wilson intervals and Benjamini-Hochberg adjusted p-values alongside."),
              ("h3", "Dimension only"), ("table", self.table("dimension", "dimension")),
              ("h3", "Direction given the right dimension"), ("table", self.table("dimension", "direction")),
              ("h3", "Per dimension and direction"), ("table", self.table("dimension_direction", "strict")),
              ("h3", "Per magnitude"), ("table", self.table("magnitude", "strict")),
              ("h3", "Per dimension and magnitude"), ("table", self.table("dimension_magnitude", "strict"))]
        if "magnitude" in figs:
            b.append(("figure", figs["magnitude"]))
        b += [("h3", "Per base gesture"), ("table", self.table("base", "strict")),
              ("h3", "Participant-cluster bootstrap (percentile 95 %)"),
              ("p", f"{s['bootstrap']['rounds']} resamples of whole participants, seed {self.seed}."),
              ("table", self.bootstrap)]
        b += [("h2", "Confusions"),
              ("p", f"Chi-square test of independence of true and answered dimension (test trials): "
                    f"chi2({c.dof}) = {c.chi2:.2f}, p = {_fmt_p(c.p_value)}, Cramér's V = {c.cramers_v:.3f}."),
              ("table", c.counts.reset_index())]
        if "confusion" in figs:
            b.append(("figure", figs["confusion"]))
        named = "; ".join(f"{r.true_dimension} answered as {r.answered_dimension} {r.count} times "
                          f"({r.row_proportion:.0%} of its trials)" for r in c.top.itertuples())
        b += [("h3", "Most frequent confusions"), ("p", (named or "none") + "."), ("table", c.top)]
        b += [("h2", "Models"),
              ("p", "GEE logistic regression with participant clusters (exchangeable), offset logit(chance): "
                    "a dimension's coefficient > 0 means above chance; p_above_chance is one-sided. "
                    "Mixed: logistic model with participant and base random intercepts and the same offset, "
                    "fitted by the Laplace approximation (standard errors from the fixed and random effects' "
                    "joint curvature); its rates are those of an average participant."),
              ("table", self.models.table), ("pre", self.models.summary())]
        if self.models.mixed is None:
            b.insert(-2, ("p", f"Mixed model not fitted ({len(self.models.design.y)} test trials; fitted by default "
                               f"up to {MIXED_AUTO_MAX_TRIALS}, force it with mixed=True or --mixed)."))
        b += [("h2", "Diagnostics"), ("h3", "Position bias"), ("table", d.position),
              ("p", "; ".join(f"{k}: " + ", ".join(f"{kk} = {_fmt(vv)}" for kk, vv in v.items())
                              for k, v in d.tests.items()) or "not enough data"),
              ("h3", "Learning or fatigue"),
              ("p", ", ".join(f"{k} = {_fmt(v)}" for k, v in d.learning.items()) or "not enough data"),
              ("h3", "Reaction times (ms)"), ("table", d.rt)]
        if "rt" in figs:
            b.append(("figure", figs["rt"]))
        if self.strategies is not None:
            st = self.strategies
            if st.passed:
                verdict = "No rule-based answerer beats chance on these trial lists."
            elif len(st.systematic):
                verdict = ("WARNING: a rule-based answerer beats chance pooled over all lists: the recognition "
                           "rates above are confounded with it (rows with pooled_ok False).")
            else:
                verdict = ("Pooled over all lists no rule beats chance, but some single lists let one do so "
                           "(unbalanced lists, e.g. randomised rather than balanced): participant-level "
                           "scores are noisier than a balanced design's, the pooled rates are not biased.")
            b += [("h3", "Response strategies on the real trial lists (design confounds)"),
                  ("p", "Each rule answers every test trial of every participant's list without perceiving "
                        "the change (direction rules are given the true dimension). A rule that scores above "
                        f"chance by more than {st.margin:g} pooled, or by more than max({st.margin:g}, one "
                        "trial) on any one list, reveals a dependence between the correct answers and "
                        "what it looks at. " + verdict),
                  ("table", st.table.drop(columns=["description"])),
                  ("p", "Balance of each list: " + ("every list" if st.lists_balanced else "NOT every list")
                        + " has shown directions, A/B swaps, sides and 'left is more' within one of half "
                        "and no repeated clips (list_balance.csv).")]
        if self.perceptibility is not None:
            pc = self.perceptibility
            b += [("h3", "Recognition against perceptibility"),
                  ("p", "Per pair, the strict recognition rate against what the stimulus build measured of "
                        "the difference a viewer could see (changed share of the figure's pixels, on-screen "
                        "wrist-speed difference, hand size change). Spearman's rank correlation over the "
                        "pairs, and within each dimension (perceptibility.csv, perceptibility_correlations.csv)."
                        + (f" {len(pc.unmatched)} test pairs of the export are not in the pairs table."
                           if pc.unmatched else "")),
                  ("table", pc.correlations[pc.correlations["scope"] == "all"])]
            if "perceptibility" in figs:
                b.append(("figure", figs["perceptibility"]))
        b += [("h3", "Agreement between participants (Fleiss' kappa)"),
              ("p", ", ".join(f"{k} = {_fmt(v)}" for k, v in d.agreement.items()) or "no pair answered by several participants")]
        rules = self.exclusions.rules.as_dict()
        b += [("h2", "Exclusions"), ("p", "Rules: " + ", ".join(f"{k} = {v}" for k, v in rules.items()) + "."),
              ("table", self.exclusions.log if len(self.exclusions.log) else pd.DataFrame({"note": ["nobody excluded"]}))]
        b += [("h2", "Software and study config"),
              ("table", pd.DataFrame({"item": list(self.versions), "version": list(self.versions.values())}))]
        if self.config:
            b.append(("table", pd.DataFrame({"item": list(self.config), "value": [str(v) for v in self.config.values()]})))
        else:
            b.append(("p", "No study config given (default exclusion rules)."))
        return b


def _num(v: object) -> object:
    if v is None or v is pd.NA:
        return None
    if isinstance(v, np.integer | int) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, np.floating | float):
        return None if math.isnan(float(v)) or math.isinf(float(v)) else float(v)
    return v


def _jsonable(obj: object) -> object:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return _num(obj)


def _fmt_p(p: float) -> str:
    if p is None or (isinstance(p, float) and math.isnan(p)):
        return "n/a"
    return "< 1e-300" if p < 1e-300 else f"{p:.3g}"


def _fmt(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _cell(v: object) -> str:
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, float | np.floating):
        return f"{v:.4g}"
    return str(v)


def render_html(blocks: list[tuple], meta: dict[str, str]) -> str:
    """Self-contained HTML: tables escaped, figures embedded as base64 SVG images."""
    parts = []
    for kind, *rest in blocks:
        if kind in ("h2", "h3", "p"):
            parts.append(f"<{kind}>{html.escape(str(rest[0]))}</{kind}>")
        elif kind == "pre":
            parts.append(f"<pre>{html.escape(str(rest[0]))}</pre>")
        elif kind == "table":
            df: pd.DataFrame = rest[0]
            head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
            body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(v))}</td>" for v in row) + "</tr>"
                           for row in df.itertuples(index=False))
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "figure":
            f: FigureFile = rest[0]
            data = base64.b64encode(f.svg.read_bytes()).decode("ascii")
            parts.append(f'<figure id="fig-{f.name}"><img src="data:image/svg+xml;base64,{data}" '
                         f'alt="{html.escape(f.title)}"><figcaption>{html.escape(f.title)}</figcaption></figure>')
    tpl = Template((TEMPLATES / "report.html").read_text(encoding="utf-8"))
    return tpl.substitute({k: html.escape(v) for k, v in meta.items()}, body="\n".join(parts))


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def render_markdown(blocks: list[tuple], meta: dict[str, str], out_dir: Path) -> str:
    """Markdown report: pipe tables, figures linked relative to the report folder."""
    parts = []
    for kind, *rest in blocks:
        if kind == "h2":
            parts.append(f"## {rest[0]}")
        elif kind == "h3":
            parts.append(f"### {rest[0]}")
        elif kind == "p":
            parts.append(str(rest[0]))
        elif kind == "pre":
            parts.append("```\n" + str(rest[0]) + "\n```")
        elif kind == "table":
            df = rest[0]
            lines = ["| " + " | ".join(_md_escape(str(c)) for c in df.columns) + " |",
                     "|" + "---|" * len(df.columns)]
            lines += ["| " + " | ".join(_md_escape(_cell(v)) for v in row) + " |" for row in df.itertuples(index=False)]
            parts.append("\n".join(lines))
        elif kind == "figure":
            f = rest[0]
            parts.append(f"![{f.title}]({f.png.relative_to(out_dir).as_posix()})")
    tpl = Template((TEMPLATES / "report.md").read_text(encoding="utf-8"))
    return tpl.substitute(meta, body="\n\n".join(parts))


def analyze(
    source: str | Path | pd.DataFrame,
    out_dir: str | Path | None = None,
    *,
    config: str | Path | None = None,
    rules: ExclusionRules | None = None,
    chance: float | None = None,
    bootstrap: int = 2000,
    seed: int = 0,
    mixed: bool | None = None,
    pairs: pd.DataFrame | None = None,
) -> AnalysisResult:
    """Run the whole analysis of an export (CSV path or DataFrame); write the report if ``out_dir``.

    ``pairs``: the stimulus set's pairs table (`gesturelab stimuli pairs`, read with
    :func:`analysis.perceptibility.load_pairs`) adds recognition against perceptibility.

    ``rules`` beat the ``[exclusions]`` of ``config``; ``config`` is also hashed into the report.
    ``chance`` overrides the strict chance (1 / n_options). ``mixed``: fit the mixed
    model (None = only up to MIXED_AUTO_MAX_TRIALS test trials).
    """
    chance = check_chance(chance)
    if bootstrap < 0:
        raise ValueError(f"bootstrap rounds must be 0 or more (got {bootstrap})")
    timings: dict[str, float] = {}
    t = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t
        now = time.perf_counter()
        timings[name] = now - t
        t = now

    raw = load_responses(source)
    name = str(source) if not isinstance(source, pd.DataFrame) else "<DataFrame>"
    lap("load")
    cfg = study_config_info(config) if config is not None else None
    if rules is None:
        rules = ExclusionRules.from_study_config(config) if config is not None else ExclusionRules()
    excl = apply_exclusions(raw, rules)
    lap("exclusions")
    data = excl.kept
    tests = data[(data["kind"] == "test") & (data["true_dimension"] != "")]
    n_total = raw["participant_id"].nunique()
    if tests.empty and n_total and len(excl.excluded_ids) == n_total:
        paths = (write_nobody_left(out_dir, name, raw, excl, cfg, software_versions())
                 if out_dir is not None else None)
        raise NoParticipantLeftError(f"{name}: no participant remained after exclusions (all {n_total} excluded; "
                                     "see exclusions.csv), so no test trial left to analyse", paths)
    if tests.empty:
        raise AnalysisError(f"{name}: no test trial left to analyse ({len(excl.excluded_ids)} of "
                            f"{raw['participant_id'].nunique()} participants excluded)")
    rec = recognition_table(data, chance)
    breakdowns = recognition_breakdowns(data, chance)
    lap("recognition")
    conf = confusion_analysis(data)
    lap("confusion")
    fit_mixed = mixed if mixed is not None else len(tests) <= MIXED_AUTO_MAX_TRIALS
    models = fit_models(data, chance, mixed=fit_mixed)
    lap("models")
    boot = cluster_bootstrap(data, bootstrap, seed) if bootstrap > 0 else pd.DataFrame(
        columns=["dimension", "criterion", "rate", "boot_low", "boot_high", "boot_se", "rounds"])
    lap("bootstrap")
    diag = run_diagnostics(data, rules.rt_floor_ms)
    strategies = audit_strategies(raw)  # all participants: the design, not who was kept
    lap("diagnostics")
    percept = recognition_vs_perceptibility(data, pairs) if pairs is not None else None
    result = AnalysisResult(source=name, raw=raw, exclusions=excl, recognition=rec, breakdowns=breakdowns,
                            confusion=conf, models=models, bootstrap=boot, diagnostics=diag,
                            chance_override=chance, config=cfg, versions=software_versions(),
                            timings=timings, seed=seed, strategies=strategies, perceptibility=percept)
    if out_dir is not None:
        result.write(out_dir)
    return result
