"""Mixed logistic regression by the Laplace approximation, with the fixed effects' full covariance.

Why not statsmodels' ``BinomialBayesMixedGLM``: its ``fit_vb`` posterior sd is mean-field (each
parameter independent of the others), which understates the fixed effects' uncertainty (measured:
dimension SEs 0.110-0.133 against lme4::glmer's 0.173-0.190, 82-98 % coverage of nominal 95 %
intervals); its ``fit_map`` maximises the joint posterior of fixed effects, random effects *and*
their log-variance, a mode that is pulled towards a zero variance (the joint density grows as the
variance and the random effects shrink together), so its inverse-Hessian SEs are those of a model
with almost no participant variation (docs/analysis.md has the figures).

The model: ``logit P(y = 1) = offset + X b + Z L v`` with ``v ~ N(0, I)`` and ``L`` diagonal, the
standard deviation ``theta_k`` of random factor ``k`` on that factor's columns (so ``theta = 0``, no
variation, is an ordinary boundary point). For given ``theta`` the joint mode ``(b, v)`` of
``log p(y | b, v) - |v|^2 / 2`` is found by Newton's method (penalised IRLS). ``theta`` maximises the
Laplace approximation of the likelihood with ``v`` and, by default, also ``b`` integrated out
(``restricted=True``: the Laplace analogue of REML, as glmmTMB's ``REML=TRUE`` for GLMMs, which
removes most of the downward bias of a variance estimated from few participants); the objective is
``-2 log p(y | b, v) + |v|^2 + log det H`` with ``H`` the negative Hessian in ``(b, v)``, or in ``v``
only when ``restricted=False`` (``b`` then taken at the joint mode, like lme4's ``nAGQ = 0``). The
covariance of ``b`` is the ``b`` block of ``H^-1`` at the estimate, i.e. ``(X'WX - X'WZL (L Z'WZ L +
I)^-1 L Z'WX)^-1``, which accounts for the random effects' uncertainty and the fixed effects'
correlation with them; like lme4's ``vcov`` it is conditional on ``theta``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize, minimize_scalar
from scipy.special import expit, log1p
from scipy.stats import norm

__all__ = ["LaplaceGLMMResult", "fit_laplace_glmm"]


@dataclass(frozen=True)
class LaplaceGLMMResult:
    """Estimates of :func:`fit_laplace_glmm`: fixed effects, their covariance, random-effect sds."""

    params: np.ndarray
    cov_params: np.ndarray
    names: tuple[str, ...]
    sd: np.ndarray
    vc_names: tuple[str, ...]
    random_effects: np.ndarray
    objective: float
    restricted: bool
    converged: bool
    n_obs: int
    n_levels: tuple[int, ...]

    @property
    def bse(self) -> np.ndarray:
        """Standard errors of the fixed effects (square roots of ``cov_params``' diagonal)."""
        return np.sqrt(np.diag(self.cov_params))

    def summary(self) -> str:
        """A plain-text coefficient table (estimate, SE, z, p, 95 % interval) and the sds."""
        method = "restricted (fixed effects integrated out)" if self.restricted else "maximum"
        lines = ["Mixed logistic regression, Laplace approximation, "
                 f"{method} likelihood for the random-effect sds",
                 f"observations {self.n_obs}; "
                 + ", ".join(f"{n}: {k} levels" for n, k in zip(self.vc_names, self.n_levels, strict=True))
                 + ("" if self.converged else "; WARNING: the fit reported no convergence"),
                 f"{'term':<24}{'estimate':>10}{'SE':>9}{'z':>8}{'p':>10}{'2.5 %':>9}{'97.5 %':>9}"]
        for name, b, s in zip(self.names, self.params, self.bse, strict=True):
            z = b / s
            lines.append(f"{name:<24}{b:>10.4f}{s:>9.4f}{z:>8.2f}{2 * norm.sf(abs(z)):>10.3g}"
                         f"{b - 1.959964 * s:>9.4f}{b + 1.959964 * s:>9.4f}")
        lines += [f"sd({n}) = {s:.4f}" for n, s in zip(self.vc_names, self.sd, strict=True)]
        return "\n".join(lines)


def _random_design(groups: Sequence[np.ndarray], n: int) -> tuple[sp.csr_matrix, np.ndarray, tuple[int, ...]]:
    blocks, factor, levels = [], [], []
    rows = np.arange(n)
    for k, g in enumerate(groups):
        codes = np.unique(np.asarray(g), return_inverse=True)[1]
        m = int(codes.max()) + 1
        blocks.append(sp.csr_matrix((np.ones(n), (rows, codes)), shape=(n, m)))
        factor.append(np.full(m, k))
        levels.append(m)
    return sp.hstack(blocks).tocsr(), np.concatenate(factor), tuple(levels)


class _Problem:
    """Penalised IRLS for one data set, warm-started from the previous ``theta``'s mode."""

    def __init__(self, y: np.ndarray, X: np.ndarray, Z: sp.csr_matrix, factor: np.ndarray,
                 offset: np.ndarray, restricted: bool) -> None:
        self.y, self.X, self.Z, self.factor, self.offset = y, X, Z, factor, offset
        self.restricted = restricted
        self.p, self.q = X.shape[1], Z.shape[1]
        self.b = np.zeros(self.p)
        self.v = np.zeros(self.q)
        self.converged = True

    def _hessian(self, ZL: sp.csr_matrix, w: np.ndarray) -> np.ndarray:
        p = self.p
        H = np.empty((p + self.q, p + self.q))
        WX = self.X * w[:, None]
        H[:p, :p] = self.X.T @ WX
        H[p:, :p] = np.asarray(ZL.T @ WX)
        H[:p, p:] = H[p:, :p].T
        H[p:, p:] = (ZL.T @ sp.diags(w) @ ZL).toarray() + np.eye(self.q)
        return H

    def mode(self, theta: np.ndarray, tol: float = 1e-10, max_iter: int = 100) -> tuple[float, np.ndarray]:
        """Joint mode of ``(b, v)`` at ``theta``: its penalised log-likelihood and ``H``."""
        ZL = (self.Z @ sp.diags(theta[self.factor])).tocsr()
        b, v = self.b.copy(), self.v.copy()

        def pll(b: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray]:
            eta = self.offset + self.X @ b + ZL @ v
            # log(1 + e^eta) without overflow
            ll = float(np.sum(self.y * eta - (np.maximum(eta, 0) + log1p(np.exp(-np.abs(eta))))))
            return ll - 0.5 * float(v @ v), eta

        cur, eta = pll(b, v)
        ok = False
        for _ in range(max_iter):
            mu = expit(eta)
            w = mu * (1 - mu)
            r = self.y - mu
            g = np.concatenate((self.X.T @ r, ZL.T @ r - v))
            H = self._hessian(ZL, w)
            step = cho_solve(cho_factor(H), g)
            t = 1.0
            while True:
                nb, nv = b + t * step[: self.p], v + t * step[self.p:]
                new, neta = pll(nb, nv)
                if new >= cur - 1e-12 or t < 1e-6:
                    break
                t /= 2
            b, v, eta = nb, nv, neta
            done = abs(new - cur) <= tol * (1 + abs(new)) and float(np.max(np.abs(t * step))) < 1e-7
            cur = new
            if done:
                ok = True
                break
        mu = expit(eta)
        H = self._hessian(ZL, mu * (1 - mu))
        self.b, self.v = b, v
        self.converged = ok
        return cur, H

    def objective(self, theta: np.ndarray) -> float:
        """Laplace deviance of ``theta`` (see the module docstring)."""
        pll, H = self.mode(np.maximum(theta, 0.0))
        block = H if self.restricted else H[self.p:, self.p:]
        logdet = 2.0 * float(np.sum(np.log(np.diag(np.linalg.cholesky(block)))))
        return -2.0 * pll + logdet


def fit_laplace_glmm(y: np.ndarray, X: np.ndarray, groups: Sequence[np.ndarray], *,
                     names: Sequence[str] | None = None, vc_names: Sequence[str] | None = None,
                     offset: np.ndarray | None = None, restricted: bool = True,
                     max_sd: float = 10.0) -> LaplaceGLMMResult:
    """Mixed logistic fit with one random intercept per grouping in ``groups`` (crossed or nested).

    ``y`` is 0/1, ``X`` the fixed-effects design (full column rank), ``offset`` added to the linear
    predictor. The random-effect sds are searched in ``[0, max_sd]``.
    """
    y = np.asarray(y, dtype=float)
    X = np.asarray(X, dtype=float)
    n = len(y)
    if X.ndim != 2 or X.shape[0] != n or not groups:
        raise ValueError("X must be an n x p matrix and at least one grouping is needed")
    Z, factor, levels = _random_design(groups, n)
    prob = _Problem(y, X, Z, factor, np.zeros(n) if offset is None else np.asarray(offset, dtype=float),
                    restricted)
    k = len(groups)
    if k == 1:
        one = minimize_scalar(lambda t: prob.objective(np.array([t])), bounds=(0.0, max_sd),
                              method="bounded", options={"xatol": 1e-5})
        theta, ok = np.array([float(one.x)]), bool(one.success)
        # the bounded search never evaluates the boundary itself: compare with no variation at all
        if prob.objective(np.zeros(1)) < prob.objective(theta):
            theta = np.zeros(1)
    else:
        many = minimize(prob.objective, np.full(k, 0.5), method="Nelder-Mead", bounds=[(0.0, max_sd)] * k,
                        options={"xatol": 1e-4, "fatol": 1e-8, "maxiter": 400 * k})
        theta, ok = np.maximum(np.asarray(many.x, dtype=float), 0.0), bool(many.success)
    final = prob.objective(theta)
    _, H = prob.mode(theta)
    cov = np.linalg.inv(H)[: prob.p, : prob.p]
    cov = (cov + cov.T) / 2
    return LaplaceGLMMResult(
        params=prob.b.copy(), cov_params=cov,
        names=tuple(names) if names is not None else tuple(f"x{j}" for j in range(X.shape[1])),
        sd=theta, vc_names=tuple(vc_names) if vc_names is not None else tuple(f"g{j}" for j in range(k)),
        random_effects=theta[factor] * prob.v, objective=final, restricted=restricted,
        converged=ok and prob.converged, n_obs=n, n_levels=levels)
