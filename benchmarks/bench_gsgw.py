"""Benchmark (b): the global GSGW descriptor, fast form g = K^T c against the dense g = S a.

At m ~ 20k vertices (the real capitate of ../shared/data/meshes when present, else a
20,000-vertex sphere) and R = 30 (p = 495), k = 31, this times, in the same process,

- ``fast``: ``GSGWTransformer().transform([spectrum])`` -- ``c = (a^3) @ Phi^2`` then
  ``K^T c``, never building the p x m matrix ``S`` (kernel matrix included);
- ``dense (BLAS)``: the best dense form, ``S = (Phi^2 @ K)^T * a^2`` in one matrix
  product, then ``S @ a``;
- ``dense (row loop)``: ``S`` built row by row from the paper's formula,
  ``W(t, .) = a^2 * (Phi^2 @ g(t lambda))`` with ``Phi^2`` recomputed per row, as a
  straightforward implementation does;

checks that all three agree to 1e-10, and prints the medians over ``--repeat`` calls
(the row loop: half as many) and the ratios dense / fast. A full run exits with status 1
when the fast form is less than ``--min-ratio`` (50, the GSGW issue's target) times faster
than the *best* dense form.

Usage::

    python benchmarks/bench_gsgw.py           # capitate (or 20k sphere), 7 repeats
    python benchmarks/bench_gsgw.py --quick   # 5,000-vertex sphere, 3 repeats, no target

Results: ``benchmarks/results/bench_gsgw.{json,md}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import (
    RESULTS,
    SHARED_MESHES,
    machine_info,
    machine_markdown,
    markdown_table,
    median,
    ratio,
    time_summary,
    timed,
    write_results,
)
from threadpoolctl import threadpool_limits

from sklearn_gsgw.datasets import make_sphere
from sklearn_gsgw.descriptors import GSGWTransformer
from sklearn_gsgw.descriptors.kernels import gsgw_kernel_matrix
from sklearn_gsgw.io import load_mesh
from sklearn_gsgw.spectrum import compute_spectrum

CAPITATE = SHARED_MESHES / "ControlSample1_R_Capitate_Mesh.vtk"
RESOLUTION = 30


def dense_blas(spectrum):
    K = gsgw_kernel_matrix(spectrum.eigenvalues, RESOLUTION)
    a = spectrum.vertex_areas
    S = (np.square(spectrum.eigenvectors) @ K).T * a**2  # (p, m)
    return S @ a


def dense_row_loop(spectrum):
    lam, phi, a = spectrum.eigenvalues, spectrum.eigenvectors, spectrum.vertex_areas
    lam_min = lam[-1] / 20
    h = np.exp(-1) * np.exp(-((lam / (0.6 * lam_min)) ** 4))
    rows = []
    for level in range(1, RESOLUTION + 1):
        for t in np.geomspace(2 / lam_min, 2 / lam[-1], level):
            rows.append(a**2 * (phi**2 @ (t * lam * np.exp(-t * lam))))
        rows.append(a**2 * (phi**2 @ h))
    return np.array(rows) @ a


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5,000-vertex sphere, 3 repeats")
    parser.add_argument("--repeat", type=int, help="calls per form (median kept; 7, quick 3)")
    parser.add_argument("--min-ratio", type=float, default=50.0)
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    repeat = args.repeat or (3 if args.quick else 7)
    if args.quick:
        mesh = make_sphere(5_000)
    elif CAPITATE.is_file():
        mesh = load_mesh(CAPITATE)
    else:
        print(f"{CAPITATE} is absent: using a 20,000-vertex sphere")
        mesh = make_sphere(20_000)
    info = machine_info()
    spectrum = compute_spectrum(mesh, 31)
    gsgw = GSGWTransformer(resolution=RESOLUTION).fit([spectrum])
    forms = {
        "fast K^T c": (lambda: gsgw.transform([spectrum])[0], repeat),
        "dense S a (BLAS)": (lambda: dense_blas(spectrum), repeat),
        "dense S a (row loop)": (lambda: dense_row_loop(spectrum), max(1, repeat // 2)),
    }
    times, values = {}, {}
    with threadpool_limits(args.threads):
        for name, (func, n) in forms.items():
            times[name], values[name] = timed(func, n)
    fast = "fast K^T c"
    errors = {name: float(np.max(np.abs(values[fast] - value)) / np.max(np.abs(value)))
              for name, value in values.items()}
    for name, error in errors.items():
        assert error < 1e-10, f"fast form differs from {name}: {error:.2e}"
    medians = {name: median(t) for name, t in times.items()}
    best_dense = min(medians["dense S a (BLAS)"], medians["dense S a (row loop)"])
    target = best_dense / medians[fast]
    rows = [[name, len(times[name]), f"{medians[name] * 1e3:.2f}",
             f"{ratio(medians[name], medians[fast]):.1f}x", f"{errors[name]:.1e}"]
            for name in forms]
    text = (f"## (b) global GSGW: fast form against the dense S a\n\n{machine_markdown(info)}\n"
            f"Mesh {mesh.name}: m = {spectrum.n_vertices:,}, k = {spectrum.n_eigs}, "
            f"R = {RESOLUTION} (p = {len(values[fast])}), {args.threads} BLAS thread(s). Median "
            "wall milliseconds over the calls; ratio = form / fast form, same process.\n\n"
            + markdown_table(["form", "calls", "median ms", "ratio to fast", "max rel. diff"],
                             rows)
            + f"\nFast form {target:.0f}x faster than the best dense form (target >= "
              f"{args.min_ratio:g}x).\n")
    print(text)
    write_results(args.out, "bench_gsgw",
                  {"machine": info, "mesh": mesh.name, "n_vertices": spectrum.n_vertices,
                   "k": spectrum.n_eigs, "threads": args.threads, "resolution": RESOLUTION,
                   "times": {name: time_summary(t) for name, t in times.items()},
                   "ratios_to_fast": {name: ratio(medians[name], medians[fast])
                                      for name in forms},
                   "max_rel_diff": errors, "best_dense_over_fast": target}, text)
    return 0 if args.quick or target >= args.min_ratio else 1


if __name__ == "__main__":
    raise SystemExit(main())
