"""Benchmark (f): a scale sweep up to 1,000,000 vertices at k = 100, time and peak memory.

For each vertex count ``n`` (default 10k, 30k, 100k, 300k, 1M) a fresh subprocess builds
``sklearn_gsgw.datasets.make_sphere(n)`` (exactly ``n`` vertices), the operators
``W, a = laplace_beltrami_operators(mesh)`` and the first ``k`` eigenpairs, and records the
wall and CPU time of each stage and the process's peak resident memory (``ru_maxrss``,
cumulative) after each stage. Two solvers:

- ``ours``: :func:`sklearn_gsgw.solvers.solve_eigenpairs` (the solver of ``LBOSpectrum``;
  CHOLMOD through cholespy when installed, block Krylov, verified eigenpairs);
- ``eigsh``: the baseline ``eigsh(W, k, M=A, sigma=-1e-6, which="LM")`` (SuperLU, ARPACK),
  up to ``--baseline-max`` vertices (300,000 by default: at 1M it needs many minutes),
  so the sweep has same-run ratios where both finish.

Sizes up to ``--repeat-max`` vertices (100,000) run ``--repeat`` times (3) with the methods
alternating and the table gives medians; larger sizes run once (their time is minutes, and
the peak memory does not depend on the round). BLAS, OpenMP and CHOLMOD use one thread
(``--threads`` changes it). The issue's target is 1M vertices at k = 100 within 8 GB peak
memory on 2 cores; the table says whether the 1M run met it.

A log-log plot of time and peak RSS against ``n`` goes to ``benchmarks/results/
bench_scale.png``; a full run (not ``--quick``) also copies it to ``benchmarks/
scale_sweep.png``, the figure of ``benchmarks/README.md``.

Usage::

    python benchmarks/bench_scale.py                 # 10k ... 1M, k = 100
    python benchmarks/bench_scale.py --quick         # 2k, 5k, 10k at k = 31, once
    python benchmarks/bench_scale.py --sizes 1000000 --baseline-max 0   # only the 1M case

Results: ``benchmarks/results/bench_scale.{json,md,png}``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from _common import (
    REPO,
    RESULTS,
    machine_info,
    machine_markdown,
    markdown_table,
    median,
    peak_rss_mb,
    ratio,
    run_worker,
    seconds,
    write_results,
)

SIZES = (10_000, 30_000, 100_000, 300_000, 1_000_000)
QUICK_SIZES = (2_000, 5_000, 10_000)
STAGES = ("mesh", "operators", "solve")
TARGET_GB = 8.0


def worker(n: int, k: int, method: str) -> dict:
    """Build, assemble and solve one sphere in this (fresh) process, stage by stage."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from sklearn_gsgw.datasets import make_sphere
    from sklearn_gsgw.solvers import solve_eigenpairs
    from sklearn_gsgw.spectrum import laplace_beltrami_operators

    record = {"n_vertices": n, "k": k, "method": method, "rss_start_mb": peak_rss_mb()}

    def stage(name, func):
        wall, cpu = time.perf_counter(), time.process_time()
        result = func()
        record[f"{name}_wall_s"] = time.perf_counter() - wall
        record[f"{name}_cpu_s"] = time.process_time() - cpu
        record[f"rss_after_{name}_mb"] = peak_rss_mb()
        return result

    mesh = stage("mesh", lambda: make_sphere(n))
    W, a = stage("operators", lambda: laplace_beltrami_operators(mesh))
    if method == "ours":
        result = stage("solve", lambda: solve_eigenpairs(W, a, k, name=mesh.name))
        values, record["detail"] = result.eigenvalues, result.method
        record["max_residual"] = float(np.max(result.residuals))
    else:
        v0 = np.random.default_rng(0).standard_normal(n)
        values = stage("solve", lambda: np.sort(spla.eigsh(
            W.tocsc(), k, M=sp.diags(a).tocsc(), sigma=-1e-6, which="LM", v0=v0)[0]))
        record["detail"] = "splu+arpack"
    record["n_faces"] = int(mesh.n_faces)
    record["total_wall_s"] = sum(record[f"{s}_wall_s"] for s in STAGES)
    record["peak_rss_mb"] = peak_rss_mb()
    record["eigenvalues"] = [float(v) for v in values]
    return record


def summarize(runs: list[dict]) -> list[dict]:
    rows = []
    for n in dict.fromkeys(r["n_vertices"] for r in runs):
        row = {"n_vertices": n}
        for method in ("ours", "eigsh"):
            case = [r for r in runs if r["n_vertices"] == n and r["method"] == method]
            if not case:
                continue
            row[f"{method}_repeats"] = len(case)
            for field in [f"{s}_{c}_s" for s in STAGES for c in ("wall", "cpu")] + [
                    "total_wall_s"]:
                row[f"{method}_{field}"] = median([r[field] for r in case])
            row[f"{method}_raw_solve_wall_s"] = [r["solve_wall_s"] for r in case]
            row[f"{method}_peak_rss_mb"] = max(r["peak_rss_mb"] for r in case)
            row[f"{method}_rss_after_operators_mb"] = max(r["rss_after_operators_mb"]
                                                          for r in case)
            row[f"{method}_detail"] = case[0]["detail"]
            row[f"{method}_eigenvalues"] = case[0]["eigenvalues"]
        if "eigsh_solve_wall_s" in row:
            row["speedup_solve_wall"] = ratio(row["eigsh_solve_wall_s"], row["ours_solve_wall_s"])
            row["speedup_solve_cpu"] = ratio(row["eigsh_solve_cpu_s"], row["ours_solve_cpu_s"])
            ours, base = np.array(row["ours_eigenvalues"]), np.array(row["eigsh_eigenvalues"])
            nonzero = base > 1e-8 * base.max()
            row["max_rel_diff_vs_eigsh"] = float(np.max(
                np.abs(ours[nonzero] - base[nonzero]) / base[nonzero]))
        rows.append(row)
    return rows


def markdown(rows: list[dict], info: dict, k: int, threads: int) -> str:
    def maybe(row, key, fmt):
        return format(row[key], fmt) if key in row else "--"

    table = markdown_table(
        ["vertices", "rounds", "mesh s", "operators s", "solve s", "total s",
         "peak RSS MB", "eigsh solve s", "eigsh peak RSS MB", "solve speed-up",
         "max rel. diff"],
        [[f"{r['n_vertices']:,}", r["ours_repeats"], seconds(r['ours_mesh_wall_s']),
          seconds(r['ours_operators_wall_s']), seconds(r['ours_solve_wall_s']),
          seconds(r['ours_total_wall_s']), f"{r['ours_peak_rss_mb']:,.0f}",
          seconds(r["eigsh_solve_wall_s"]) if "eigsh_solve_wall_s" in r else "--",
          maybe(r, "eigsh_peak_rss_mb", ",.0f"),
          f"{r['speedup_solve_wall']:.2f}x ({r['speedup_solve_cpu']:.2f}x)"
          if "speedup_solve_wall" in r else "--", maybe(r, "max_rel_diff_vs_eigsh", ".1e")]
         for r in rows])
    largest = rows[-1]
    verdict = ("meets" if largest["ours_peak_rss_mb"] / 1024 <= TARGET_GB else "misses")
    return (f"## (f) scale sweep at k = {k}\n\n{machine_markdown(info)}\n"
            f"`make_sphere(n)`, Voronoi mass, {threads} BLAS/OpenMP thread(s) per worker. "
            "Wall seconds per stage (medians over the rounds); solve = "
            f"`solve_eigenpairs` ({largest['ours_detail']}); peak RSS = the worker's "
            "`ru_maxrss` (mesh, operators and eigenvectors included). eigsh: the same "
            "operators through `eigsh(W, k, M=A, sigma=-1e-6)`; speed-up = eigsh solve / our "
            "solve, wall (CPU in brackets). '--': not run at that size.\n\n" + table +
            f"\nLargest case: {largest['n_vertices']:,} vertices, total "
            f"{largest['ours_total_wall_s']:.0f} s, peak RSS "
            f"{largest['ours_peak_rss_mb'] / 1024:.2f} GB: {verdict} the {TARGET_GB:.0f} GB "
            "target.\n")


def plot(rows: list[dict], path: Path, k: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_time, ax_rss) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    n = np.array([r["n_vertices"] for r in rows])
    base = [r for r in rows if "eigsh_solve_wall_s" in r]
    nb = np.array([r["n_vertices"] for r in base])
    ax_time.loglog(n, [r["ours_total_wall_s"] for r in rows], "o-", label="ours: total")
    ax_time.loglog(n, [r["ours_solve_wall_s"] for r in rows], "s--", label="ours: solve")
    ax_time.loglog(n, [r["ours_mesh_wall_s"] + r["ours_operators_wall_s"] for r in rows],
                   "^:", label="mesh + operators")
    if base:
        ax_time.loglog(nb, [r["eigsh_solve_wall_s"] for r in base], "x-",
                       label="eigsh shift-invert: solve")
    ax_time.set(xlabel="vertices", ylabel="wall time (s)", title=f"time, k = {k}")
    ax_rss.loglog(n, [r["ours_peak_rss_mb"] / 1024 for r in rows], "o-", label="ours")
    if base:
        ax_rss.loglog(nb, [r["eigsh_peak_rss_mb"] / 1024 for r in base], "x-", label="eigsh")
    ax_rss.axhline(TARGET_GB, color="grey", linestyle=":", label=f"{TARGET_GB:.0f} GB target")
    ax_rss.set(xlabel="vertices", ylabel="peak RSS (GB)", title="peak resident memory")
    for ax in (ax_time, ax_rss):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2k, 5k, 10k vertices, k=31, once")
    parser.add_argument("--sizes", type=int, nargs="+", help="vertex counts")
    parser.add_argument("--k", type=int, help="number of eigenpairs (100; quick 31)")
    parser.add_argument("--repeat", type=int, default=3, help="rounds at the smaller sizes")
    parser.add_argument("--repeat-max", type=int, default=100_000,
                        help="sizes above this run once")
    parser.add_argument("--baseline-max", type=int, default=300_000,
                        help="largest size at which the eigsh baseline runs (0: never)")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds per worker")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads per worker")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--worker", nargs=3, metavar=("N", "K", "METHOD"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        n, k, method = args.worker
        print(json.dumps(worker(int(n), int(k), method)))
        return 0
    sizes = args.sizes or (QUICK_SIZES if args.quick else SIZES)
    k = args.k or (31 if args.quick else 100)
    repeat = 1 if args.quick else args.repeat
    info = machine_info()
    runs, started = [], time.perf_counter()
    for n in sizes:
        methods = ("ours", "eigsh") if n <= args.baseline_max else ("ours",)
        for _ in range(repeat if n <= args.repeat_max else 1):
            for method in methods:
                run = run_worker(__file__, [str(n), str(k), method], args.threads, args.timeout)
                if run is None:
                    continue
                runs.append(run)
                print(f"n={n:>9,} k={k} {method:>5}: mesh {run['mesh_wall_s']:6.1f} s, "
                      f"operators {run['operators_wall_s']:6.1f} s, solve "
                      f"{run['solve_wall_s']:7.1f} s, peak RSS {run['peak_rss_mb']:7.0f} MB",
                      flush=True)
    load_after = os.getloadavg()
    rows = summarize(runs)
    text = markdown(rows, info, k, args.threads)
    text += "\nLoad average at the end: " + " / ".join(f"{x:.1f}" for x in load_after) + ".\n"
    print("\n" + text)
    write_results(args.out, "bench_scale",
                  {"machine": info, "load_average_end": load_after, "k": k,
                   "threads": args.threads,
                   "elapsed_s": time.perf_counter() - started, "rows": rows, "runs": runs},
                  text)
    png = args.out / "bench_scale.png"
    plot(rows, png, k)
    if not args.quick and args.sizes is None:
        shutil.copyfile(png, REPO / "benchmarks" / "scale_sweep.png")
        print(f"copied the plot to {REPO / 'benchmarks' / 'scale_sweep.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
