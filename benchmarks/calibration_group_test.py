"""Calibration and power of GroupShapeTest in the paper's setting (a validation script).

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

from sklearn_gsgw.stats import GroupShapeTest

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
    test = GroupShapeTest("wilks", n_permutations=n_permutations,
                          random_state=rng.integers(2**31)).fit(scores, y)
    return test.pvalue_, test.permutation_pvalue_


def rejection_rates(n_datasets, delta, n_permutations, seed, n_components=N_COMPONENTS):
    rng = np.random.default_rng(seed)
    p = np.array([one_dataset(rng, delta, n_permutations, n_components)
                  for _ in range(n_datasets)])
    return (p <= ALPHA).mean(axis=0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small smoke run (noisy rates)")
    parser.add_argument("--datasets", type=int)
    parser.add_argument("--permutations", type=int)
    parser.add_argument("--power-datasets", type=int)
    parser.add_argument("--deltas", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.0])
    parser.add_argument("--power-components", type=int, nargs="+", default=[18, 5])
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
    info = machine_info()
    text = ("## Calibration and power of GroupShapeTest\n\n" + machine_markdown(info)
            + f"\nRejection rates at alpha = {ALPHA}, Wilks, {n_perm} permutations; group 2 "
            f"shifted by delta SDs in {len(SHIFTED_FEATURES)} of {N_FEATURES} features. Null "
            f"rates must lie in [0.035, 0.065]: {'OK' if ok else 'FAILED'}"
            f"{' (quick run: too few data sets for the check)' if args.quick else ''}.\n\n"
            + markdown_table(["case", "reduction", "delta", "data sets", "MANOVA p",
                              "permutation p"], rows))
    print("\n" + text)
    write_results(args.out, "calibration_group_test",
                  {"machine": info, "datasets": n_null, "permutations": n_perm,
                   "power_datasets": n_power, "null": {"manova": float(manova),
                                                       "permutation": float(permutation)},
                   "null_ok": ok, "power": power, "null_seconds": elapsed}, text)


if __name__ == "__main__":
    main()
