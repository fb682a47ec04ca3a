"""Running a sweep on Dask: tasks, part files, resume, the run table.

:func:`run_sweep` splits the runs into tasks (one mission x a chunk of
commanders at every tau, one compiled Simulator per task), runs them on a
Dask scheduler (a task is a batch of runs: they are simulated together on the
batched engine, see :func:`~hai_analysis.validate._sweep_runs.simulate_chunk`),
writes each finished task as a part file (atomically) and
finally the whole table ``runs.parquet``.  A rerun with the same spec skips
the tasks whose part files exist, so an interrupted sweep resumes.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import threading
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

from .._atomic import atomic_write
from .._errors import ParameterError
from ._cost import CostEstimate, sweep_cost
from ._interrupt import sigint_guard
from ._outdir import PARTS_PREFIX, PartFileWarning, folder_lock, remove_if_empty, remove_stale_temporaries
from ._sweep_result import RUNS_FILE, SPEC_FILE, SweepResult
from ._sweep_runs import RUN_KEY, chunk_plan, convergence_info, simulate_chunk, typed_frame
from ._sweep_spec import SweepSpec

__all__ = ["run_sweep", "LOCAL_MODES", "DEFAULT_LOCAL_MODE", "PARTS_PREFIX", "PartFileWarning", "parts_dir_of"]

#: Local execution modes: ``"processes"`` (a ``distributed.LocalCluster`` with one
#: single-threaded worker process per core), ``"threads"`` (a LocalCluster with one
#: worker of one thread per core) and ``"synchronous"`` (serial, in this process).
LOCAL_MODES = ("processes", "threads", "synchronous")
#: The default: worker processes.  CasADi's integrators hold the GIL, so threads
#: do not run simulations in parallel (measured in docs/sweeps.md).
DEFAULT_LOCAL_MODE = "processes"
#: Log level of the local cluster's own messages (kept quiet in library calls).
_CLUSTER_LOG_LEVEL = logging.ERROR


def parts_dir_of(spec: SweepSpec, out_dir: str | os.PathLike) -> Path:
    """The folder of ``spec``'s part files in ``out_dir``: ``out_dir / (PARTS_PREFIX + spec.digest())``."""
    return Path(out_dir) / (PARTS_PREFIX + spec.digest())


def _check_scheduler(scheduler: Any) -> None:
    """Refuse an unknown scheduler before anything is created."""
    if scheduler is None or scheduler in LOCAL_MODES or (isinstance(scheduler, str) and "://" in scheduler):
        return
    if not isinstance(scheduler, str):
        try:
            from distributed import Client
        except ImportError:             # pragma: no cover - distributed is a dependency
            Client = ()
        if isinstance(scheduler, Client):
            return
    raise ParameterError(
        f"scheduler must be None, one of {', '.join(LOCAL_MODES)}, a scheduler address "
        f"'tcp://host:port' or a distributed.Client; got {scheduler!r}")


def _workers(scheduler: Any) -> int | None:
    """Runs in parallel under ``scheduler`` (``None``: an external cluster, unknown)."""
    if scheduler is None or scheduler == "processes":
        return _cores()
    return 1 if scheduler in LOCAL_MODES else None


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def _write_parquet(path: Path, df) -> Path:
    return atomic_write(path, lambda fh: df.to_parquet(fh, index=False))


def _discard_unreadable(paths: dict[Path, int]) -> list[str]:
    """Delete the part files among ``paths`` (path: expected rows) that exist but cannot be read; warn.

    A part is unreadable when Parquet cannot read it (truncated or corrupt) or it has not the
    expected number of rows; its task runs again.
    """
    import pandas as pd

    bad = []
    for path, rows in paths.items():
        if path.exists():
            try:
                ok = len(pd.read_parquet(path)) == rows
            except Exception:            # truncated or corrupt: pyarrow raises ArrowInvalid, OSError, ...
                ok = False
            if not ok:
                path.unlink()
                bad.append(path.name)
    if bad:
        folder = next(iter(paths)).parent
        warnings.warn(f"discarded {len(bad)} unreadable part file(s) in {folder}: {', '.join(bad)}; "
                      "their tasks are run again", PartFileWarning, stacklevel=3)
    return bad


@contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Start worker processes with SIGINT ignored, so that Ctrl-C stops only the driver.

    A terminal sends Ctrl-C to the whole process group; the workers would each print a
    traceback.  Ignored signals stay ignored across ``exec``, and Python (and asyncio)
    keep an inherited SIG_IGN, so the workers started inside this block never see it;
    the driver's handler is restored at the end (a Ctrl-C during the few seconds the
    cluster starts is lost).  Only in the main thread (elsewhere nothing changes).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def _client(scheduler: Any) -> Iterator[Any]:
    """A ``distributed.Client`` for ``scheduler`` (None when synchronous); closes what it opened."""
    if scheduler == "synchronous":
        yield None
        return
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        yield scheduler
        return
    if isinstance(scheduler, str) and "://" in scheduler:
        with Client(scheduler) as client:
            yield client
        return
    mode = DEFAULT_LOCAL_MODE if scheduler is None else scheduler
    _check_scheduler(mode)
    n = _cores()
    kwargs = dict(n_workers=n, threads_per_worker=1) if mode == "processes" else dict(n_workers=1, threads_per_worker=n)
    with _children_ignore_sigint():
        cluster = LocalCluster(processes=mode == "processes", dashboard_address=None, silence_logs=_CLUSTER_LOG_LEVEL,
                               **kwargs)
    quiet, old_level = logging.getLogger("distributed"), None
    try:
        with cluster, Client(cluster) as client:
            try:
                yield client
            except KeyboardInterrupt:
                # the workers killed below make the scheduler's comms log CommClosedError tracebacks at INFO
                # (seen once in CI on stderr of an interrupted sweep); an interrupt is reported by the caller
                old_level = quiet.level
                quiet.setLevel(logging.CRITICAL)
                if mode == "processes":
                    _stop_workers(cluster)
                raise
    finally:
        if old_level is not None:
            quiet.setLevel(old_level)


def _stop_workers(cluster) -> None:
    """Kill the local cluster's worker processes at once (an interrupt: their results are not wanted).

    A busy worker cannot answer a graceful close while CasADi holds its GIL, so the close
    would wait for its timeout (about 5 s); the driver writes every part file, so killing
    a worker loses nothing but the task it was running.
    """
    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        if isinstance(pid, int) and pid > 0 and pid != os.getpid():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def _execute(client, spec: SweepSpec, todo: list, on_done) -> None:
    """Run ``todo`` tasks; ``on_done(task, frame)`` as each finishes (in the calling process)."""
    if client is None:
        for task in todo:
            on_done(task, simulate_chunk(spec, task[0], task[2]))
        return
    from distributed import as_completed

    spec_future = client.scatter(spec, broadcast=True)
    futures = {client.submit(simulate_chunk, spec_future, task[0], task[2], pure=False): task for task in todo}
    try:
        for fut in as_completed(futures):
            on_done(futures[fut], fut.result())
    finally:
        client.cancel(list(futures))


def run_sweep(spec: SweepSpec | str | os.PathLike, out_dir: str | os.PathLike, *, scheduler: Any = None,
              progress: Any = False, announce: Callable[[CostEstimate], None] | None = None) -> SweepResult:
    """Run (or resume) a sweep and write ``runs.parquet`` into ``out_dir``.

    Parameters
    ----------
    spec : SweepSpec or path
        The sweep, or the path of its TOML file.
    out_dir : path
        Output folder (created).  Holds ``runs.parquet``, ``spec.json`` (the
        spec, its digest, the convergence criterion and run metadata) and the
        folder of part files ``parts-<digest>/``.
    scheduler : None, str or distributed.Client, optional
        ``None``: the local default (:data:`DEFAULT_LOCAL_MODE`, no set-up);
        ``"processes"``, ``"threads"``, ``"synchronous"`` (:data:`LOCAL_MODES`);
        ``"tcp://host:port"``: an existing Dask cluster (its workers must have
        ``hai_analysis`` installed); or a connected ``distributed.Client``.
        The table is the same in every mode.
    progress : bool or callable, default False
        ``True``: show a tqdm bar over tasks; a callable
        ``progress(advance=1, *, expect=0)`` is told one step per finished
        task (per completed Dask future; resumed tasks count as done at the
        start; :class:`hai_analysis._progress.Progress`).
    announce : callable, optional
        Called once with the :class:`~hai_analysis.validate._cost.CostEstimate`
        of the runs still to do (runs x expected time per run), before any
        task starts.

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        An unknown scheduler, or another run holds ``out_dir``'s lock
        (:data:`~hai_analysis.validate._outdir.LOCK_NAME`); nothing is written.

    Notes
    -----
    Resume: every finished task is kept as ``parts-<digest>/<mission>-<chunk>.parquet``
    (written atomically, so a part either exists whole or not at all) and a
    rerun skips those tasks.  The digest is a hash of the checked spec, so a
    changed spec never reuses parts of another.  If a task fails or the run
    is interrupted (``KeyboardInterrupt``), the exception propagates after the
    other running tasks are cancelled; the parts written so far stay, and
    nothing else: no empty part folder, no folder this run created and left
    empty, no temporary file.  A run killed outright (``SIGKILL``) can leave
    a temporary file of the part it was writing; the next run removes it.  A
    part file that cannot be read (truncated, or not the task's rows) is
    deleted, its task run again, and reported (a :class:`PartFileWarning`
    and ``parts_discarded`` in ``spec.json``).  While it runs, the sweep holds
    a lock in ``out_dir``: a second run into the same folder is refused.

    The two outputs are written together: an older ``spec.json`` is removed
    first, then ``runs.parquet`` is written, then ``spec.json`` (the manifest,
    last) with the SHA-256 of ``runs.parquet``, which :meth:`SweepResult.load`
    checks; a folder without ``spec.json`` holds no finished sweep.

    Examples
    --------
    >>> result = run_sweep("examples/sweep_example.toml", "out/sweep")  # doctest: +SKIP
    >>> result.summary()                                                 # doctest: +SKIP
    """
    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_toml(spec)
    _check_scheduler(scheduler)
    out = Path(out_dir)
    parts_dir = parts_dir_of(spec, out)
    created = [p for p in (out, *out.parents) if not os.path.lexists(p)]      # removed again if left empty
    out.mkdir(parents=True, exist_ok=True)
    try:
        with folder_lock(out, "sweep"):
            return _run_locked(spec, out, parts_dir, scheduler, progress, announce)
    finally:
        remove_if_empty([parts_dir, *created])


def _run_locked(spec: SweepSpec, out: Path, parts_dir: Path, scheduler, progress, announce) -> SweepResult:
    """:func:`run_sweep` once the lock on ``out`` is held."""
    import pandas as pd

    remove_stale_temporaries(out, (RUNS_FILE, SPEC_FILE))
    remove_stale_temporaries(parts_dir)
    plan = chunk_plan(spec)
    rows_per_commander = len(spec.tau_pairs)

    def part_path(task) -> Path:
        return parts_dir / f"{task[0]}-{task[1]:04d}.parquet"

    discarded = (_discard_unreadable({part_path(t): len(t[2]) * rows_per_commander for t in plan})
                 if parts_dir.is_dir() else [])
    todo = [task for task in plan if not part_path(task).exists()]
    runs_left = sum(len(t[2]) for t in todo) * rows_per_commander
    estimate = sweep_cost(spec, tasks=len(todo), runs=runs_left, resumed=spec.n_runs - runs_left,
                          workers=_workers(scheduler))
    if announce is not None:
        announce(estimate)
    started = time.perf_counter()
    bar = None
    step = progress if callable(progress) else None
    if step is not None:
        step(len(plan) - len(todo), expect=len(plan))
    elif progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(plan), initial=len(plan) - len(todo), unit="task", desc="sweep")

    def on_done(task, frame) -> None:
        parts_dir.mkdir(exist_ok=True)            # made at the first part: a run that writes none leaves none
        _write_parquet(part_path(task), frame)
        if bar is not None:
            bar.update(1)
        if step is not None:
            step()

    try:
        if todo:
            with sigint_guard(defer=scheduler == "synchronous"), _client(scheduler) as client:
                _execute(client, spec, todo, on_done)
    finally:
        if bar is not None:
            bar.close()
    frames = [pd.read_parquet(part_path(task)) for task in plan]
    table = typed_frame(pd.concat(frames, ignore_index=True), tuple(spec.kappa))
    table = table.sort_values(list(RUN_KEY), kind="mergesort").reset_index(drop=True)
    convergence = convergence_info(spec)
    (out / SPEC_FILE).unlink(missing_ok=True)      # the manifest goes first and comes back last
    _write_parquet(out / RUNS_FILE, table)
    meta = {"spec": spec.to_dict(), "digest": spec.digest(), "convergence": convergence,
            "n_runs": int(len(table)), "n_tasks": len(plan),
            "tasks_run": len(todo), "tasks_resumed": len(plan) - len(todo), "parts_discarded": discarded,
            "scheduler": scheduler if isinstance(scheduler, str) or scheduler is None else type(scheduler).__name__,
            "estimate": estimate.to_dict(), "elapsed_s": time.perf_counter() - started,
            "runs_sha256": hashlib.sha256((out / RUNS_FILE).read_bytes()).hexdigest()}
    atomic_write(out / SPEC_FILE, lambda fh: fh.write(json.dumps(meta, indent=2, default=str)), binary=False)
    return SweepResult(table=table, spec=spec, out_dir=out, convergence=convergence)
