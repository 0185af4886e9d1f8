"""Report figures, drawn on matplotlib ``Figure`` objects with the Agg/SVG canvases.

Using ``Figure`` directly (no pyplot) keeps the global backend and pyplot's figure registry
untouched, so importing the analysis from a web app or a notebook has no side effect.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from common.vocabulary import DIMENSIONS

FIGURE_NAMES = ("recognition", "confusion", "magnitude", "rt")
_TITLES = {
    "recognition": "Recognition rate per dimension (95 % Clopper-Pearson) with chance",
    "confusion": "Answered dimension by true dimension (row proportions)",
    "magnitude": "Strict recognition rate by magnitude of the change",
    "rt": "Reaction times of test trials",
    "perceptibility": "Strict recognition per pair against the share of the figure that changes",
}


@dataclass(frozen=True)
class FigureFile:
    """One figure written as PNG and SVG."""

    name: str
    title: str
    png: Path
    svg: Path


def _save(fig: Figure, out: Path, name: str) -> FigureFile:
    FigureCanvasAgg(fig)
    out.mkdir(parents=True, exist_ok=True)
    png, svg = out / f"{name}.png", out / f"{name}.svg"
    fig.savefig(png, dpi=120, bbox_inches="tight", metadata={"Software": None})
    fig.savefig(svg, bbox_inches="tight", metadata={"Date": None})
    return FigureFile(name, _TITLES[name], png, svg)


def recognition_figure(strict: pd.DataFrame, dimension_only: pd.DataFrame) -> Figure:
    """Rates with intervals for both criteria, and each criterion's chance line."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    x = np.arange(len(strict))
    for off, tab, label, colour in ((-0.12, strict, "dimension and direction", "#1f77b4"),
                                    (0.12, dimension_only, "dimension only", "#ff7f0e")):
        tab = tab.set_index("dimension").reindex(strict["dimension"])
        err = np.vstack([tab["rate"] - tab["ci_low"], tab["ci_high"] - tab["rate"]])
        ax.errorbar(x + off, tab["rate"], yerr=err, fmt="o", capsize=4, color=colour, label=label)
        ch = float(tab["chance"].mean())
        ax.axhline(ch, color=colour, linestyle="--", linewidth=1)
        ax.text(len(strict) - 0.5, ch, f" chance {ch:.3f}", color=colour, va="bottom", ha="right", fontsize=8)
    ax.set_xticks(x, strict["dimension"])
    ax.set_ylim(0, 1)
    ax.set_xlim(-0.5, len(strict) - 0.5)
    ax.set_ylabel("recognition rate")
    ax.set_xlabel("changed dimension")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(_TITLES["recognition"], fontsize=10)
    return fig


def confusion_figure(counts: pd.DataFrame, proportions: pd.DataFrame) -> Figure:
    """Heatmap of row proportions annotated with counts."""
    fig = Figure(figsize=(6.5, 5))
    ax = fig.add_subplot()
    im = ax.imshow(proportions.to_numpy(), cmap="viridis", vmin=0, vmax=1)
    ax.set_xticks(range(proportions.shape[1]), proportions.columns)
    ax.set_yticks(range(proportions.shape[0]), proportions.index)
    ax.set_xlabel("answered dimension (none = no difference)")
    ax.set_ylabel("true dimension (none = catch trial)")
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            v = proportions.iat[i, j]
            ax.text(j, i, f"{counts.iat[i, j]}", ha="center", va="center", fontsize=7,
                    color="black" if v > 0.5 else "white")
    fig.colorbar(im, ax=ax, label="row proportion")
    ax.set_title(_TITLES["confusion"], fontsize=10)
    return fig


def magnitude_figure(by_magnitude: pd.DataFrame) -> Figure:
    """One line per dimension over magnitudes, with Clopper-Pearson error bars."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    mags = sorted(by_magnitude["magnitude"].unique())
    width = 0.3 * (min(np.diff(mags)) if len(mags) > 1 else 1.0)
    dims = [d for d in DIMENSIONS if d in set(by_magnitude["dimension"])]
    for k, d in enumerate(dims):
        t = by_magnitude[by_magnitude["dimension"] == d].sort_values("magnitude")
        off = (k - (len(dims) - 1) / 2) * width / max(len(dims), 1)
        err = np.vstack([t["rate"] - t["ci_low"], t["ci_high"] - t["rate"]])
        ax.errorbar(t["magnitude"] + off, t["rate"], yerr=err, marker="o", capsize=3, label=d)
    if len(by_magnitude):
        ax.axhline(float(by_magnitude["chance"].mean()), color="grey", linestyle="--", linewidth=1, label="chance")
    ax.set_xticks(mags, [f"{m:g}" for m in mags])
    ax.set_ylim(0, 1)
    ax.set_xlabel("magnitude of the change")
    ax.set_ylabel("strict recognition rate")
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(_TITLES["magnitude"], fontsize=10)
    return fig


def rt_figure(rt_ms: np.ndarray, correct: np.ndarray, floor_ms: float) -> Figure:
    """Log-spaced histograms of reaction times, right and wrong answers, with the speeder floor."""
    fig = Figure(figsize=(7, 3.5))
    ax = fig.add_subplot()
    rt = np.asarray(rt_ms, dtype=float)
    ok = np.isfinite(rt) & (rt > 0)
    if ok.any():
        bins = np.geomspace(max(rt[ok].min(), 50), rt[ok].max() + 1, 40)
        # matplotlib's stub types bins as Sequence[float]; hist takes any 1-d array of edges
        ax.hist(rt[ok & (correct == 1)], bins=bins, alpha=0.6, label="right (strict)")  # type: ignore[arg-type]
        ax.hist(rt[ok & (correct == 0)], bins=bins, alpha=0.6, label="wrong")  # type: ignore[arg-type]
        ax.set_xscale("log")
    if floor_ms > 0:
        ax.axvline(floor_ms, color="red", linestyle="--", linewidth=1, label=f"speeder floor {floor_ms:g} ms")
    ax.set_xlabel("reaction time (ms, log scale)")
    ax.set_ylabel("trials")
    ax.legend(fontsize=8)
    ax.set_title(_TITLES["rt"], fontsize=10)
    return fig


def perceptibility_figure(pairs: pd.DataFrame) -> Figure:
    """One point per pair: changed share of the figure (log axis) vs strict recognition, by dimension."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    shown = pairs.dropna(subset=["changed_fraction"])
    for dim, g in shown.groupby("dimension"):
        ax.scatter(g["changed_fraction"].clip(lower=1e-4), g["strict_rate"], label=str(dim), s=18 + 2 * g["n"])
    ax.set_xscale("log")
    ax.set_xlabel("share of the figure's pixels that change between the clips")
    ax.set_ylabel("strict recognition rate")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8, ncol=3)
    return fig


def write_figures(out_dir: Path, *, strict: pd.DataFrame, dimension_only: pd.DataFrame,
                  counts: pd.DataFrame, proportions: pd.DataFrame, by_magnitude: pd.DataFrame,
                  tests: pd.DataFrame, floor_ms: float,
                  perceptibility: pd.DataFrame | None = None) -> dict[str, FigureFile]:
    """Draw and write every report figure under ``out_dir`` (PNG and SVG)."""
    out = {}
    if perceptibility is not None and perceptibility["changed_fraction"].notna().any():
        out["perceptibility"] = _save(perceptibility_figure(perceptibility), out_dir, "perceptibility")
    if len(strict):
        out["recognition"] = _save(recognition_figure(strict, dimension_only), out_dir, "recognition")
    if counts.size:
        out["confusion"] = _save(confusion_figure(counts, proportions), out_dir, "confusion")
    if len(by_magnitude):
        out["magnitude"] = _save(magnitude_figure(by_magnitude), out_dir, "magnitude")
    if len(tests):
        out["rt"] = _save(rt_figure(tests["rt_ms"].to_numpy(), tests["correct"].to_numpy(), floor_ms), out_dir, "rt")
    return out
