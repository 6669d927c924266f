"""Benchmark (c): the vectorized permutation tests against their reference implementations.

(c1) MANOVA. Setting of the acceptance criterion: n = 20 shapes in two groups of 10, p = 18
PCA scores, 10,000 label permutations (target: <= 0.1 s). Timed in the same process:

- ``engine``: ``permuted_statistics`` (draw the permutations and all four statistics);
- ``GroupShapeTest.fit``: the estimator (engine, statsmodels table, checks);
- the baseline, ``MANOVA(endog, exog).mv_test()`` refitted per permutation (the array
  interface, the fastest statsmodels path), and for reference
  ``MANOVA.from_formula(...).mv_test()``. Both are timed on ``--baseline`` permutations
  (default 200; the formula loop on a quarter of them) and extrapolated linearly to
  ``--permutations``, which is exact up to timing noise since every refit does the same work.

Medians over ``--repeats`` calls (the baselines: over ``--repeats`` passes of their
permutation batch); ratios = baseline / engine. The engine's Wilks lambdas are checked
against statsmodels' on the baseline permutations.

(c2) MANCOVA with one covariate (the first 17 PCA scores, so that p <= n - 1 - g):
``GroupShapeTest.fit(X, y, covariates=age)`` with 10,000
Freedman-Lane permutations against refitting statsmodels' ``MANOVA`` on ``Y* = fitted +
permuted residuals`` per permutation (extrapolated from ``--baseline`` permutations).

(c3) PERMANOVA: ``GroupShapeTest(test="permanova")`` with 10,000 permutations at n = 20 and
n = 200 (two equal groups, 495 features, Euclidean distances) against scikit-bio's
``permanova`` on the same distance matrix with 10,000 permutations (measured, not
extrapolated); pseudo-F compared, p-values printed side by side.

Usage::

    python benchmarks/bench_permutation.py           # 10,000 permutations, 7 repeats
    python benchmarks/bench_permutation.py --quick   # 1,000 permutations, baseline on 20

Results: ``benchmarks/results/bench_permutation.{json,md}``.
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
from _common import (
    RESULTS,
    machine_info,
    machine_markdown,
    markdown_table,
    median,
    time_summary,
    timed,
    write_results,
)
from sklearn.decomposition import PCA
from statsmodels.multivariate.manova import MANOVA
from threadpoolctl import threadpool_limits

from sklearn_gsgw.stats import GroupShapeTest, draw_permutations, permuted_statistics

PERMANOVA_SIZES = (20, 200)


def statsmodels_loop(X, y, permutations):
    exog_of = lambda labels: np.column_stack([np.ones(len(labels)), labels == 1]).astype(float)  # noqa: E731
    contrast = np.array([[0.0, 1.0]])
    return np.array([
        MANOVA(X, exog_of(y[perm])).mv_test([("group", contrast)])
        .results["group"]["stat"].loc["Wilks' lambda", "Value"]
        for perm in permutations
    ], dtype=float)


def formula_loop(X, y, permutations):
    names = [f"x{i}" for i in range(X.shape[1])]
    frame = pd.DataFrame(X, columns=names)
    formula = " + ".join(names) + " ~ C(group)"
    for perm in permutations:
        MANOVA.from_formula(formula, data=frame.assign(group=y[perm])).mv_test()


def freedman_lane_loop(X, y, age, permutations):
    """statsmodels refit per Freedman-Lane permutation (design rows permuted by ``perm``)."""
    reduced = np.column_stack([np.ones(len(y)), age])
    fitted = reduced @ np.linalg.lstsq(reduced, X, rcond=None)[0]
    residuals = X - fitted
    full = np.column_stack([reduced, y == 1]).astype(float)
    contrast = np.array([[0.0, 0.0, 1.0]])
    return np.array([
        MANOVA(fitted + residuals[np.argsort(perm)], full).mv_test([("group", contrast)])
        .results["group"]["stat"].loc["Wilks' lambda", "Value"]
        for perm in permutations
    ], dtype=float)


def mancova_rows(X, y, B, n_base, repeats):
    age = X[:, 0] + np.random.default_rng(3).standard_normal(len(y))
    fit = lambda: GroupShapeTest(n_permutations=B, random_state=0).fit(X, y, covariates=age)  # noqa: E731
    ours, test = timed(fit, repeats)
    perms = draw_permutations(len(y), n_base, 0)
    loop, slow = timed(lambda: freedman_lane_loop(X, y, age, perms), repeats)
    fast = permuted_statistics(X, y, perms, covariates=age)["wilks"].to_numpy()
    per_permutation = median(loop) / n_base
    return ours, loop, float(np.max(np.abs(fast / slow - 1))), per_permutation * B


def _permanova_fit(X, y, B, metric):
    return GroupShapeTest(test="permanova", metric=metric, n_permutations=B,
                          random_state=0).fit(X, y)


def permanova_rows(B, repeats):
    from scipy.spatial.distance import pdist, squareform
    try:
        from skbio.stats.distance import DistanceMatrix, permanova
    except ImportError:
        print("scikit-bio is not installed: (c3) PERMANOVA skipped (pip install scikit-bio)")
        return [], {}
    rng = np.random.default_rng(1)
    rows, payload = [], {}
    for n in PERMANOVA_SIZES:
        X = rng.standard_normal((n, 495))
        y = np.repeat([0, 1], n // 2)
        X[y == 1, :20] += 0.3
        D = squareform(pdist(X))
        matrix = DistanceMatrix(D)
        ours, test = timed(partial(_permanova_fit, D, y, B, "precomputed"), repeats)
        raw, _ = timed(partial(_permanova_fit, X, y, B, "euclidean"), repeats)
        theirs, reference = timed(partial(permanova, matrix, y, permutations=B, seed=0),
                                  max(1, repeats // 2))
        rel = abs(test.statistic_ / reference["test statistic"] - 1)
        rows.append([str(n), f"{median(ours):.3f}", f"{median(raw):.3f}", f"{median(theirs):.3f}",
                     f"{median(theirs) / median(ours):,.1f}x", f"{rel:.1e}",
                     f"{test.pvalue_:.4f} / {reference['p-value']:.4f}"])
        payload[str(n)] = {"ours_precomputed": time_summary(ours), "ours_from_X": time_summary(raw),
                           "skbio": time_summary(theirs), "ratio": median(theirs) / median(ours),
                           "pseudo_f_rel_diff": rel, "p_ours": test.pvalue_,
                           "p_skbio": float(reference["p-value"])}
    return rows, payload


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="1,000 permutations, baselines on 20, 3 repeats")
    parser.add_argument("--permutations", type=int, help="permutations (10,000; quick 1,000)")
    parser.add_argument("--baseline", type=int, help="permutations refitted (200; quick 20)")
    parser.add_argument("--repeats", type=int, help="repeats (median kept; 7, quick 3)")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    B = args.permutations or (1_000 if args.quick else 10_000)
    n_base = args.baseline or (20 if args.quick else 200)
    repeats = args.repeats or (3 if args.quick else 7)
    n_formula = max(1, n_base // 4)
    info = machine_info()

    rng = np.random.default_rng(0)
    n, p = 20, 18
    # the paper's setting: PCA(18) scores of 495 correlated descriptor features
    features = rng.standard_normal((n, 495)) @ (np.eye(495) + 0.2 * rng.standard_normal((495, 495)))
    X = PCA(n_components=p).fit_transform(features)
    y = np.repeat([0, 1], n // 2)
    perms = draw_permutations(n, n_base, 1)

    with threadpool_limits(args.threads):
        engine, _ = timed(lambda: permuted_statistics(X, y, draw_permutations(n, B, 0)), repeats)
        estimator, _ = timed(
            lambda: GroupShapeTest(n_permutations=B, random_state=0).fit(X, y), repeats)
        loop, slow = timed(lambda: statsmodels_loop(X, y, perms), repeats)
        formula, _ = timed(lambda: formula_loop(X, y, perms[:n_formula]), repeats)
        fast = permuted_statistics(X, y, perms)["wilks"].to_numpy()
    max_rel_err = float(np.max(np.abs(fast / slow - 1)))
    with threadpool_limits(args.threads):
        fl, fl_loop, fl_err, fl_total = mancova_rows(X[:, :p - 1], y, B, n_base, repeats)
        permanova_table, permanova_payload = permanova_rows(B, repeats)

    per_perm = {"statsmodels MANOVA(endog, exog) loop": [t / n_base for t in loop],
                "statsmodels from_formula loop": [t / n_formula for t in formula]}
    totals = {"vectorized engine (draw + four statistics)": median(engine),
              "GroupShapeTest.fit (+ F table, checks)": median(estimator)}
    totals |= {name: median(t) * B for name, t in per_perm.items()}
    base = median(engine)
    verdict = ("met" if base <= 0.1 else "MISSED") if B == 10_000 else "not tested at this B"
    rows = [[name, f"{seconds:.3f}", f"{seconds / base:,.1f}x",
             "measured" if name in list(totals)[:2] else
             f"extrapolated from {n_base if 'exog' in name else n_formula}"]
            for name, seconds in totals.items()]
    text = (f"## (c) permutation test against the statsmodels refit loop\n\n"
            f"{machine_markdown(info)}\n"
            f"n = {n}, p = {p}, two groups of {n // 2}, {B:,} permutations, {args.threads} "
            f"BLAS thread(s); median seconds over {repeats} repeats; ratio = time / engine "
            f"time (same process). Target: engine <= 0.1 s for 10,000 permutations "
            f"({verdict}). Engine vs "
            f"statsmodels Wilks lambda on {n_base} permutations: max relative difference "
            f"{max_rel_err:.1e}.\n\n"
            + markdown_table([f"method ({B:,} permutations)", "seconds", "ratio to engine",
                              "how"], rows))
    text += (f"\n\n## (c2) MANCOVA, Freedman-Lane permutations\n\n"
             f"One covariate, {B:,} permutations: GroupShapeTest.fit {median(fl):.3f} s; "
             f"statsmodels refit on Y* {fl_total:.3f} s (extrapolated from {n_base}), ratio "
             f"{fl_total / median(fl):,.0f}x. Wilks lambda vs statsmodels: max relative "
             f"difference {fl_err:.1e}.\n")
    if permanova_table:
        text += (f"\n## (c3) PERMANOVA against scikit-bio's permanova\n\n"
                 f"Two equal groups, 495 features, Euclidean distances, {B:,} permutations "
                 f"each; median seconds; ratio = scikit-bio / ours (precomputed distances, "
                 f"same run).\n\n"
                 + markdown_table(["n", "ours (precomputed D)", "ours (from X)",
                                   "scikit-bio permanova", "ratio", "pseudo-F rel. diff",
                                   "p ours / scikit-bio"], permanova_table))
    print(text)
    write_results(args.out, "bench_permutation",
                  {"machine": info, "n": n, "p": p, "permutations": B, "baseline": n_base,
                   "threads": args.threads, "engine": time_summary(engine),
                   "estimator": time_summary(estimator),
                   "baseline_per_permutation": {k: time_summary(v) for k, v in per_perm.items()},
                   "totals_s": totals, "ratios_to_engine": {k: v / base for k, v in totals.items()},
                   "max_rel_diff_wilks": max_rel_err,
                   "mancova": {"fit": time_summary(fl), "loop": time_summary(fl_loop),
                               "loop_extrapolated_s": fl_total, "max_rel_diff_wilks": fl_err},
                   "permanova": permanova_payload}, text)


if __name__ == "__main__":
    main()
