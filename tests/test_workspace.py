"""The workspace (online/world/workspace.py): in 2-D exactly today's walls, goal and
placements; in 3-D the box's walls; a forest of the wrong dimension refused."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from funnelkit.config.flight import ForestSettings
from funnelkit.core import RigidMotion
from funnelkit.core.errors import LibraryFormatError
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.models.quad2d import Quad2D
from funnelkit.online.planning.placement import place
from funnelkit.online.world.forest import generate_forest
from funnelkit.online.world.forest3d import Forest3DSettings, generate_forest3d
from funnelkit.online.world.walls import wall_halfplanes
from funnelkit.online.world.workspace import Workspace

PLANE = Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, wind_set="disc"))
#: What the 3-D quadrotor will declare (its model is being written elsewhere).
QUAD3D = SimpleNamespace(name="quad3d", position=(0, 1, 2), vertical_axis=2, progress_axis=0,
                         placements=("shift-xyz-yaw", "shift-xyz"), heading_index=5,
                         body_radius=0.25)


@pytest.mark.parametrize("model", [PLANE, Quad2D()], ids=["plane", "quad2d"])
def test_in_2d_the_workspace_is_todays_forest(model):
    forest = generate_forest(ForestSettings(), 4, model.progress_axis)
    ws = Workspace.of(model, forest)
    assert ws.dimension == 2 and ws.vertical_axis is None and ws.body_radius == 0.0
    assert np.array_equal(ws.walls, forest.walls)
    assert np.array_equal(ws.walls, wall_halfplanes(forest.bounds, forest.lateral_axis))
    points = np.random.default_rng(0).uniform(-40, 110, (200, 2))
    assert np.array_equal(ws.wall_distance(points), forest.wall_distance(points))
    assert ws.goal == forest.goal_y and ws.progress_axis == forest.progress_axis
    assert np.array_equal(ws.reached_goal(points), points[:, forest.progress_axis] >= forest.goal)
    assert np.array_equal(ws.goal_region().point_in_set(points), ws.reached_goal(points))


def test_in_2d_a_placement_is_todays_rigid_motion():
    forest = generate_forest(ForestSettings(), 4)
    ws = Workspace.of(PLANE, forest)
    rng = np.random.default_rng(1)
    for _ in range(20):
        start = np.array([*rng.normal(size=2), rng.uniform(-3, 3), 0.0])
        pose = (*rng.normal(size=2) * 10, rng.uniform(-3, 3))
        today = place(start, pose, "shift-xy-heading", PLANE.heading_index)
        motion = ws.motion(start[:2], pose[:2], -today.turn, "shift-xy-heading")
        p = rng.normal(size=(5, 2))
        assert np.allclose(motion.apply(p), today.to_world(p))
        assert np.allclose(motion.inverse().apply(p), today.to_own(p))
    with pytest.raises(ValueError, match="does not turn"):
        ws.motion([0, 0], [1, 1], 0.2, "shift-xy")
    assert not Workspace.of(Quad2D(), generate_forest(ForestSettings(), 4, 0)).turns("shift-xy")


def test_in_3d_every_bound_a_flight_could_leave_by_is_a_wall():
    forest = generate_forest3d(Forest3DSettings(), 2)
    ws = Workspace.of(QUAD3D, forest)
    assert ws.dimension == 3 and ws.vertical_axis == 2 and len(ws.walls) == 5
    assert ws.body_radius == 0.25
    assert ws.wall_distance(np.zeros(3)) > 0
    x0, x1, y0, y1, z0, z1 = forest.bounds
    for p in ([x0, 0, 0], [5, y0, 0], [5, y1, 0], [5, 0, z0], [5, 0, z1]):
        assert ws.wall_distance(np.array(p, dtype=float)) == 0.0
    motion = ws.motion([0, 0, 0], [1, 2, 3], math.pi / 2, "shift-xyz-yaw")
    assert isinstance(motion, RigidMotion)
    assert np.allclose(motion.apply([1.0, 0, 0]), [1, 3, 3])  # x turned to y, height kept


def test_a_forest_of_the_other_dimension_or_axis_is_refused_in_one_line():
    flat = generate_forest(ForestSettings(), 4, 0)
    solid = generate_forest3d(Forest3DSettings(), 2)
    for model, forest, words in ((PLANE, solid, "3-D forest; the plane2d model flies in 2-D"),
                                 (QUAD3D, flat, "2-D forest; the quad3d model flies in 3-D"),
                                 (PLANE, flat, "progressing along x")):
        with pytest.raises(LibraryFormatError, match=words) as info:
            Workspace.of(model, forest)
        assert "\n" not in str(info.value) and info.value.exit_code == 2
