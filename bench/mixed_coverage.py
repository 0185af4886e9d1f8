"""Coverage of the models' nominal 95 % intervals over simulated studies with known truth.

Each replication simulates a whole export (analysis.simulate, default design: 40 participants x 24
test trials, six dimensions, three bases, participant sd 0.5, no covariate effects; new seed each
time), runs ``fit_models`` and counts, per term, how often the interval covers the truth: for the
mixed model ``logit(p_d) - logit(chance)`` (conditional on an average participant), for the GEE
``logit(marginal_rate(p_d, sd)) - logit(chance)`` (population-averaged); 0 for every covariate.
``--vb`` also fits the former estimator (statsmodels ``BinomialBayesMixedGLM.fit_vb``, its
mean-field posterior sd as SE) for comparison. Prints coverage with a 95 % Wilson interval and
seconds per fit.

    .venv/bin/python bench/mixed_coverage.py [--replications 400] [--participants 40] [--trials 24]
        [--sd 0.5] [--vb]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

# This file is in bench/: run as a script, its folder would shadow the analysis package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def vb_fit(design: object) -> tuple[np.ndarray, np.ndarray]:
    """The former secondary model: fit_vb's posterior means (minus logit chance) and sds."""
    import scipy.sparse as sp
    from scipy.special import logit
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    d = design
    n = len(d.y)  # type: ignore[attr-defined]
    rows = np.arange(n)
    blocks = [sp.csr_matrix((np.ones(n), (rows, g)), shape=(n, int(g.max()) + 1))
              for g in (d.participants, d.bases)]  # type: ignore[attr-defined]
    ident = np.concatenate([np.full(b.shape[1], k) for k, b in enumerate(blocks)])
    model = BinomialBayesMixedGLM(d.y, d.X, sp.hstack(blocks).tocsr(), ident,  # type: ignore[attr-defined]
                                  vcp_p=1.0, fe_p=3.0)
    res = model.fit_vb(fit_method="L-BFGS-B", rng=0)
    est = np.asarray(res.fe_mean, dtype=float).copy()
    for j, dim in enumerate(d.dims):  # type: ignore[attr-defined]
        est[j] -= logit(d.dim_chance[dim])  # type: ignore[attr-defined]
    return est, np.asarray(res.fe_sd, dtype=float)


def main() -> None:
    from scipy.special import logit

    from analysis.models import build_design, fit_gee, fit_mixed
    from analysis.simulate import SimulationSpec, marginal_rate, simulate_responses

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replications", type=int, default=400)
    ap.add_argument("--participants", type=int, default=40)
    ap.add_argument("--trials", type=int, default=24)
    ap.add_argument("--sd", type=float, default=0.5)
    ap.add_argument("--vb", action="store_true", help="also the former variational-Bayes SEs")
    args = ap.parse_args()
    spec = SimulationSpec(n_participants=args.participants, n_test_trials=args.trials, participant_sd=args.sd)
    models = ["mixed", "gee"] + (["vb"] if args.vb else [])
    hits: dict[str, list[np.ndarray]] = {m: [] for m in models}
    seconds = {m: 0.0 for m in models}
    sds: list[np.ndarray] = []
    names: tuple[str, ...] = ()
    warnings.simplefilter("ignore")
    for r in range(args.replications):
        design = build_design(simulate_responses(spec, seed=10_000 + r))
        names = design.names
        cond = np.zeros(len(names))
        marg = np.zeros(len(names))
        for j, dim in enumerate(design.dims):
            lc = logit(design.dim_chance[dim])
            cond[j] = logit(spec.probabilities[dim]) - lc
            marg[j] = logit(marginal_rate(spec.probabilities[dim], spec.participant_sd)) - lc
        for m in models:
            t = time.perf_counter()
            if m == "mixed":
                fit = fit_mixed(design)
                est, se, truth = fit.params, fit.bse, cond
                sds.append(fit.sd)
            elif m == "gee":
                g = fit_gee(design)
                est, se, truth = np.asarray(g.params), np.asarray(g.bse), marg
            else:
                est, se = vb_fit(design)
                truth = cond
            seconds[m] += time.perf_counter() - t
            hits[m].append(np.abs(est - truth) <= 1.959964 * se)
    n = args.replications
    print(f"{n} replications: {args.participants} participants x {args.trials} test trials, "
          f"participant sd {args.sd}, {len(spec.probabilities)} dimensions, {len(spec.bases)} bases")
    print(f"mixed model: mean estimated sd(participant) {np.mean([s[0] for s in sds]):.3f}, "
          f"sd(base) {np.mean([s[1] for s in sds]):.3f} (truth {args.sd}, 0)")
    for m in models:
        h = np.array(hits[m])
        dims = h[:, : sum(nm.startswith("dimension[") for nm in names)]
        lo, hi = wilson(int(dims.sum()), dims.size)
        print(f"\n{m}: {seconds[m] / n:.3f} s per fit; dimension terms pooled {dims.mean():.3f} "
              f"(Wilson 95 % {lo:.3f}-{hi:.3f}, {dims.size} intervals, correlated within a replication); "
              f"all terms {h.mean():.3f}")
        for j, nm in enumerate(names):
            lo, hi = wilson(int(h[:, j].sum()), n)
            print(f"  {nm:<22} {h[:, j].mean():.3f}  ({lo:.3f}-{hi:.3f})")


if __name__ == "__main__":
    main()
