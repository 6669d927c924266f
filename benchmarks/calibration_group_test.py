"""Calibration and power of GroupShapeTest (a validation script).

Part 1, the paper's setting (no covariates).

Null: ``--datasets`` (default 2,000) data sets of n = 20 shapes in two groups of 10, each
shape a 495-dimensional descriptor (the GSGW signature's length) of correlated Gaussian
features -- an AR(1) correlation of 0.9 along the feature index, as adjacent wavelet scales
are, times feature scales decaying from 1 to 0.1 -- reduced by PCA(18) and tested with
Wilks' lambda and ``--permutations`` (default 1,000) label permutations. With two groups
all four statistics are monotone functions of one another (s = 1), so Wilks stands for all.
The rejection rates at alpha = 0.05 of the MANOVA p and of the permutation p must lie in
[0.035, 0.065] (a binomial 95% interval around 0.05 at 2,000 data sets is about +-0.0096).

Power: group 2 is shifted by ``delta`` feature standard deviations in 5 of the 495
features, for several ``delta``, ``--power-datasets`` data sets each, with PCA(18) (the
paper's choice: only n - g - p + 1 = 1 denominator degree of freedom for Wilks' F, hence
little power) and with fewer components for comparison.

Part 2, a confounding covariate (``--covariate-datasets``, default 2,000 null data sets):
two groups of 10, a covariate correlated with the group (r = 0.6 in the population) that
shifts three shape features, no group effect after it. Rejection rates at alpha = 0.05 of
the MANCOVA F p, the Freedman-Lane permutation p and the PERMANOVA (Freedman-Lane on the
distance matrix), all of which must lie in [0.035, 0.065], printed beside three naive
schemes: the raw labels permuted with the covariate kept in the model (Draper-Stoneman),
the raw labels permuted on covariate-adjusted shapes (residuals of shape ~ covariate), and
the covariate ignored. The same schemes are run on a second null model with skewed errors
and a covariate outlier (a leverage point), the case in which Anderson & Legendre (1999)
found permutations of raw data inexact.

A validation of the statistics, not a timing: there is no baseline ratio here.

Run: ``python benchmarks/calibration_group_test.py [--datasets 2000] [--permutations 1000]``
(``--quick``: 200 null data sets, 200 permutations, 50 power data sets -- a smoke run whose
rates are too noisy for the interval check). Results:
``benchmarks/results/calibration_group_test.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, machine_info, machine_markdown, markdown_table, write_results
from scipy.signal import lfilter
from sklearn.decomposition import PCA

from sklearn_gsgw.stats import GroupShapeTest, draw_permutations

N_PER_GROUP, N_FEATURES, N_COMPONENTS, RHO = 10, 495, 18, 0.9
SHIFTED_FEATURES = np.array([40, 41, 42, 200, 201])
ALPHA = 0.05
SCALES = np.geomspace(1.0, 0.1, N_FEATURES)  # feature standard deviations


def correlated_features(rng, n_samples):
    """AR(1) along the feature index (unit variance), times decaying feature scales."""
    noise = rng.standard_normal((n_samples, N_FEATURES))
    noise[:, 1:] *= np.sqrt(1 - RHO**2)
    ar = lfilter([1.0], [1.0, -RHO], noise, axis=1)
    return ar * SCALES


def one_dataset(rng, delta, n_permutations, n_components=N_COMPONENTS):
    y = np.repeat([0, 1], N_PER_GROUP)
    X = correlated_features(rng, 2 * N_PER_GROUP)
    X[np.ix_(y == 1, SHIFTED_FEATURES)] += delta * SCALES[SHIFTED_FEATURES]
    scores = PCA(n_components=n_components).fit_transform(X)
    test = GroupShapeTest(statistic="wilks", n_permutations=n_permutations,
                          random_state=rng.integers(2**31)).fit(scores, y)
    return test.pvalue_, test.permutation_pvalue_


def rejection_rates(n_datasets, delta, n_permutations, seed, n_components=N_COMPONENTS):
    rng = np.random.default_rng(seed)
    p = np.array([one_dataset(rng, delta, n_permutations, n_components)
                  for _ in range(n_datasets)])
    return (p <= ALPHA).mean(axis=0)


COVARIATE_LOADINGS = np.array([2.0, 1.2, 0.6])
SCHEMES = ["MANCOVA F", "Freedman-Lane", "PERMANOVA (Freedman-Lane)",
           "naive: labels permuted, covariate in the model",
           "naive: labels permuted on covariate-adjusted shapes",
           "naive: covariate ignored"]


def confounded_null(rng, model):
    """Group and covariate correlated (r = 0.6); the shapes depend on the covariate only."""
    y = np.repeat([0, 1], N_PER_GROUP)
    covariate = 0.75 * (2 * y - 1) + rng.standard_normal(len(y))
    errors = rng.standard_normal((len(y), len(COVARIATE_LOADINGS)))
    if model == "skewed errors, covariate outlier":
        covariate[rng.integers(len(y))] += 6.0
        errors = rng.exponential(size=errors.shape) ** 2
    return np.outer(covariate, COVARIATE_LOADINGS) + errors, y, covariate


def labels_permuted_with_covariate(X, y, covariate, statistic, permutations):
    """Permutation p of Wilks' lambda of the group after the covariate, raw labels permuted.

    Two groups: with ``Q_0`` an orthonormal basis of ``[1, covariate]``, ``U`` one of the
    residuals ``(I - H_0) X`` and ``r`` the permuted group dummy minus its projection on
    ``Q_0``, ``Wilks = 1 - |r^T U|^2 / |r|^2`` (the covariate and shapes stay paired).
    """
    Q0 = np.linalg.qr(np.column_stack([np.ones(len(y)), covariate]))[0]
    U = np.linalg.svd(X - Q0 @ (Q0.T @ X), full_matrices=False)[0]
    dummies = (y[permutations] == 1).astype(np.float64)
    r = dummies - (dummies @ Q0) @ Q0.T
    null = 1.0 - np.sum((r @ U) ** 2, axis=1) / np.sum(r * r, axis=1)
    return (1 + np.count_nonzero(null <= statistic * (1 + 1e-9))) / (1 + len(permutations))


def adjusted_then_permuted(X, y, covariate, n_permutations, seed):
    design = np.column_stack([np.ones(len(y)), covariate])
    residuals = X - design @ np.linalg.lstsq(design, X, rcond=None)[0]
    return GroupShapeTest(n_permutations=n_permutations, random_state=seed).fit(
        residuals, y).permutation_pvalue_


def covariate_rejection_rates(n_datasets, n_permutations, model, seed):
    rng = np.random.default_rng(seed)
    p = np.full((n_datasets, len(SCHEMES)), np.nan)
    for i in range(n_datasets):
        X, y, covariate = confounded_null(rng, model)
        s = int(rng.integers(2**31))
        test = GroupShapeTest(n_permutations=n_permutations, random_state=s).fit(
            X, y, covariates=covariate)
        permanova = GroupShapeTest(test="permanova", n_permutations=n_permutations,
                                   random_state=s).fit(X, y, covariates=covariate)
        p[i, :3] = test.pvalue_, test.permutation_pvalue_, permanova.pvalue_
        p[i, 3] = labels_permuted_with_covariate(
            X, y, covariate, test.statistic_, draw_permutations(len(y), n_permutations, s))
        p[i, 4] = adjusted_then_permuted(X, y, covariate, n_permutations, s)
        p[i, 5] = GroupShapeTest(n_permutations=n_permutations, random_state=s).fit(
            X, y).permutation_pvalue_
    return (p <= ALPHA).mean(axis=0), np.full(len(SCHEMES), n_datasets)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small smoke run (noisy rates)")
    parser.add_argument("--datasets", type=int)
    parser.add_argument("--permutations", type=int)
    parser.add_argument("--power-datasets", type=int)
    parser.add_argument("--deltas", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0])
    parser.add_argument("--power-components", type=int, nargs="+", default=[18, 5])
    parser.add_argument("--covariate-datasets", type=int,
                        help="null data sets with a confounding covariate (2,000; quick 200)")
    parser.add_argument("--covariate-permutations", type=int, default=199)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    n_null = args.datasets or (200 if args.quick else 2000)
    n_perm = args.permutations or (200 if args.quick else 1000)
    n_power = args.power_datasets or (50 if args.quick else 500)

    start = time.perf_counter()
    manova, permutation = rejection_rates(n_null, 0.0, n_perm, seed=0)
    elapsed = time.perf_counter() - start
    ok = all(0.035 <= r <= 0.065 for r in (manova, permutation))
    print(f"null: {n_null} data sets, n = 2 x {N_PER_GROUP}, {N_FEATURES} correlated "
          f"features -> PCA({N_COMPONENTS}), Wilks, {n_perm} permutations ({elapsed:.1f} s)")
    print(f"  rejection rate at alpha = {ALPHA}: MANOVA p {manova:.4f}, permutation p "
          f"{permutation:.4f}   [0.035, 0.065]: {'OK' if ok else 'FAILED'}")
    rows = [["null", f"PCA({N_COMPONENTS})", "0", n_null, f"{manova:.4f}", f"{permutation:.4f}"]]
    power = []
    for k in args.power_components:
        for i, delta in enumerate(args.deltas, start=1):
            p_manova, p_perm = rejection_rates(n_power, delta, n_perm, seed=i, n_components=k)
            power.append({"components": k, "delta": delta, "manova": float(p_manova),
                          "permutation": float(p_perm)})
            rows.append(["power", f"PCA({k})", f"{delta:g}", n_power, f"{p_manova:.3f}",
                         f"{p_perm:.3f}"])
    n_cov = args.covariate_datasets or (200 if args.quick else 2000)
    covariate_rows, covariate_payload, covariate_ok = [], {}, True
    for k, model in enumerate(["Gaussian errors", "skewed errors, covariate outlier"]):
        start = time.perf_counter()
        rates, counts = covariate_rejection_rates(n_cov, args.covariate_permutations, model,
                                                  seed=100 + k)
        elapsed = time.perf_counter() - start
        print(f"covariate null, {model}: {n_cov} data sets ({elapsed:.1f} s)")
        for scheme, rate, count in zip(SCHEMES, rates, counts, strict=True):
            print(f"  {scheme}: {rate:.4f} ({count} data sets)")
            covariate_rows.append([model, scheme, int(count), f"{rate:.4f}"])
        if model == "Gaussian errors":
            covariate_ok = all(0.035 <= r <= 0.065 for r in rates[:3])
        covariate_payload[model] = {scheme: {"rate": float(r), "datasets": int(c)}
                                    for scheme, r, c in zip(SCHEMES, rates, counts,
                                                            strict=True)}
    info = machine_info()
    text = ("## Calibration and power of GroupShapeTest\n\n" + machine_markdown(info)
            + f"\nRejection rates at alpha = {ALPHA}, Wilks, {n_perm} permutations; group 2 "
            f"shifted by delta SDs in {len(SHIFTED_FEATURES)} of {N_FEATURES} features. Null "
            f"rates must lie in [0.035, 0.065]: {'OK' if ok else 'FAILED'}"
            f"{' (quick run: too few data sets for the check)' if args.quick else ''}.\n\n"
            + markdown_table(["case", "reduction", "delta", "data sets", "MANOVA p",
                              "permutation p"], rows))
    text += (f"\n\n### A covariate correlated with the group (r = 0.6) that affects the shapes"
             f"\n\nNull data sets, two groups of {N_PER_GROUP}, three shape features, "
             f"{args.covariate_permutations} permutations; rejection rate at alpha = "
             f"{ALPHA}. The first three rows of the Gaussian model must lie in [0.035, 0.065]: "
             f"{'OK' if covariate_ok else 'FAILED'}"
             f"{' (quick run: too few data sets for the check)' if args.quick else ''}.\n\n"
             + markdown_table(["null model", "scheme", "data sets", "rejection rate"],
                              covariate_rows))
    print("\n" + text)
    write_results(args.out, "calibration_group_test",
                  {"machine": info, "datasets": n_null, "permutations": n_perm,
                   "power_datasets": n_power, "null": {"manova": float(manova),
                                                       "permutation": float(permutation)},
                   "null_ok": ok, "power": power, "null_seconds": elapsed,
                   "covariate": {"datasets": n_cov,
                                 "permutations": args.covariate_permutations,
                                 "rates": covariate_payload, "ok": covariate_ok}}, text)


if __name__ == "__main__":
    main()
