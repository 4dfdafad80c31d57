"""What the hostile-input tests share: the CLI run in this process (as ``main``
runs it, usage errors included), the shape of a refusal, and snapshots that
prove no file changed."""

from __future__ import annotations

import hashlib
from pathlib import Path

from conftest_online import write_synthetic

#: A library with two short funnels: quick to write, read and fly.
TINY_TURNS = {"straight": 0.0, "left20": -20.0}
TINY_YAML = """
forest: {length_m: 20.0, corridor_width_m: 12.0, density_per_m2: 0.02, clear_zone_m: 6.0}
flight: {max_time_s: 4.0, sim_step_s: 0.01, sensor_range_m: 15.0}
"""


def write_tiny_library(path, **kwargs):
    options = {"turns": TINY_TURNS, "samples": 6, "config_yaml": TINY_YAML, **kwargs}
    return write_synthetic(path, **options)


def run_cli(capsys, *args) -> tuple[int, str, str]:
    """``funnelkit ARGS`` in this process: ``(exit code, stdout, stderr)``."""
    from funnelkit.cli import evaluate, figures, offline, online, shipped  # noqa: F401  (register)
    from funnelkit.cli.common import run_app

    capsys.readouterr()
    code = run_app([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_refused(code: int, stderr: str, expected: int = 2, *words: str) -> str:
    """Exit ``expected``, one line on stderr starting ``error:``, no traceback, and
    each of ``words`` in it; returns the line."""
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    assert code == expected, stderr
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error:"), lines[0]
    assert "Traceback" not in stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def snapshot(folder) -> dict:
    """Every file under ``folder`` (relative path -> SHA-256), and every folder."""
    folder = Path(folder)
    out = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        out[key] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "<dir>"
    return out
