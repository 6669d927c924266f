"""Benchmark (d): the full demo study (``gsgw demo``) end to end, by stage.

Runs ``python -m sklearn_gsgw demo --out DIR --n-jobs N --quiet`` in a fresh subprocess
(imports, cohort generation, 360 spectra of 1,502 vertices, four descriptors,
18 bone-sides x 4 descriptors x 1,000 permutations, the 6 x 5 sensitivity grid, figures
and report), ``--repeat`` times per ``--n-jobs`` value with the values alternating, and
reads the per-stage timings the run records in ``parameters.json``. "startup + cohort +
report" is the wall time minus the study stages: interpreter start, imports, the
synthetic cohort, drawing the four figures and writing the files.

What the ratios mean (all medians of the same run):

- each stage's share of the end-to-end wall time (where the time goes);
- the wall time of ``--n-jobs N`` against ``--n-jobs 1`` (the serial run is the baseline:
  > 1x means the parallel run is faster). On a 2-core machine shared with other jobs the
  parallel run can be *slower*; the load average at the start is printed with the table.

There is no independent "naive" implementation of the whole study to compare against;
the per-stage baselines are benchmarks (a)-(c).

The study issue's target is <= 120 s on 2 cores (goal <= 60 s); a full run exits with
status 1 when the median of ``--n-jobs 2`` or ``-1`` (all cores, the default of
``gsgw demo``) exceeds ``--limit``.

With ``--maps`` each run is ``gsgw demo --maps all`` (the correspondence, shape model and
vertex-wise test of all 18 bone-sides, their files and figures), and the table adds the
ratio of the maps stage to the spectra stage of the same run (the maps issue asks for at
most 1).

Usage::

    python benchmarks/bench_demo.py           # --n-jobs 1 and -1, 3 rounds each
    python benchmarks/bench_demo.py --quick   # `gsgw demo --quick`, one round each
    python benchmarks/bench_demo.py --maps    # `gsgw demo --maps all`

Results: ``benchmarks/results/bench_demo.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import (
    REPO,
    RESULTS,
    machine_info,
    machine_markdown,
    markdown_table,
    median,
    ratio,
    write_results,
)


def run_demo(n_jobs: int, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        command = [sys.executable, "-m", "sklearn_gsgw", "demo", "--out", str(out),
                   "--n-jobs", str(n_jobs), "--quiet", *extra]
        started = time.perf_counter()
        completed = subprocess.run(command, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - started
        if completed.returncode != 0:
            raise SystemExit(f"gsgw demo failed ({completed.returncode}):\n{completed.stderr}")
        parameters = json.loads((out / "parameters.json").read_text())
        files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    stages = parameters["timings"]
    return {
        "n_jobs": n_jobs,
        "wall_s": wall,
        "stages_s": {k: v for k, v in stages.items() if k != "total"},
        "study_total_s": stages["total"],
        "startup_cohort_report_s": wall - stages["total"],
        "n_meshes": parameters["n_meshes"],
        "n_permutations": parameters["n_permutations"],
        "files": files,
    }


def summarize(runs: list[dict]) -> list[dict]:
    rows = []
    for n_jobs in dict.fromkeys(r["n_jobs"] for r in runs):
        case = [r for r in runs if r["n_jobs"] == n_jobs]
        wall = median([r["wall_s"] for r in case])
        stages = {s: median([r["stages_s"][s] for r in case]) for s in case[0]["stages_s"]}
        stages["startup + cohort + report"] = median([r["startup_cohort_report_s"]
                                                       for r in case])
        maps = (median([r["stages_s"]["maps"] / r["stages_s"]["spectra"] for r in case])
                if "maps" in stages else None)
        rows.append({"n_jobs": n_jobs, "rounds": len(case), "wall_s": wall,
                     "raw_wall_s": [r["wall_s"] for r in case], "stages_s": stages,
                     "stage_share": {s: t / wall for s, t in stages.items()},
                     "maps_over_spectra": maps})
    serial = next((r for r in rows if r["n_jobs"] == 1), None)
    for row in rows:
        row["speedup_vs_serial"] = ratio(serial["wall_s"], row["wall_s"]) if serial else None
    return rows


def markdown(rows: list[dict], runs: list[dict], info: dict, limit: float) -> str:
    stages = list(rows[0]["stages_s"])
    maps = rows[0]["maps_over_spectra"] is not None
    header = ["n_jobs", "rounds", "wall s", "vs n_jobs=1",
              *(["maps / spectra"] if maps else []),
              *[f"{s} s (share)" for s in stages]]
    table = markdown_table(header, [
        [r["n_jobs"], r["rounds"], f"{r['wall_s']:.1f}",
         f"{r['speedup_vs_serial']:.2f}x" if r["speedup_vs_serial"] else "--",
         *([f"{r['maps_over_spectra']:.2f}"] if maps else []),
         *[f"{r['stages_s'][s]:.1f} ({100 * r['stage_share'][s]:.0f}%)" for s in stages]]
        for r in rows])
    return (f"## (d) the demo study end to end, by stage\n\n{machine_markdown(info)}\n"
            f"{runs[0]['n_meshes']} meshes, {runs[0]['n_permutations']} permutations; "
            f"median wall seconds over the rounds, each a fresh `gsgw demo` process; share = "
            f"stage / end-to-end wall time; 'vs n_jobs=1' = serial wall / this wall (> 1: "
            f"faster than serial). Target <= {limit:.0f} s on 2 cores (goal <= 60 s).\n\n"
            + table)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-jobs", type=int, nargs="+", default=[1, -1])
    parser.add_argument("--repeat", type=int, help="rounds per --n-jobs value (3; quick 1)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--limit", type=float, default=120.0, help="seconds allowed on 2 cores")
    parser.add_argument("--quick", action="store_true", help="time `gsgw demo --quick`, once")
    parser.add_argument("--maps", action="store_true", help="time `gsgw demo --maps all`")
    args = parser.parse_args(argv)
    info = machine_info()
    extra = (["--quick"] if args.quick else []) + (["--maps", "all"] if args.maps else [])
    repeat = args.repeat or (1 if args.quick else 3)
    runs = []
    for _ in range(repeat):
        for n in args.n_jobs:
            runs.append(run_demo(n, extra))
            print(f"n_jobs={n:>2}: wall {runs[-1]['wall_s']:.1f} s", flush=True)
    rows = summarize(runs)
    text = markdown(rows, runs, info, args.limit)
    print("\n" + text)
    write_results(args.out, "bench_demo_maps" if args.maps else "bench_demo",
                  {"machine": info, "quick": args.quick, "maps": args.maps, "rows": rows,
                   "runs": runs}, text)
    slow = [r for r in rows if r["n_jobs"] in (-1, 2) and r["wall_s"] > args.limit]
    return 1 if slow and not args.quick else 0


if __name__ == "__main__":
    raise SystemExit(main())
