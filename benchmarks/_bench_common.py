"""Shared pieces of the benchmarks: statistics, budgets, subprocesses, the machine record.

Nothing here measures by itself; :mod:`run_all` and :mod:`_bench_rows` do.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

#: The repository root (benchmarks/ is one level below it).
ROOT = Path(__file__).resolve().parents[1]
#: Packages whose versions are recorded with every result.
RECORDED_PACKAGES = ("hai_analysis", "numpy", "scipy", "casadi", "cvxpy", "dask", "distributed", "pandas")
#: Seconds given to a killed subprocess group to end after SIGTERM before SIGKILL.
KILL_GRACE_S = 5.0
#: Row outcomes.
OK, OVER_BUDGET, SKIPPED, ERROR, REFUSED = "ok", "over budget", "skipped", "error", "refused"


def stats(values: Sequence[float]) -> dict:
    """Median, min, max, quartiles and count of a sample (empty sample: count 0)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0}
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "min": float(v.min()), "max": float(v.max()), "q1": float(q1), "q3": float(q3),
            "n": int(v.size)}


def timed(fn: Callable[[], object]) -> tuple[float, float, object]:
    """Wall and CPU seconds of one call, and its result."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w0, time.process_time() - c0, out


def interleaved(a: Callable[[], object], b: Callable[[], object], repeats: int) -> dict:
    """Time ``a`` and ``b`` in turn (A B, B A, A B, ...) after one warm-up call of each.

    Returns
    -------
    dict
        ``a_wall``, ``b_wall``, ``a_cpu``, ``b_cpu`` (lists of seconds), ``ratio`` (``b / a`` per pair,
        wall time) and ``a_last``, ``b_last`` (the last results).
    """
    out = {"a_wall": [], "b_wall": [], "a_cpu": [], "b_cpu": [], "ratio": []}
    a_last, b_last = a(), b()
    for i in range(repeats):
        order = (("a", a), ("b", b)) if i % 2 == 0 else (("b", b), ("a", a))
        pair = {}
        for name, fn in order:
            wall, cpu, res = timed(fn)
            out[f"{name}_wall"].append(wall)
            out[f"{name}_cpu"].append(cpu)
            pair[name] = wall
            if name == "a":
                a_last = res
            else:
                b_last = res
        out["ratio"].append(pair["b"] / pair["a"])
    out["a_last"], out["b_last"] = a_last, b_last
    return out


@dataclass
class Budget:
    """A per-row time budget in seconds (wall), started on creation."""

    seconds: float

    def __post_init__(self) -> None:
        self.start = time.perf_counter()

    @property
    def elapsed(self) -> float:
        """Seconds since the budget started."""
        return time.perf_counter() - self.start

    @property
    def left(self) -> float:
        """Seconds left (may be negative)."""
        return self.seconds - self.elapsed

    def exceeded(self) -> bool:
        """Whether the budget is used up."""
        return self.left <= 0


def run_process(cmd: Sequence[str], timeout: float, cwd: Path = ROOT, env: dict | None = None) -> dict:
    """Run ``cmd`` in its own process group with a wall-time bound.

    On timeout the whole group (the command and the processes it started, e.g.
    Dask workers) is sent SIGTERM, then SIGKILL after :data:`KILL_GRACE_S`.

    Returns
    -------
    dict
        ``wall_s``, ``returncode`` (None on timeout), ``timed_out``, ``stdout``, ``stderr`` (tails),
        ``child_cpu_s`` (user + system CPU of the finished children, None on timeout).
    """
    before = os.times()
    start = time.perf_counter()
    proc = subprocess.Popen(list(cmd), cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    timed_out = False
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        _kill_group(proc)
        stdout, stderr = proc.communicate()
    wall = time.perf_counter() - start
    after = os.times()
    cpu = None if timed_out else (after.children_user - before.children_user
                                  + after.children_system - before.children_system)
    return {"wall_s": wall, "returncode": None if timed_out else proc.returncode, "timed_out": timed_out,
            "stdout": (stdout or "")[-4000:], "stderr": (stderr or "")[-4000:], "child_cpu_s": cpu}


def _kill_group(proc: subprocess.Popen) -> None:
    """End the process group this module started for ``proc`` (by its id only)."""
    for sig, wait in ((signal.SIGTERM, KILL_GRACE_S), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict:
    """The machine and software a result was measured on."""
    versions = {}
    for pkg in RECORDED_PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {"cpu_model": cpu_model(), "logical_cpus": os.cpu_count(), "usable_cpus": usable,
            "platform": platform.platform(), "python": platform.python_version(),
            "python_executable": sys.executable, "packages": versions, "loadavg_start": load}


def fmt_s(x: float | None) -> str:
    """Seconds with three significant digits (ms below 1 s)."""
    if x is None or not np.isfinite(x):
        return "–"
    if x < 1e-3:
        return f"{x * 1e6:.3g} µs"
    if x < 1.0:
        return f"{x * 1e3:.3g} ms"
    return f"{x:.3g} s"


def fmt_stats(s: dict | None, unit: str = "s") -> str:
    """``median [min–max] (n)`` of a :func:`stats` dict."""
    if not s or not s.get("n"):
        return "–"
    f = fmt_s if unit == "s" else (lambda x: f"{x:.3g}{unit}")
    if s["n"] == 1:
        return f"{f(s['median'])} (n=1)"
    return f"{f(s['median'])} [{f(s['min'])}–{f(s['max'])}] (n={s['n']})"


def dump_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON atomically (write a sibling, then rename)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    tmp.replace(path)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
