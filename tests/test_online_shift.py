"""Shifted funnels (sec. 6.2, :mod:`funnelkit.online.planning.shift`).

Every returned shift is re-checked here independently of the search: the
collision by the checker's QP-only mode (QP (7) for every candidate pair, no
prune) and by sampled points of the funnel's position shadow, the inlet by
``V/rho`` computed from the library's own ``S`` and ``rho`` in a frame built by
hand.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from funnelkit.config.flight import parse_flight_settings
from funnelkit.core.errors import ConfigError
from funnelkit.library.io import read_library
from funnelkit.online.planning import shift as shift_module
from funnelkit.online.planning.collision import CollisionChecker, PlacedFunnel, TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.planner import FunnelPlanner
from funnelkit.online.planning.shift import search_shift
from funnelkit.online.world.forest import Forest

LIBRARY = Path(__file__).resolve().parents[1] / "libraries" / "plane2d.h5"
#: Points per ellipse and per unit of interval time in the sampled shadow check.
SAMPLES = 48


@pytest.fixture(scope="module")
def plane():
    geometry = FunnelGeometry(read_library(LIBRARY))
    return geometry, geometry.checker()


def state():
    return np.array([0.3, 5.0, math.pi / 2 + 0.05, 0.0])


def square(centre, half=0.5):
    return np.array([[-half, -half], [half, -half], [half, half], [-half, half]]) + centre


def independent_inlet(funnel, placement, x):
    """``V/rho`` at time 0 of the placed funnel at ``x``, from ``S(0)``, ``rho(0)``."""
    c, s = math.cos(placement.turn), math.sin(placement.turn)
    rel = x[:2] - np.asarray(placement.position)
    own = np.array(x, dtype=float)
    own[:2] = np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]]) + placement.start
    own[2] = x[2] - placement.turn
    dev = own - funnel.x0[0]
    dev[2] = math.remainder(dev[2], 2 * math.pi)
    return float(dev @ funnel.S[0] @ dev / funnel.rho[0])


def shadow_points(funnel, placement):
    """World points on the boundary of the funnel's position shadow at times
    sampled along every interval (a necessary check: all must miss the trees)."""
    pts = []
    angles = np.linspace(0, 2 * np.pi, SAMPLES, endpoint=False)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for i in range(len(funnel.t) - 1):
        for a in np.linspace(0.0, 1.0, 4):
            S = (1 - a) * funnel.S[i] + a * funnel.S[i + 1]
            rho = (1 - a) * funnel.rho[i] + a * funnel.rho[i + 1]
            W = rho * np.linalg.inv(S)[:2, :2]
            centre = (1 - a) * funnel.x0[i, :2] + a * funnel.x0[i + 1, :2]
            pts.append(centre + circle @ np.linalg.cholesky(W).T)
    own = np.concatenate(pts)
    x = np.zeros((len(own), 4))
    x[:, :2] = own
    return placement.to_world(x)[:, :2]


def inside(points, polygon):
    """Which points lie in the convex CCW polygon."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    cross = edges[None, :, 0] * (points[:, None, 1] - polygon[None, :, 1]) - edges[None, :, 1] * (
        points[:, None, 0] - polygon[None, :, 0])
    return np.all(cross >= 0, axis=1)


def clipping_tree(geometry, funnel, placement, overlap, half=0.5):
    """A square tree (half-side ``half``) ``overlap`` m into the right side of the
    funnel's last section."""
    sec = geometry.sections
    m = int(np.flatnonzero(sec.valid[funnel])[-1])
    o = sec.origin[funnel, m] + sec.delta[funnel, m, :2]
    own = np.zeros(4)
    W = sec.W[funnel, m]
    extreme = W[:, 0] / math.sqrt(W[0, 0])  # the shadow's point of largest own x
    own[:2] = o + extreme + np.array([half - overlap, 0.0])
    return square(placement.to_world(own)[:2], half)


@pytest.mark.parametrize("overlap", [0.02, 0.1])
def test_a_small_shift_clears_a_clipping_tree_and_keeps_the_state_in_the_inlet(plane, overlap):
    geometry, checker = plane
    x, funnel = state(), 0
    placement = geometry.place(funnel, x)
    tree = clipping_tree(geometry, funnel, placement, overlap)
    trees = TreeSet.of(Forest(100.0, (-20, 20, 0, 100), [tree]))
    assert not checker.check([PlacedFunnel(funnel, placement)], trees)[0].clear
    result = search_shift(geometry, checker, funnel, placement, x, trees)
    assert result.found
    moved = result.placement
    f = geometry.library.funnels[funnel]
    assert independent_inlet(f, moved, x) <= 1.0
    qp_only = CollisionChecker(geometry.sections, mode="qp")
    assert qp_only.check([PlacedFunnel(funnel, moved)], trees)[0].clear
    assert not inside(shadow_points(f, moved), tree).any()
    # It is a real move, not the unshifted placement.
    assert moved.position != placement.position or moved.turn != placement.turn


def test_no_shift_when_a_tree_covers_the_inlet(plane):
    geometry, checker = plane
    x, funnel = state(), 0
    placement = geometry.place(funnel, x)
    trees = TreeSet.of(Forest(100.0, (-20, 20, 0, 100), [square(x[:2] + [0.0, 1.0], 1.5)]))
    result = search_shift(geometry, checker, funnel, placement, x, trees)
    assert not result.found and result.placement is None


def test_no_shift_when_the_overlap_exceeds_what_the_inlet_allows(plane):
    geometry, checker = plane
    x, funnel = state(), 0
    placement = geometry.place(funnel, x)
    tree = clipping_tree(geometry, funnel, placement, 1.0)
    trees = TreeSet.of(Forest(100.0, (-20, 20, 0, 100), [tree]))
    assert not search_shift(geometry, checker, funnel, placement, x, trees).found


def test_the_planner_flies_a_shifted_plan_only_when_it_is_clear_and_admits_the_state(
        plane, monkeypatch):
    geometry, checker = plane
    monkeypatch.setattr(shift_module, "MAX_TRIES", geometry.count)  # search every funnel
    x = state()
    # Every funnel's last section is clipped by a small tree on its own right.
    trees = [clipping_tree(geometry, f, geometry.place(f, x), 0.03, 0.1)
             for f in range(geometry.count)]
    tree_set = TreeSet.of(Forest(100.0, (-20, 20, 0, 100), trees))
    plain = FunnelPlanner(geometry, checker, horizon=1).replan(x, tree_set)
    shifted = FunnelPlanner(geometry, checker, horizon=1, shift=True).replan(x, tree_set)
    assert shifted.plan is not None
    step = shifted.plan.steps[0]
    f = geometry.library.funnels[step.funnel]
    assert independent_inlet(f, step.placement, x) <= 1.0
    qp_only = CollisionChecker(geometry.sections, mode="qp")
    assert qp_only.check([step.placed()], tree_set)[0].clear
    # Unshifted, nothing may be flown.
    assert plain.plan is None


def test_shift_is_off_by_default_and_validated():
    assert parse_flight_settings({}).shift is False
    assert parse_flight_settings({"shift": True}).shift is True
    with pytest.raises(ConfigError, match="flight.shift"):
        parse_flight_settings({"shift": "yes"})
