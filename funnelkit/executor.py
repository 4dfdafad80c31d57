"""One small executor abstraction: run independent jobs in this process or in
local worker processes, yielding results as they finish."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable, Iterator


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)


def run_jobs(fn: Callable, items: Iterable, jobs: int = 1) -> Iterator[tuple[int, object]]:
    """Yield ``(index, fn(item))`` in completion order.

    ``jobs <= 1`` runs inline (simple tracebacks, no pickling); otherwise a
    process pool of ``jobs`` workers.  Exceptions propagate to the caller.
    """
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        for index, item in enumerate(items):
            yield index, fn(item)
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(items))) as pool:
        futures = {pool.submit(fn, item): index for index, item in enumerate(items)}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        except BaseException:
            for future in futures:
                future.cancel()
            raise
