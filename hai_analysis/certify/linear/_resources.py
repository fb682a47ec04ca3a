"""What a linear-loop certification will cost, before it starts: memory and CPU time from the loop's size.

The cost of every linear-loop method is its interior-point solves, and their size is fixed by the number of
states ``n`` before any work: ``P`` has ``d = n (n + 1) / 2`` free entries, and every PSD cone couples all
of them, so the KKT system holds dense ``d x d`` blocks (memory ``~ d^2``, time per factorisation
``~ d^3``).  The estimates are ``base + a d^2`` (memory) and ``base + a d^3`` (time), with ``a`` scaled to
measurements on random LQR loops (:func:`~hai_analysis.certify.random_loop`, ``m = n / 4`` inputs, seed 0;
peak resident memory and CPU time of the whole ``hai-analysis certify`` process, 2-core machine); the
measurements are :data:`MEASURED`, made by ``benchmarks/loop_size.py``, and the estimate reproduces each of
them within a factor 2.  They are estimates, labelled as such
everywhere they are printed: a loop whose search needs more points, cells or bisection steps costs more.

A command refuses a loop only when the estimated peak memory exceeds ``--max-memory`` (default: the memory
this machine has available now, :func:`available_memory`), since that run would end in the kernel's
out-of-memory kill after minutes of work; a long estimated time is printed as a note, never refused.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

__all__ = ["ResourceEstimate", "MEASURED", "estimate_linear_cost", "available_memory", "parse_memory", "format_bytes",
           "format_seconds"]

#: Measured ``(n_states, peak resident MB, CPU s)`` of ``hai-analysis certify LOOP --method M`` per method
#: (``benchmarks/loop_size.py``, 2026-12-25, 2-core AMD EPYC, another job running).  Beyond the table: the
#: lifted method at 60 states held 6.3 GB from its first point SDP on, and that one solve had not ended
#: after 25 min CPU (stopped; the estimate below says 5.5 GB and 29 min for the whole run).
MEASURED: dict[str, tuple[tuple[int, float, float], ...]] = {
    "lifted": ((10, 128.0, 2.0), (20, 190.0, 6.0), (30, 461.0, 16.0), (40, 1340.0, 186.0)),
    "closed-form": ((10, 131.0, 2.0), (20, 126.0, 3.0), (40, 142.0, 3.0), (60, 193.0, 14.0)),
}
#: Resident memory [MB] and CPU time [s] of the command before any solve (Python, numpy, scipy, CasADi,
#: cvxpy imported; the 10-state rows of :data:`MEASURED` are about this).
BASE_MB, BASE_CPU_S = 120.0, 1.5
#: Exponents in ``d`` of memory and time: dense ``d x d`` KKT blocks, factorised in ``O(d^3)``.
MEMORY_EXPONENT, CPU_EXPONENT = 2.0, 3.0


def _free_entries(n: int) -> int:
    return n * (n + 1) // 2


def _fit(method: str) -> tuple[float, float]:
    """``(a_mem, a_cpu)`` of ``memory = BASE_MB + a_mem d^2`` [MB] and ``cpu = BASE_CPU_S + a_cpu d^3`` [s]:
    the geometric mean of the measured ratios over the rows with ``d`` at least an eighth of the largest (the
    small rows are mostly the base)."""
    rows = MEASURED[method]
    d = np.array([_free_entries(n) for n, _, _ in rows], dtype=float)
    mem = np.maximum(np.array([m for _, m, _ in rows]) - BASE_MB, 1.0)
    cpu = np.maximum(np.array([c for _, _, c in rows]) - BASE_CPU_S, 1e-2)
    big = d >= d.max() / 8
    a_mem = float(np.exp(np.mean(np.log(mem[big]) - MEMORY_EXPONENT * np.log(d[big]))))
    a_cpu = float(np.exp(np.mean(np.log(cpu[big]) - CPU_EXPONENT * np.log(d[big]))))
    return a_mem, a_cpu


@dataclass(frozen=True)
class ResourceEstimate:
    """Estimated peak memory and CPU time of one linear-loop certification (informational, not a bound).

    Attributes
    ----------
    method : str
    n_states : int
    memory_bytes : float
        Estimated peak resident memory of the process.
    cpu_seconds : float
        Estimated CPU time.
    basis : str
        Where the numbers come from (the measurements they are fitted to).
    """

    method: str
    n_states: int
    memory_bytes: float
    cpu_seconds: float
    basis: str

    def summary(self) -> str:
        """One line: ``about 6.3 GB and 20 min CPU (estimate: ...)``."""
        return (f"about {format_bytes(self.memory_bytes)} and {format_seconds(self.cpu_seconds)} CPU "
                f"(estimate for the {self.method} method at {self.n_states} states, {self.basis})")


def estimate_linear_cost(n_states: int, method: str) -> ResourceEstimate:
    """Estimate the peak memory and CPU time of ``certify_linear`` on a loop with ``n_states`` states.

    Parameters
    ----------
    n_states : int
        States of the loop (``A`` is ``n x n``).
    method : {"lifted", "closed-form"}
        The tight method has its own size limit instead
        (:data:`~hai_analysis.certify.TIGHT_MAX_ROWS`).

    Returns
    -------
    ResourceEstimate

    Examples
    --------
    >>> est = estimate_linear_cost(60, "lifted")
    >>> est.memory_bytes > estimate_linear_cost(30, "lifted").memory_bytes
    True
    """
    if method not in MEASURED:
        raise ValueError(f"no cost model for method {method!r}; methods: {', '.join(MEASURED)}")
    if n_states < 1:
        raise ValueError(f"n_states must be at least 1; got {n_states}")
    a_mem, a_cpu = _fit(method)
    d = float(_free_entries(int(n_states)))
    sizes = ", ".join(str(n) for n, _, _ in MEASURED[method])
    return ResourceEstimate(method, int(n_states), (BASE_MB + a_mem * d ** MEMORY_EXPONENT) * 2.0 ** 20,
                            BASE_CPU_S + a_cpu * d ** CPU_EXPONENT,
                            f"scaled from measurements at {sizes} states")


def available_memory() -> int:
    """Memory available to a new process now [bytes]: ``MemAvailable`` of ``/proc/meminfo`` where there is one,
    else the physical memory (``os.sysconf``)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 2 ** 63 - 1


_UNITS = {"": 1, "B": 1, "K": 2 ** 10, "KB": 2 ** 10, "M": 2 ** 20, "MB": 2 ** 20, "G": 2 ** 30, "GB": 2 ** 30,
          "T": 2 ** 40, "TB": 2 ** 40}


def parse_memory(text: str) -> int:
    """Bytes of a memory size such as ``"8G"``, ``"512MB"`` or ``"1e9"`` (binary units, case-insensitive).

    Raises
    ------
    ValueError
        Naming the text and the accepted form.

    Examples
    --------
    >>> parse_memory("8G"), parse_memory("512mb"), parse_memory("1000")
    (8589934592, 536870912, 1000)
    """
    s = str(text).strip().upper().replace(" ", "")
    unit = s.lstrip("0123456789.E+-")
    number = s[: len(s) - len(unit)] if unit else s
    if unit.startswith("E"):                        # "1E9": the exponent is part of the number
        number, unit = s, ""
    try:
        value = float(number)
    except ValueError:
        value = float("nan")
    if unit not in _UNITS or not np.isfinite(value) or value <= 0:
        raise ValueError(f"memory size {text!r} is not understood; give a positive number with an optional unit "
                         "K, M, G or T (binary), e.g. 8G or 512M")
    return int(value * _UNITS[unit])


def format_bytes(b: float) -> str:
    """``6.3 GB``, ``450 MB`` (binary units)."""
    for unit, size in (("TB", 2 ** 40), ("GB", 2 ** 30), ("MB", 2 ** 20)):
        if b >= size:
            return f"{b / size:.2g} {unit}" if b / size < 10 else f"{b / size:.0f} {unit}"
    return f"{b / 2 ** 10:.0f} kB"


def format_seconds(s: float) -> str:
    """``40 s``, ``12 min``, ``3.5 h``."""
    if s < 120:
        return f"{s:.2g} s" if s < 10 else f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.2g} h" if s < 36000 else f"{s / 3600:.0f} h"
