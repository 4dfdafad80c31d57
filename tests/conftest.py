"""Fixtures shared by the online test modules.

``lib`` is a small synthetic library (straight, left30, right45); a module that
needs other turns defines its own ``lib``, and ``sections`` follows it.

Hypothesis profiles: ``ci`` (loaded when the environment variable ``CI`` is
set, as ``.ci/run`` is run) is derandomized, so every CI run tries the same
examples and a failure there is one anybody can reproduce; ``dev`` (the
default) explores new random examples on every run and prints the blob that
reproduces a failure.  ``HYPOTHESIS_PROFILE`` picks one explicitly.
"""

from __future__ import annotations

import os

import pytest
from conftest_online import DEFAULT_TURNS, make_library
from hypothesis import settings

from funnelkit.online.planning.funnels import FunnelGeometry

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("dev", print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


@pytest.fixture(scope="module")
def lib():
    return make_library({k: DEFAULT_TURNS[k] for k in ("straight", "left30", "right45")})


@pytest.fixture(scope="module")
def geometry(lib):
    return FunnelGeometry(lib)


@pytest.fixture(scope="module")
def sections(geometry):
    return geometry.sections
