"""Running the CLI in a subprocess, and what a bad-input error must look like."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def funnelkit(*args, cwd=ROOT, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "funnelkit", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def assert_one_line_error(result, code, *words):
    """Exit ``code``, exactly one line on stderr, starting 'error:', no traceback."""
    assert result.returncode == code, result.stderr + result.stdout
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:"), lines[0]
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], lines[0]
