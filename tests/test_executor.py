"""The executor gives the same results inline, in processes and on Dask."""

import logging

import numpy as np
import pytest

from funnelkit.core.executor import SchedulerError, run_jobs


def square(x):
    return x * x


def test_inline_and_processes_agree():
    inline = dict(run_jobs(square, range(7), jobs=1))
    pooled = dict(run_jobs(square, range(7), jobs=2))
    assert inline == pooled == {k: k * k for k in range(7)}


def test_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed")
    with pytest.raises(SchedulerError, match="cannot reach"):
        list(run_jobs(square, [1], scheduler="tcp://127.0.0.1:9"))


def test_dask_build_matches_local_build():
    distributed = pytest.importorskip("distributed")
    from pathlib import Path

    from funnelkit.config.build import load_config
    from funnelkit.offline.build import build_library

    config = load_config(Path(__file__).resolve().parents[1] / "configs" / "small.yaml")
    local, _ = build_library(config, jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=logging.WARNING) as cluster:
        remote, _ = build_library(config, scheduler=cluster.scheduler_address)
    assert remote.names == local.names
    for a, b in zip(local.funnels, remote.funnels):
        # Clarabel is reproducible to ~1e-9 across processes; the build promises 1e-6.
        np.testing.assert_allclose(a.rho, b.rho, rtol=1e-6)
        assert a.verified == b.verified
    np.testing.assert_array_equal(local.composable, remote.composable)
