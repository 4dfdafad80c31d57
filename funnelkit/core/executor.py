"""One small executor abstraction: run independent jobs in this process, in
local worker processes, or on an existing Dask distributed cluster, yielding
results as they finish.  Build and evaluate both go through ``run_jobs``."""

from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable, Iterator

from funnelkit.core.errors import FunnelkitError


class SchedulerError(FunnelkitError):
    """The Dask scheduler cannot be used (not installed, or unreachable)."""


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


def run_jobs(
    fn: Callable, items: Iterable, jobs: int = 1, scheduler: str | None = None
) -> Iterator[tuple[int, object]]:
    """Yield ``(index, fn(item))`` in completion order.

    ``scheduler`` (an address such as ``tcp://host:8786``) sends the jobs to a
    Dask distributed cluster; otherwise ``jobs <= 1`` runs inline (simple
    tracebacks, no pickling) and ``jobs > 1`` uses a local process pool.
    Exceptions raised by ``fn`` propagate to the caller.
    """
    items = list(items)
    if scheduler:
        yield from _run_dask(fn, items, scheduler)
        return
    if jobs <= 1 or len(items) <= 1:
        for index, item in enumerate(items):
            yield index, fn(item)
        return
    yield from _run_pool(fn, items, min(jobs, len(items)))


#: Seconds a terminated worker process is given to exit before it is killed.
WORKER_EXIT_TIMEOUT_S = 2.0


def _ignore_interrupts() -> None:
    """Worker initialiser: Ctrl-C reaches the whole process group, but only the
    parent decides what to do about it (it stops the workers itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_pool(fn: Callable, items: list, workers: int) -> Iterator[tuple[int, object]]:
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_interrupts)
    try:
        futures = {pool.submit(fn, item): index for index, item in enumerate(items)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:  # an interrupt, a failed job, or the caller stopped iterating
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool`` now: drop the queued jobs and end the running ones, rather than
    wait (minutes, for a funnel) for them to finish.  Results already yielded are
    the caller's; nothing else of the pool's work is kept."""
    # Before Python 3.14 (terminate_workers) ProcessPoolExecutor has no public way
    # to end a running worker, so its private process table is read here.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(WORKER_EXIT_TIMEOUT_S)
        if process.is_alive():
            process.kill()
            process.join(WORKER_EXIT_TIMEOUT_S)


#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT_S = 10


def _run_dask(fn: Callable, items: list, address: str) -> Iterator[tuple[int, object]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SchedulerError(
            "--scheduler needs Dask: pip install 'funnelkit[dask]'"
        ) from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address} ({exc})") from None
    except (ValueError, TypeError) as exc:  # a malformed address: 'host' without a port, ...
        raise SchedulerError(f"--scheduler {address!r} is not a scheduler address such as "
                             f"tcp://127.0.0.1:8786 ({exc})") from None
    try:
        futures = client.map(fn, items, pure=False)
        index = {future.key: k for k, future in enumerate(futures)}
        for future in dask_completed(futures):
            yield index[future.key], future.result()
    finally:
        client.close()
