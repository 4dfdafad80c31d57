"""CI runs hypothesis derandomized; a local run explores (tests/conftest.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parents[1]


def test_the_loaded_profile_follows_the_ci_variable():
    if os.environ.get("HYPOTHESIS_PROFILE"):
        pytest.skip("a profile was chosen explicitly")
    assert settings.default.derandomize == bool(os.environ.get("CI"))


def test_no_example_database_is_committed():
    assert ".hypothesis/" in (ROOT / ".gitignore").read_text().split()
    tracked = subprocess.run(
        ["git", "ls-files", ".hypothesis"], cwd=ROOT, capture_output=True, text=True
    )
    if tracked.returncode != 0:
        pytest.skip("not a git checkout")
    assert tracked.stdout == ""


def test_ci_true_loads_the_derandomized_profile():
    code = (
        "import sys; sys.path.insert(0, 'tests'); import conftest;"
        "from hypothesis import settings; print(settings.default.derandomize)"
    )
    env = {k: v for k, v in os.environ.items() if k != "HYPOTHESIS_PROFILE"}
    env["CI"] = "true"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"
