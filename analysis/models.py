"""Regression models of correctness (strict criterion) on test trials.

Primary model (its rows come first in models.csv): a GEE logistic regression with participant
clusters and an exchangeable working correlation (statsmodels ``GEE``), offset ``logit(chance)``.
Chosen because it is deterministic, fast, gives robust (sandwich) standard errors that stay valid
if the correlation is misspecified, and because its coefficients are population-averaged: with
cell-means coding of the dimension and centred covariates, ``expit(logit(chance) + b_d)`` is the
population recognition rate of dimension ``d`` and ``b_d > 0`` tests "above chance".

Secondary model: a mixed logistic regression with participant and base-gesture random intercepts
and the same offset, fitted by the Laplace approximation (:mod:`analysis.glmm`: restricted
likelihood for the random-effect sds, fixed-effect covariance from the full Hessian in fixed and
random effects, as lme4's ``vcov``). It replaced statsmodels' ``BinomialBayesMixedGLM.fit_vb``,
whose mean-field posterior sds understated the standard errors by a third (docs/analysis.md).
Its coefficients are conditional on the random effects (the rate of an average participant on an
average base), so they lie further from chance than the GEE's population-averaged ones.

Covariates: shown direction (+1/-1), magnitude, position (modified clip shown as A, i.e.
``swapped``) and trial index (per 10 trials); each is centred, and left out when it does not vary.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.special import expit, logit
from scipy.stats import norm
from statsmodels.genmod.cov_struct import Exchangeable
from statsmodels.genmod.families import Binomial
from statsmodels.genmod.generalized_estimating_equations import GEE

from common.vocabulary import DIMENSIONS

from .glmm import LaplaceGLMMResult, fit_laplace_glmm
from .load import ensure_loaded
from .recognition import check_chance
from .scoring import chance_per_trial

MODEL_COLUMNS = ("model", "term", "estimate", "std_error", "z", "p_value", "p_above_chance",
                 "ci_low", "ci_high", "rate", "rate_low", "rate_high")


@dataclass(frozen=True)
class Design:
    """Response, design matrix, offset and group codes of the test trials."""

    y: np.ndarray
    X: np.ndarray
    names: tuple[str, ...]
    dims: tuple[str, ...]
    offset: np.ndarray
    dim_chance: dict[str, float]
    participants: np.ndarray
    bases: np.ndarray


def build_design(df: pd.DataFrame, chance: float | None = None) -> Design:
    """Cell-means dimension indicators plus centred covariates that vary."""
    chance = check_chance(chance)
    df = ensure_loaded(df)
    t = df[(df["kind"] == "test") & (df["true_dimension"] != "")]
    dims = tuple(d for d in DIMENSIONS if (t["true_dimension"] == d).any())
    if not dims:
        raise ValueError("no test trials to model")
    cols = [(t["true_dimension"].to_numpy() == d).astype(float) for d in dims]
    names = [f"dimension[{d}]" for d in dims]
    covariates = {
        "direction": t["true_direction"].astype(float).to_numpy(),
        "magnitude": t["magnitude"].to_numpy(dtype=float),
        "position_A": t["swapped"].to_numpy(dtype=float),
        "trial_index_per10": t["trial_index"].to_numpy(dtype=float) / 10.0,
    }
    for name, v in covariates.items():
        if np.all(np.isfinite(v)) and np.ptp(v) > 0:
            cols.append(v - v.mean())
            names.append(name)
    p0 = chance_per_trial(t, "strict", chance)
    dim_chance = {d: float(p0[t["true_dimension"].to_numpy() == d].mean()) for d in dims}
    return Design(
        y=t["correct"].to_numpy(dtype=float), X=np.column_stack(cols), names=tuple(names), dims=dims,
        offset=logit(p0), dim_chance=dim_chance,
        participants=pd.factorize(t["participant_id"])[0], bases=pd.factorize(t["base"])[0],
    )


@dataclass(frozen=True)
class ModelResult:
    """Fitted models and their coefficient table (models.csv); ``summary()`` for notebooks.

    A model that cannot be fitted (e.g. every answer right, a single participant) is None and
    ``notes`` says why, so a report is still written from degenerate data.
    """

    table: pd.DataFrame
    gee: Any | None  # statsmodels results: statsmodels ships no types
    mixed: LaplaceGLMMResult | None
    design: Design
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        """statsmodels summaries of both models, with the chance-offset convention stated."""
        parts = list(self.notes)
        if self.gee is not None:
            parts += ["GEE logistic regression, participant clusters, exchangeable correlation, "
                      "offset logit(chance): dimension coefficients > 0 mean above chance.",
                      str(self.gee.summary(xname=list(self.design.names)))]
        if self.mixed is not None:
            parts += ["", "Mixed logistic regression, random intercepts for participant and base, offset "
                      "logit(chance): dimension coefficients > 0 mean above chance for an average participant.",
                      self.mixed.summary()]
            if not self.mixed.converged:
                parts.append("warning: the mixed fit reported no convergence; prefer the GEE figures.")
        return "\n".join(parts)

    def rates(self, model: str = "gee") -> pd.DataFrame:
        """Model-implied recognition rate per dimension with its 95 % interval."""
        t = self.table[(self.table["model"] == model) & self.table["term"].str.startswith("dimension[")]
        return t[["term", "rate", "rate_low", "rate_high"]].assign(
            dimension=t["term"].str.slice(10, -1)).set_index("dimension")[["rate", "rate_low", "rate_high"]]


def _rows(model: str, design: Design, est: np.ndarray, se: np.ndarray) -> list[dict[str, object]]:
    z = est / se
    rows = []
    for j, name in enumerate(design.names):
        r = {"model": model, "term": name, "estimate": est[j], "std_error": se[j], "z": z[j],
             "p_value": 2 * norm.sf(abs(z[j])), "p_above_chance": np.nan,
             "ci_low": est[j] - 1.959964 * se[j], "ci_high": est[j] + 1.959964 * se[j],
             "rate": np.nan, "rate_low": np.nan, "rate_high": np.nan}
        if j < len(design.dims):
            lc = logit(design.dim_chance[design.dims[j]])
            r.update(p_above_chance=norm.sf(z[j]), rate=expit(lc + est[j]),
                     rate_low=expit(lc + r["ci_low"]), rate_high=expit(lc + r["ci_high"]))
        rows.append(r)
    return rows


def fit_gee(design: Design) -> Any:
    """GEE logistic fit with participant clusters and an exchangeable working correlation."""
    model = GEE(design.y, design.X, groups=design.participants, family=Binomial(),
                cov_struct=Exchangeable(), offset=design.offset)
    return model.fit(maxiter=100)


def fit_mixed(design: Design, restricted: bool = True) -> LaplaceGLMMResult:
    """Mixed logistic fit (Laplace): participant and, if several, base random intercepts."""
    groups, vc_names = [design.participants], ["participant"]
    if design.bases.max() > 0:
        groups.append(design.bases)
        vc_names.append("base")
    return fit_laplace_glmm(design.y, design.X, groups, names=design.names, vc_names=vc_names,
                            offset=design.offset, restricted=restricted)


def fit_models(df: pd.DataFrame, chance: float | None = None, *, mixed: bool = True) -> ModelResult:
    """Fit the GEE (and, unless ``mixed=False``, the mixed model) and tabulate both."""
    design = build_design(df, chance)
    rows: list[dict[str, object]] = []
    notes: list[str] = []
    gee = mres = None
    if design.y.min() == design.y.max():
        notes.append(f"models not fitted: every test answer is {'right' if design.y[0] else 'wrong'}")
    elif design.participants.max() < 1:
        notes.append("models not fitted: a single participant (participant clusters need two or more)")
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                gee = fit_gee(design)
            rows += _rows("gee", design, np.asarray(gee.params), np.asarray(gee.bse))
        except Exception as exc:  # a fit that fails on odd data must not stop the report
            gee = None
            notes.append(f"GEE not fitted: {exc}")
        if mixed:
            try:
                mres = fit_mixed(design)
            except Exception as exc:
                notes.append(f"mixed model not fitted: {exc}")
    if mres is not None:
        rows += _rows("mixed", design, np.asarray(mres.params), np.asarray(mres.bse))
        for vname, sd in zip(mres.vc_names, mres.sd, strict=True):
            # no interval: a Wald interval of an sd is poor (and undefined at 0); see docs/analysis.md
            rows.append({"model": "mixed", "term": f"sd({vname})", "estimate": float(sd),
                         "std_error": np.nan, "z": np.nan, "p_value": np.nan, "p_above_chance": np.nan,
                         "ci_low": np.nan, "ci_high": np.nan,
                         "rate": np.nan, "rate_low": np.nan, "rate_high": np.nan})
    table = pd.DataFrame(rows, columns=list(MODEL_COLUMNS))
    return ModelResult(table=table, gee=gee, mixed=mres, design=design, notes=tuple(notes))
