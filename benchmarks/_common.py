"""Shared helpers of the benchmark scripts: paths, machine description, subprocess workers,
medians, and the JSON / Markdown result files.

Not part of the package. Every script imports it as ``from _common import ...``, which works
because ``python benchmarks/<script>.py`` puts ``benchmarks/`` first on ``sys.path``. When
``sklearn_gsgw`` is not installed, the repository root is added to ``sys.path`` (and to the
``PYTHONPATH`` of every worker subprocess), so the scripts also run from a plain checkout.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
SHARED_MESHES = Path(
    os.environ.get("SKLEARN_GSGW_SHARED_MESHES", REPO.parent / "shared" / "data" / "meshes")
)
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
#: Variables that change BLAS or numpy speed: recorded, and identical for every method.
TUNING_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_VERBOSE",
                    "NUMPY_MADVISE_HUGEPAGE", "MKL_DEBUG_CPU_TYPE")

try:
    import sklearn_gsgw  # noqa: F401
except ImportError:
    sys.path.insert(0, str(REPO))


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far (``ru_maxrss``, KiB on Linux), in MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def median(values) -> float:
    return float(statistics.median(values))


def timed(func, repeat: int) -> tuple[list[float], object]:
    """Wall-clock times of ``repeat`` calls of ``func`` and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return times, result


def time_summary(times: list[float]) -> dict:
    """Median and the raw per-repeat times (the JSON keeps both)."""
    return {"median_s": median(times), "raw_s": [float(t) for t in times]}


def worker_env(threads: int, extra: dict | None = None) -> dict:
    """Environment of a worker subprocess: the repository importable, ``threads`` BLAS threads,
    everything else as in this process (so identical for every method), plus ``extra``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    for variable in THREAD_VARIABLES:
        env[variable] = str(threads)
    env.update(extra or {})
    return env


def tuning_environment() -> dict:
    """The BLAS/numpy tuning variables set in this environment (``env | grep OPENBLAS``)."""
    return {name: os.environ[name] for name in TUNING_VARIABLES if name in os.environ}


def run_worker(script: str, arguments: list[str], threads: int, timeout: float | None = None,
               extra_env: dict | None = None):
    """Run ``python script --worker ARGUMENTS`` in a fresh process; its last stdout line is JSON.

    Returns the decoded dict, or ``None`` (with a message) when the worker ran past ``timeout``.
    """
    command = [sys.executable, script, "--worker", *arguments]
    try:
        out = subprocess.run(command, env=worker_env(threads, extra_env), capture_output=True,
                             text=True, check=False, timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f"  {' '.join(arguments)}: stopped after {timeout:.0f} s (--timeout)", flush=True)
        return None
    if out.returncode != 0:
        raise RuntimeError(f"worker {' '.join(arguments)} failed ({out.returncode}):\n"
                           f"{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gb() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 1024**2
    except OSError:
        pass
    return None


def _transparent_hugepages() -> dict:
    """The kernel's THP ``enabled`` and ``defrag`` settings (Linux), e.g. ``madvise``."""
    settings = {}
    for name in ("enabled", "defrag"):
        try:
            text = Path(f"/sys/kernel/mm/transparent_hugepage/{name}").read_text()
        except OSError:
            continue
        chosen = [word[1:-1] for word in text.split() if word.startswith("[")]
        settings[name] = chosen[0] if chosen else text.strip()
    return settings


def _git_commit() -> str | None:
    out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True, check=False)
    return out.stdout.strip() or None


def machine_info() -> dict:
    """CPU, cores, RAM, load, library versions and the BLAS (threadpoolctl) of this machine."""
    import numpy
    import scipy
    import sklearn
    from threadpoolctl import threadpool_info

    versions = {"python": platform.python_version(), "numpy": numpy.__version__,
                "scipy": scipy.__version__, "scikit-learn": sklearn.__version__}
    for name in ("libigl", "cholespy", "lapy", "statsmodels"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    blas = [{key: pool.get(key) for key in ("internal_api", "version", "threading_layer",
                                            "architecture", "num_threads")}
            | {"library": Path(pool.get("filepath", "")).name}
            for pool in threadpool_info()]
    try:
        import psutil  # the bench extra; only for the physical core count

        physical = psutil.cpu_count(logical=False)
    except ImportError:
        physical = None
    return {"cpu": _cpu_model(), "logical_cpus": os.cpu_count(), "physical_cores": physical,
            "memory_gb": _memory_gb(),
            "load_average": os.getloadavg(), "tuning_environment": tuning_environment(),
            "transparent_hugepages": _transparent_hugepages(), "platform": platform.platform(),
            "versions": versions, "threadpools": blas, "git_commit": _git_commit(),
            "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def machine_markdown(info: dict) -> str:
    versions = ", ".join(f"{k} {v}" for k, v in info["versions"].items() if v)
    blas = "; ".join(f"{p['internal_api']} {p['version'] or ''} ({p['library']})"
                     for p in info["threadpools"])
    load = " / ".join(f"{x:.1f}" for x in info["load_average"])
    memory = f"{info['memory_gb']:.0f} GB RAM" if info["memory_gb"] else "RAM unknown"
    tuning = ", ".join(f"{k}={v}" for k, v in info.get("tuning_environment", {}).items())
    thp = ", ".join(f"{k} {v}" for k, v in info.get("transparent_hugepages", {}).items())
    return (f"Machine: {info['cpu']}, {info['logical_cpus']} logical CPUs, {memory}; "
            f"load average at start {load}; commit {info['git_commit']}.\n"
            f"Versions: {versions}. BLAS: {blas}.\n"
            f"Environment of every worker: {tuning or 'no OPENBLAS_*/NUMPY_* tuning variables'}"
            f"; transparent huge pages: {thp or 'unknown'}.\n")


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_results(out: Path, name: str, payload: dict, markdown: str) -> None:
    """Write ``name.json`` and ``name.md`` into ``out`` and say where they went."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(payload, indent=1) + "\n")
    (out / f"{name}.md").write_text(markdown)
    print(f"\nwrote {out / name}.json and {name}.md")


def real_mesh_files() -> list[str]:
    """Names of the readable meshes in ``../shared/data/meshes`` (a message when it is absent)."""
    from sklearn_gsgw.io import SUPPORTED_FORMATS

    if not SHARED_MESHES.is_dir():
        print(f"skipping the real meshes: {SHARED_MESHES} is absent "
              "(set SKLEARN_GSGW_SHARED_MESHES to a folder of meshes)")
        return []
    return sorted(p.name for p in SHARED_MESHES.iterdir()
                  if p.is_file() and p.suffix.lower() in SUPPORTED_FORMATS)


def seconds(value: float) -> str:
    """Seconds with two decimals below 10 s, one above."""
    return f"{value:.2f}" if value < 10 else f"{value:.1f}"


def ratio(numerator: float, denominator: float) -> float:
    return float(numerator / denominator) if denominator > 0 else float("nan")
