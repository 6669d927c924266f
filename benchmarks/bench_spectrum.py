"""Benchmark (a) and (e): our spectra against scipy's eigsh shift-invert, and LaPy as a peer.

Methods, each timed on the same mesh in the same run:

- ``eigsh`` (the baseline, what most code does)::

      eigsh(W, k, M=A, sigma=-1e-6, which="LM")    # SuperLU on W + 1e-6 A, ARPACK mode 3

- ``solver``: :func:`sklearn_gsgw.solvers.solve_eigenpairs` (the solver inside
  :class:`~sklearn_gsgw.LBOSpectrum`) on the same ``W = -cotmatrix`` and Voronoi ``A``
  (both built before the clock starts, as for the baseline);
- ``transform``: the whole ``LBOSpectrum(n_eigs=k).transform([mesh])`` -- mesh check,
  operator assembly, solve, verification;
- ``lapy`` (case e, when ``lapy`` is installed: ``pip install -e ".[bench]"``): LaPy's
  ShapeDNA eigen-solve, ``lapy.Solver(lapy.TriaMesh(V, F)).eigs(k)`` with its defaults
  (linear FEM stiffness and the *consistent*, non-lumped mass matrix, SuperLU, ARPACK,
  ``sigma=-0.01``); timed as assembly + eigs (comparable with ``transform``) and eigs alone.
  LaPy's operators are not ours (same cotangent stiffness, different mass matrix), so the
  table also gives the relative difference of its eigenvalues from ours: a peer reference,
  not a like-for-like check.

Every (mesh, k, method) runs in a fresh subprocess, so that its peak resident memory
(``ru_maxrss``) is its own; the methods alternate within each of ``--repeat`` rounds, and
the table gives the *median* over the rounds (the JSON keeps every round). The ratios are
medians of the baseline over medians of the method, in the same run under the same load.
Both wall-clock and CPU time (``time.process_time``) are kept: on a shared machine the CPU
time is the steadier of the two. BLAS runs single-threaded in every worker (``--threads``).

Usage::

    python benchmarks/bench_spectrum.py           # icospheres of 10,242 / 40,962 / 163,842
                                                  # vertices and every mesh in
                                                  # ../shared/data/meshes; k = 31, 100
    python benchmarks/bench_spectrum.py --quick   # 2,562 and 10,242 vertices, k = 31, once

Results: ``benchmarks/results/bench_spectrum.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _common import (
    RESULTS,
    SHARED_MESHES,
    machine_info,
    machine_markdown,
    markdown_table,
    median,
    peak_rss_mb,
    ratio,
    real_mesh_files,
    run_worker,
    write_results,
)

OURS = ("eigsh", "solver", "transform")
SPHERES = ("ico5", "ico6", "ico7")
QUICK_MESHES = ("ico4", "ico5")


def lapy_available() -> bool:
    try:
        import lapy  # noqa: F401
    except ImportError:
        return False
    return True


def load(mesh_id: str):
    from sklearn_gsgw.datasets import make_icosphere
    from sklearn_gsgw.io import load_mesh

    if mesh_id.startswith("ico"):
        return make_icosphere(int(mesh_id[3:]))
    return load_mesh(SHARED_MESHES / mesh_id)


def _solve(mesh, k: int, method: str):
    """Eigenvalues of ``method`` on ``mesh``, its timed seconds (wall, cpu) and a detail."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from sklearn_gsgw.solvers import solve_eigenpairs
    from sklearn_gsgw.spectrum import LBOSpectrum, laplace_beltrami_operators

    extra = {}
    if method in ("eigsh", "solver"):
        W, a = laplace_beltrami_operators(mesh)
    wall, cpu = time.perf_counter(), time.process_time()
    if method == "eigsh":
        v0 = np.random.default_rng(0).standard_normal(W.shape[0])
        values = np.sort(spla.eigsh(W.tocsc(), k, M=sp.diags(a).tocsc(), sigma=-1e-6,
                                    which="LM", v0=v0)[0])
        detail = "splu+arpack"
    elif method == "solver":
        result = solve_eigenpairs(W, a, k, solver="auto", name=mesh.name)
        values, detail = result.eigenvalues, result.method
    elif method == "transform":
        values = LBOSpectrum(n_eigs=k).transform([mesh])[0].eigenvalues
        detail = "LBOSpectrum.transform"
    else:
        import lapy

        solver = lapy.Solver(lapy.TriaMesh(mesh.vertices, mesh.faces))
        extra["assembly_wall_s"] = time.perf_counter() - wall
        eigs_wall, eigs_cpu = time.perf_counter(), time.process_time()
        values = solver.eigs(k=k, rng=0)[0]
        extra["eigs_wall_s"] = time.perf_counter() - eigs_wall
        extra["eigs_cpu_s"] = time.process_time() - eigs_cpu
        detail = f"lapy {lapy.__version__} Solver(lump=False).eigs"
    return values, time.perf_counter() - wall, time.process_time() - cpu, detail, extra


def worker(mesh_id: str, k: int, method: str) -> dict:
    """Time one method on one mesh in this (fresh) process."""
    mesh = load(mesh_id)
    rss_before = peak_rss_mb()
    values, wall, cpu, detail, extra = _solve(mesh, k, method)
    rss = peak_rss_mb()
    return {"mesh": mesh_id, "n_vertices": int(mesh.n_vertices), "k": k, "method": method,
            "detail": detail, "wall_s": wall, "cpu_s": cpu, "peak_rss_mb": rss,
            "peak_rss_increase_mb": rss - rss_before, **extra,
            "eigenvalues": [float(v) for v in values]}


def relative_differences(values, reference) -> np.ndarray:
    """``|values - reference| / reference`` over the non-zero reference eigenvalues."""
    values, reference = np.asarray(values), np.asarray(reference)
    nonzero = reference > 1e-8 * reference.max()
    return np.abs(values[nonzero] - reference[nonzero]) / reference[nonzero]


def _medians(case: list[dict], method: str) -> dict:
    runs = [r for r in case if r["method"] == method]
    summary = {key: median([r[key] for r in runs])
               for key in ("wall_s", "cpu_s", "eigs_wall_s", "eigs_cpu_s", "assembly_wall_s")
               if key in runs[0]}
    summary["raw_wall_s"] = [r["wall_s"] for r in runs]
    summary["raw_cpu_s"] = [r["cpu_s"] for r in runs]
    summary["peak_rss_mb"] = max(r["peak_rss_mb"] for r in runs)
    summary["detail"] = runs[0]["detail"]
    summary["eigenvalues"] = runs[0]["eigenvalues"]
    return summary


def summarize(runs: list[dict], methods: tuple[str, ...]) -> list[dict]:
    rows = []
    for key in dict.fromkeys((r["mesh"], r["k"]) for r in runs):
        case = [r for r in runs if (r["mesh"], r["k"]) == key]
        stats = {m: _medians(case, m) for m in methods}
        row = {"mesh": key[0], "n_vertices": case[0]["n_vertices"], "k": key[1],
               "repeats": len(stats["eigsh"]["raw_wall_s"]), "solver": stats["solver"]["detail"]}
        base = stats["eigsh"]
        for m in methods:
            for field in ("wall_s", "cpu_s", "raw_wall_s", "raw_cpu_s", "peak_rss_mb"):
                row[f"{m}_{field}"] = stats[m][field]
            if m != "eigsh":
                row[f"speedup_{m}_wall"] = ratio(base["wall_s"], stats[m]["wall_s"])
                row[f"speedup_{m}_cpu"] = ratio(base["cpu_s"], stats[m]["cpu_s"])
        row["solver_max_rel_diff_vs_eigsh"] = float(relative_differences(
            stats["solver"]["eigenvalues"], base["eigenvalues"]).max())
        if "lapy" in stats:
            lapy = stats["lapy"]
            row["lapy_detail"] = lapy["detail"]
            row["lapy_eigs_wall_s"] = lapy["eigs_wall_s"]
            row["lapy_eigs_cpu_s"] = lapy["eigs_cpu_s"]
            row["lapy_assembly_wall_s"] = lapy["assembly_wall_s"]
            row["lapy_over_transform_wall"] = ratio(lapy["wall_s"], stats["transform"]["wall_s"])
            row["lapy_eigs_over_solver_wall"] = ratio(lapy["eigs_wall_s"],
                                                      stats["solver"]["wall_s"])
            diff = relative_differences(lapy["eigenvalues"], stats["solver"]["eigenvalues"])
            row["lapy_rel_diff_vs_ours_median"] = float(np.median(diff))
            row["lapy_rel_diff_vs_ours_max"] = float(diff.max())
        rows.append(row)
    return rows


def _time_cell(row, method):
    return f"{row[f'{method}_wall_s']:.2f} ({row[f'{method}_cpu_s']:.2f})"


def markdown(rows: list[dict], info: dict) -> str:
    table_a = markdown_table(
        ["mesh", "vertices", "k", "eigsh s", "solver s", "speed-up", "transform s", "speed-up",
         "peak RSS MB eigsh / solver / transform", "max rel. diff"],
        [[r["mesh"], f"{r['n_vertices']:,}", r["k"], _time_cell(r, "eigsh"),
          _time_cell(r, "solver"),
          f"{r['speedup_solver_wall']:.2f}x ({r['speedup_solver_cpu']:.2f}x)",
          _time_cell(r, "transform"),
          f"{r['speedup_transform_wall']:.2f}x ({r['speedup_transform_cpu']:.2f}x)",
          f"{r['eigsh_peak_rss_mb']:.0f} / {r['solver_peak_rss_mb']:.0f} / "
          f"{r['transform_peak_rss_mb']:.0f}", f"{r['solver_max_rel_diff_vs_eigsh']:.1e}"]
         for r in rows])
    text = (f"## (a) spectra against scipy's eigsh shift-invert\n\n{machine_markdown(info)}\n"
            f"Median over {rows[0]['repeats']} rounds, each method in a fresh 1-thread "
            "process: wall seconds (CPU seconds in brackets); speed-up = eigsh median / "
            "method median (wall, CPU in brackets). Peak RSS is the worker's `ru_maxrss` "
            "(interpreter, imports and mesh included). max rel. diff: our eigenvalues "
            "against eigsh's.\n\n" + table_a)
    if "lapy_wall_s" in rows[0]:
        table_e = markdown_table(
            ["mesh", "vertices", "k", "LaPy assembly+eigs s", "LaPy eigs s",
             "transform s", "LaPy / transform", "LaPy eigs / solver", "LaPy eigs vs eigsh",
             "peak RSS MB LaPy / transform", "eigenvalue rel. diff median / max"],
            [[r["mesh"], f"{r['n_vertices']:,}", r["k"], f"{r['lapy_wall_s']:.2f}",
              f"{r['lapy_eigs_wall_s']:.2f}", f"{r['transform_wall_s']:.2f}",
              f"{r['lapy_over_transform_wall']:.2f}x", f"{r['lapy_eigs_over_solver_wall']:.2f}x",
              f"{ratio(r['eigsh_wall_s'], r['lapy_eigs_wall_s']):.2f}x",
              f"{r['lapy_peak_rss_mb']:.0f} / {r['transform_peak_rss_mb']:.0f}",
              f"{r['lapy_rel_diff_vs_ours_median']:.1e} / {r['lapy_rel_diff_vs_ours_max']:.1e}"]
             for r in rows])
        text += (f"\n## (e) peer reference: LaPy's ShapeDNA eigen-solve\n\n"
                 f"{rows[0]['lapy_detail']}, linear FEM with the consistent mass matrix "
                 "(ours: the same cotangent stiffness with the lumped Voronoi mass), median "
                 "wall seconds of the same rounds. LaPy / transform and LaPy eigs / solver "
                 "are LaPy's time over ours (> 1: ours is faster); 'LaPy eigs vs eigsh' is "
                 "eigsh's time over LaPy's eigs. The eigenvalue difference is "
                 "|lambda_LaPy - lambda_ours| / lambda_ours over the non-zero eigenvalues: "
                 "the two discretisations differ by O(h^2), so it is not zero.\n\n" + table_e)
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="2,562 and 10,242-vertex icospheres, k=31, one round")
    parser.add_argument("--meshes", nargs="+", help="icoN or file names in ../shared/data/meshes")
    parser.add_argument("--k", nargs="+", type=int, help="numbers of eigenpairs (31 100)")
    parser.add_argument("--repeat", type=int, help="rounds per method (median kept; 3, quick 1)")
    parser.add_argument("--no-lapy", action="store_true", help="leave out case (e)")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads per worker")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--worker", nargs=3, metavar=("MESH", "K", "METHOD"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        mesh_id, k, method = args.worker
        print(json.dumps(worker(mesh_id, int(k), method)))
        return 0
    meshes = args.meshes or (QUICK_MESHES if args.quick else SPHERES + tuple(real_mesh_files()))
    ks = args.k or ((31,) if args.quick else (31, 100))
    repeat = args.repeat or (1 if args.quick else 3)
    methods = OURS
    if args.no_lapy:
        print("case (e) left out (--no-lapy)")
    elif not lapy_available():
        print('case (e) skipped: lapy is not installed (pip install -e ".[bench]")')
    else:
        methods = OURS + ("lapy",)
    info = machine_info()
    runs, started = [], time.perf_counter()
    for mesh_id in meshes:
        for k in ks:
            for _ in range(repeat):
                for method in methods:
                    run = run_worker(__file__, [mesh_id, str(k), method], args.threads)
                    runs.append(run)
                    print(f"{mesh_id:>36} k={k:<4} {method:>9}: wall {run['wall_s']:7.2f} s, "
                          f"cpu {run['cpu_s']:7.2f} s, peak RSS {run['peak_rss_mb']:6.0f} MB",
                          flush=True)
    rows = summarize(runs, methods)
    text = markdown(rows, info)
    print("\n" + text)
    write_results(args.out, "bench_spectrum",
                  {"machine": info, "threads": args.threads, "repeat": repeat,
                   "elapsed_s": time.perf_counter() - started, "rows": rows, "runs": runs},
                  text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
