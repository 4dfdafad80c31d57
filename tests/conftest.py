"""Fixtures shared by the online test modules.

``lib`` is a small synthetic library (straight, left30, right45); a module that
needs other turns defines its own ``lib``, and ``sections`` follows it.
"""

from __future__ import annotations

import pytest
from conftest_online import DEFAULT_TURNS, make_library

from funnelkit.online.planning.funnels import FunnelGeometry


@pytest.fixture(scope="module")
def lib():
    return make_library({k: DEFAULT_TURNS[k] for k in ("straight", "left30", "right45")})


@pytest.fixture(scope="module")
def geometry(lib):
    return FunnelGeometry(lib)


@pytest.fixture(scope="module")
def sections(geometry):
    return geometry.sections
