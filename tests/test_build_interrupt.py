"""Ctrl-C stops a parallel build within seconds, its worker processes included
(issue 16): the workers do not finish their funnels first."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from funnelkit.core.executor import run_jobs

ROOT = Path(__file__).resolve().parents[1]
#: Generous: an uninterrupted funnel of the config below takes about 45 s per worker.
RETURN_WITHIN_S = 15.0
#: The parent waits this long after its workers exist, so that they are mid-funnel.
WORKING_S = 4.0


def _children(pid: int) -> set[int]:
    """The live (not zombie) child processes of ``pid``, from /proc."""
    out = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.add(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _slow_config(path: Path) -> Path:
    """The default plane's config with three funnels that are not mirror images:
    three jobs of about 45 s each."""
    text = (ROOT / "configs" / "plane2d.yaml").read_text()
    start, end = text.index("  library:\n"), text.index("controller:")
    library = (
        "  library:\n"
        "    - {name: straight, end: [0.0, 10.0, 1.570796, 0.0]}\n"
        "    - {name: right10, end: [0.8716, 9.9619, 1.745329, 0.0]}\n"
        "    - {name: right20, end: [1.7365, 9.8481, 1.919862, 0.0]}\n"
    )
    path.write_text(text[:start] + library + text[end:])
    return path


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_ctrl_c_stops_a_parallel_build_and_its_workers_within_seconds(tmp_path):
    config = _slow_config(tmp_path / "three.yaml")
    out = tmp_path / "three.h5"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    build = subprocess.Popen(
        [sys.executable, "-m", "funnelkit", "build", str(config), "--jobs", "2", "-o", str(out)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(_children(build.pid)) < 2 and build.poll() is None:
            assert time.monotonic() < deadline, "the build started no workers"
            time.sleep(0.1)
        time.sleep(WORKING_S)
        workers = _children(build.pid)
        assert len(workers) >= 2 and build.poll() is None
        build.send_signal(signal.SIGINT)  # the parent only, as the issue reported
        sent = time.monotonic()
        _, err = build.communicate(timeout=RETURN_WITHIN_S)
        waited = time.monotonic() - sent
    finally:
        if build.poll() is None:
            os.killpg(build.pid, signal.SIGKILL)
            build.wait()
    assert build.returncode == 130, err
    assert err.strip() == "interrupted", err
    assert waited < RETURN_WITHIN_S
    assert not out.exists()
    survivors = [pid for pid in workers if _alive(pid)]
    assert not survivors, f"worker processes {survivors} outlived the build"


def _nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


@pytest.mark.parametrize("stop", ["interrupt", "close"])
def test_a_stopped_pool_keeps_what_it_yielded_and_ends_its_workers(stop):
    before = {p.pid for p in multiprocessing.active_children()}
    jobs = run_jobs(_nap, [0.0, 60.0, 60.0], jobs=2)
    index, value = next(jobs)  # the quick job: the caller has it (a checkpoint)
    assert (index, value) == (0, 0.0)
    workers = [p for p in multiprocessing.active_children() if p.pid not in before]
    assert len(workers) == 2
    start = time.monotonic()
    if stop == "interrupt":
        with pytest.raises(KeyboardInterrupt):
            jobs.throw(KeyboardInterrupt)
    else:
        jobs.close()
    assert time.monotonic() - start < RETURN_WITHIN_S
    assert not any(w.is_alive() for w in workers)
