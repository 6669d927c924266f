"""Benchmark (a) and (e): our spectra against scipy's eigsh, decomposed, and LaPy as a peer.

Every method starts from the same vertex and face arrays and is timed in two parts, the
operators (libigl ``W = -cotmatrix``, Voronoi ``A``) and the solve, so that the table gives
both the solve alone and the end-to-end time:

- ``eigsh`` (the baseline, what most code does)::

      eigsh(W, k, M=A, sigma=-1e-6, which="LM")    # SuperLU on W + 1e-6 A, ARPACK mode 3

  at its default ``tol=0`` (machine precision);
- ``eigsh_tol``: the same with ``tol=1e-8``, the accuracy the project's iteration stops at
  (its residual bound), so that the comparison is at matched accuracy;
- ``eigsh_cholmod``: eigsh mode 3 with the project's own CHOLMOD factor of ``W + 1e-6 A``
  as ``OPinv`` (``tol=1e-8``): the factorization backend without the block iteration;
- ``krylov_superlu``: the project's block Krylov iteration on SuperLU,
  ``solve_eigenpairs(W, a, k, solver="superlu")``: the iteration without CHOLMOD;
- ``solver``: ``solve_eigenpairs(W, a, k)``, the project's default (CHOLMOD and block Krylov);
- ``transform``: the project's full path, ``LBOSpectrum(n_eigs=k).fit_transform([(V, F)])``
  (input coercion, mesh checks, operators, solve, verification, the Spectrum);
- ``transform_thp_off``: ``transform`` in a process started with
  ``NUMPY_MADVISE_HUGEPAGE=0`` (numpy's public switch for its transparent-huge-page advice),
  the only method whose environment differs, to measure that one setting;
- ``lapy`` (case e, when ``lapy`` is installed: ``pip install -e ".[bench]"``): LaPy's
  ShapeDNA eigen-solve, ``lapy.Solver(lapy.TriaMesh(V, F)).eigs(k)`` with its defaults
  (linear FEM stiffness and the *consistent* mass matrix, SuperLU, ARPACK,
  ``sigma=-0.01``); its assembly counts as its operators. LaPy's operators are not ours, so
  its eigenvalues are a peer reference, not a like-for-like check.

Every (mesh, k, method) runs in a fresh subprocess (after one untimed warm-up call on a
642-vertex icosphere, so that imports done on first use are not counted per mesh) with one
BLAS thread and otherwise the
environment of this process, identical for every method (the OPENBLAS_* and NUMPY_* tuning
variables found are recorded); the methods alternate within each of ``--repeat`` rounds, and
the table gives medians over the rounds (the JSON keeps every round). Ratios are medians of
the baseline over medians of the method, in the same run; CPU time (``time.process_time``)
is kept beside wall time, being the steadier of the two on a shared machine. The load
average at the start and at the end is recorded.

Usage::

    python benchmarks/bench_spectrum.py           # every mesh in ../shared/data/meshes and
                                                  # icospheres of 10,242 / 40,962 vertices;
                                                  # k = 31, 100
    python benchmarks/bench_spectrum.py --quick   # 2,562 and 10,242 vertices, k = 31, once

Results: ``benchmarks/results/bench_spectrum.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import os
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

BASELINE = "eigsh"
METHODS = ("eigsh", "eigsh_tol", "eigsh_cholmod", "krylov_superlu", "solver", "transform",
           "transform_thp_off")
LABELS = {
    "eigsh": "eigsh (SuperLU, tol=0)",
    "eigsh_tol": "eigsh (SuperLU, tol=1e-8)",
    "eigsh_cholmod": "eigsh on our CHOLMOD factor",
    "krylov_superlu": "our iteration on SuperLU",
    "solver": "our solver (CHOLMOD + block Krylov)",
    "transform": "LBOSpectrum end to end",
    "transform_thp_off": "LBOSpectrum, NUMPY_MADVISE_HUGEPAGE=0",
    "lapy": "LaPy 1.x eigs",
}
EXTRA_ENV = {"transform_thp_off": {"NUMPY_MADVISE_HUGEPAGE": "0"}}
SPHERES = ("ico5", "ico6")
QUICK_MESHES = ("ico4", "ico5")
MATCHED_TOL = 1e-8
EIGSH_SIGMA = -1e-6


def lapy_available() -> bool:
    try:
        import lapy  # noqa: F401
    except ImportError:
        return False
    return True


def load_arrays(mesh_id: str):
    """Vertex (m, 3) and face (n, 3) arrays of an icosphere ``icoN`` or a shared mesh file."""
    from sklearn_gsgw.datasets import make_icosphere
    from sklearn_gsgw.io import load_mesh

    mesh = make_icosphere(int(mesh_id[3:])) if mesh_id.startswith("ico") else load_mesh(
        SHARED_MESHES / mesh_id)
    return np.array(mesh.vertices), np.array(mesh.faces)


class _Clock:
    """Wall and CPU seconds of consecutive stages."""

    def __init__(self):
        self.stages = {}
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def lap(self, stage: str):
        wall, cpu = time.perf_counter(), time.process_time()
        self.stages[stage] = {"wall_s": wall - self._wall, "cpu_s": cpu - self._cpu}
        self._wall, self._cpu = wall, cpu


def _libigl_operators(V, F):
    import igl
    import scipy.sparse as sp

    W = sp.csc_matrix(-igl.cotmatrix(V, F))
    A = sp.csc_matrix(igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI))
    return W, A


def _eigsh(W, A, k, tol, OPinv=None):
    import scipy.sparse.linalg as spla

    v0 = np.random.default_rng(0).standard_normal(W.shape[0])
    return np.sort(spla.eigsh(W, k, M=A, sigma=EIGSH_SIGMA, which="LM", v0=v0, tol=tol,
                              OPinv=OPinv)[0])


def _cholmod_opinv(W, A):
    """``(W - sigma A)^{-1}`` as a LinearOperator on the project's CHOLMOD factor."""
    import scipy.sparse.linalg as spla

    from sklearn_gsgw.solvers.backends import factorize

    factor = factorize("cholespy", (W - EIGSH_SIGMA * A).tocsr())
    n = W.shape[0]
    return spla.LinearOperator((n, n), matvec=lambda x: factor.solve(np.ravel(x)),
                               dtype=np.float64)


def measure(V, F, k: int, method: str):
    """Eigenvalues, stage times and a detail of ``method`` from the arrays ``V, F``."""
    from sklearn_gsgw.solvers import solve_eigenpairs
    from sklearn_gsgw.spectrum import LBOSpectrum, laplace_beltrami_operators

    clock = _Clock()
    if method.startswith("transform"):
        spectrum = LBOSpectrum(n_eigs=k).fit_transform([(V, F)])[0]
        clock.lap("solve")
        clock.stages["operators"] = {"wall_s": 0.0, "cpu_s": 0.0}  # inside the one call
        return spectrum.eigenvalues, clock.stages, "LBOSpectrum.fit_transform"
    if method.startswith("eigsh"):
        W, A = _libigl_operators(V, F)
        clock.lap("operators")
        if method == "eigsh":
            values, detail = _eigsh(W, A, k, 0.0), "splu+arpack, tol=0"
        elif method == "eigsh_tol":
            values, detail = _eigsh(W, A, k, MATCHED_TOL), f"splu+arpack, tol={MATCHED_TOL:g}"
        else:
            values = _eigsh(W, A, k, MATCHED_TOL, OPinv=_cholmod_opinv(W, A))
            detail = f"cholespy+arpack, tol={MATCHED_TOL:g}"
        clock.lap("solve")
        return values, clock.stages, detail
    if method in ("krylov_superlu", "solver"):
        from sklearn_gsgw.mesh import TriMesh

        W, a = laplace_beltrami_operators(TriMesh(V, F))
        clock.lap("operators")
        result = solve_eigenpairs(W, a, k, solver="superlu" if method == "krylov_superlu"
                                  else "auto")
        clock.lap("solve")
        return result.eigenvalues, clock.stages, result.method
    import lapy

    solver = lapy.Solver(lapy.TriaMesh(V, F))
    clock.lap("operators")
    values = solver.eigs(k=k, rng=0)[0]
    clock.lap("solve")
    return values, clock.stages, f"lapy {lapy.__version__} Solver(lump=False).eigs"


def worker(mesh_id: str, k: int, method: str) -> dict:
    """Time one method on one mesh in this (fresh) process, from the arrays on.

    The method first runs once on a 642-vertex icosphere, outside the clock, so that the
    one-time costs of a process (imports done on first use, e.g. scikit-learn's fit
    machinery) are not counted as the cost of a mesh; the large arrays of the timed mesh are
    still new to the process.
    """
    warm_V, warm_F = load_arrays("ico3")
    measure(warm_V, warm_F, min(k, 20), method)
    V, F = load_arrays(mesh_id)
    rss_before = peak_rss_mb()
    values, stages, detail = measure(V, F, k, method)
    rss = peak_rss_mb()
    total = {key: sum(stage[key] for stage in stages.values()) for key in ("wall_s", "cpu_s")}
    return {"mesh": mesh_id, "n_vertices": int(V.shape[0]), "k": k, "method": method,
            "detail": detail, "stages": stages, **total, "peak_rss_mb": rss,
            "peak_rss_increase_mb": rss - rss_before,
            "environment": {name: os.environ.get(name) for name in
                            ("OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE",
                             "NUMPY_MADVISE_HUGEPAGE")},
            "eigenvalues": [float(v) for v in values]}


def relative_differences(values, reference) -> np.ndarray:
    """``|values - reference| / reference`` over the non-zero reference eigenvalues."""
    values, reference = np.asarray(values), np.asarray(reference)
    nonzero = reference > 1e-8 * reference.max()
    return np.abs(values[nonzero] - reference[nonzero]) / reference[nonzero]


def _method_summary(runs: list[dict]) -> dict:
    summary = {"detail": runs[0]["detail"], "eigenvalues": runs[0]["eigenvalues"],
               "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
               "raw_wall_s": [r["wall_s"] for r in runs], "raw_cpu_s": [r["cpu_s"] for r in runs]}
    for key in ("wall_s", "cpu_s"):
        summary[key] = median([r[key] for r in runs])
        summary[f"solve_{key}"] = median([r["stages"]["solve"][key] for r in runs])
    return summary


def summarize(runs: list[dict], methods: tuple[str, ...]) -> list[dict]:
    """One row per (mesh, k): per-method medians and their ratios against eigsh."""
    rows = []
    for key in dict.fromkeys((r["mesh"], r["k"]) for r in runs):
        case = [r for r in runs if (r["mesh"], r["k"]) == key]
        stats = {m: _method_summary([r for r in case if r["method"] == m]) for m in methods
                 if any(r["method"] == m for r in case)}
        base = stats[BASELINE]
        row = {"mesh": key[0], "n_vertices": case[0]["n_vertices"], "k": key[1],
               "repeats": len(base["raw_wall_s"]), "methods": stats}
        for m, s in stats.items():
            s["end_to_end_speedup_wall"] = ratio(base["wall_s"], s["wall_s"])
            s["end_to_end_speedup_cpu"] = ratio(base["cpu_s"], s["cpu_s"])
            s["solve_speedup_wall"] = ratio(base["solve_wall_s"], s["solve_wall_s"])
            if m != "lapy":
                s["max_rel_diff_vs_eigsh"] = float(relative_differences(
                    s["eigenvalues"], base["eigenvalues"]).max())
        if "lapy" in stats:
            diff = relative_differences(stats["lapy"]["eigenvalues"],
                                        stats["solver"]["eigenvalues"])
            stats["lapy"]["rel_diff_vs_ours_median"] = float(np.median(diff))
            stats["lapy"]["rel_diff_vs_ours_max"] = float(diff.max())
        rows.append(row)
    return rows


def _headline(rows: list[dict]) -> str:
    real = [r for r in rows if not r["mesh"].startswith("ico")]
    lines = []
    for k in sorted({r["k"] for r in real}):
        cases = [r for r in real if r["k"] == k]
        ratios = [r["methods"]["transform"]["end_to_end_speedup_wall"] for r in cases]
        lines.append(f"- k = {k}: `LBOSpectrum` end to end is {min(ratios):.2f}x to "
                     f"{max(ratios):.2f}x eigsh end to end (median {median(ratios):.2f}x) on "
                     f"the {len(cases)} real bone meshes.")
    return "\n".join(lines) + "\n" if lines else ""


def markdown(rows: list[dict], info: dict, load_after) -> str:
    methods = [m for m in (*METHODS, "lapy") if m in rows[0]["methods"]]
    header = ["mesh", "vertices", "k"] + [LABELS[m] for m in methods]
    end_to_end = markdown_table(header, [
        [r["mesh"], f"{r['n_vertices']:,}", r["k"]]
        + [f"{r['methods'][m]['wall_s']:.2f} s ({r['methods'][m]['end_to_end_speedup_wall']:.2f}x"
           f", cpu {r['methods'][m]['end_to_end_speedup_cpu']:.2f}x)" for m in methods]
        for r in rows])
    solve_only = markdown_table(header, [
        [r["mesh"], f"{r['n_vertices']:,}", r["k"]]
        + [f"{r['methods'][m]['solve_wall_s']:.2f} s ({r['methods'][m]['solve_speedup_wall']:.2f}x)"
           if not m.startswith("transform") else "-" for m in methods]
        for r in rows])
    accuracy = markdown_table(["mesh", "k"] + [LABELS[m] for m in methods if m != "lapy"], [
        [r["mesh"], r["k"]] + [f"{r['methods'][m]['max_rel_diff_vs_eigsh']:.1e}"
                               for m in methods if m != "lapy"] for r in rows])
    load = " / ".join(f"{x:.1f}" for x in load_after)
    text = (f"## (a) spectra against scipy's eigsh, decomposed\n\n{machine_markdown(info)}"
            f"Load average at the end: {load}.\n\n"
            f"Median over {rows[0]['repeats']} rounds, each method in a fresh one-thread "
            "process from the same vertex and face arrays; in brackets the ratio eigsh median "
            "/ method median (> 1: faster than eigsh), wall and CPU.\n\n"
            + _headline(rows) + "\n### End to end (operators + solve)\n\n" + end_to_end
            + "\n### Solve only (operators built before the clock)\n\n" + solve_only
            + "\n### Largest relative eigenvalue difference from eigsh (tol=0)\n\n" + accuracy)
    if "lapy" in rows[0]["methods"]:
        table_e = markdown_table(
            ["mesh", "k", "LaPy end to end s", "transform s", "LaPy / transform",
             "eigenvalue rel. diff from ours, median / max"],
            [[r["mesh"], r["k"], f"{r['methods']['lapy']['wall_s']:.2f}",
              f"{r['methods']['transform']['wall_s']:.2f}",
              f"{ratio(r['methods']['lapy']['wall_s'], r['methods']['transform']['wall_s']):.2f}x",
              f"{r['methods']['lapy']['rel_diff_vs_ours_median']:.1e} / "
              f"{r['methods']['lapy']['rel_diff_vs_ours_max']:.1e}"] for r in rows])
        text += ("\n## (e) peer reference: LaPy's ShapeDNA eigen-solve\n\n"
                 f"{rows[0]['methods']['lapy']['detail']}: linear FEM with the consistent "
                 "mass matrix (ours: the same cotangent stiffness with the lumped Voronoi "
                 "mass), so the eigenvalues differ by the O(h^2) discretization.\n\n" + table_e)
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="2,562 and 10,242-vertex icospheres, k=31, one round")
    parser.add_argument("--meshes", nargs="+", help="icoN or file names in ../shared/data/meshes")
    parser.add_argument("--k", nargs="+", type=int, help="numbers of eigenpairs (31 100)")
    parser.add_argument("--repeat", type=int, help="rounds per method (median kept; 3, quick 1)")
    parser.add_argument("--methods", nargs="+", choices=METHODS + ("lapy",),
                        help="a subset of the methods (eigsh is always included)")
    parser.add_argument("--no-lapy", action="store_true", help="leave out case (e)")
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads per worker")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--summarize", type=Path, metavar="JSON",
                        help="only write the tables of the runs in JSON (e.g. a partial run)")
    parser.add_argument("--worker", nargs=3, metavar=("MESH", "K", "METHOD"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        mesh_id, k, method = args.worker
        print(json.dumps(worker(mesh_id, int(k), method)))
        return 0
    if args.summarize:
        saved = json.loads(args.summarize.read_text())
        runs = saved["runs"]
        methods = tuple(dict.fromkeys(r["method"] for r in runs))
        complete = [key for key in dict.fromkeys((r["mesh"], r["k"]) for r in runs)
                    if {r["method"] for r in runs if (r["mesh"], r["k"]) == key} >= set(methods)]
        rows = summarize([r for r in runs if (r["mesh"], r["k"]) in complete], methods)
        load_after = saved.get("load_average_end", [float("nan")] * 3)
        text = markdown(rows, saved["machine"], load_after)
        print(text)
        write_results(args.out, "bench_spectrum", {**saved, "rows": rows}, text)
        return 0
    meshes = args.meshes or (QUICK_MESHES if args.quick else tuple(real_mesh_files()) + SPHERES)
    ks = args.k or ((31,) if args.quick else (31, 100))
    repeat = args.repeat or (1 if args.quick else 3)
    methods = tuple(dict.fromkeys((BASELINE, *(args.methods or METHODS))))
    if args.no_lapy or (args.methods and "lapy" not in args.methods):
        pass
    elif not lapy_available():
        print('case (e) skipped: lapy is not installed (pip install -e ".[bench]")')
    elif "lapy" not in methods:
        methods += ("lapy",)
    info = machine_info()
    runs, started = [], time.perf_counter()
    for mesh_id in meshes:
        for k in ks:
            for _ in range(repeat):
                for method in methods:
                    run = run_worker(__file__, [mesh_id, str(k), method], args.threads,
                                     extra_env=EXTRA_ENV.get(method))
                    runs.append(run)
                    print(f"{mesh_id:>36} k={k:<4} {method:>18}: wall {run['wall_s']:7.2f} s "
                          f"(solve {run['stages']['solve']['wall_s']:6.2f}), cpu "
                          f"{run['cpu_s']:7.2f} s, peak RSS {run['peak_rss_mb']:6.0f} MB",
                          flush=True)
            args.out.mkdir(parents=True, exist_ok=True)  # the runs so far, if stopped early
            (args.out / "bench_spectrum.partial.json").write_text(
                json.dumps({"machine": info, "runs": runs}) + "\n")
    load_after = os.getloadavg()
    rows = summarize(runs, methods)
    text = markdown(rows, info, load_after)
    print("\n" + text)
    write_results(args.out, "bench_spectrum",
                  {"machine": info, "load_average_end": load_after, "threads": args.threads,
                   "repeat": repeat, "elapsed_s": time.perf_counter() - started, "rows": rows,
                   "runs": runs}, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
