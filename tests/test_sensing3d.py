"""The 3-D sensor: never misses an obstacle in range and field of view; never
reports one beyond range or beyond the pyramid's half-angle."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import minimize

from funnelkit.core import HPolytope
from funnelkit.core.osqp_adapter import OsqpSweptSolver
from funnelkit.online.world.forest3d import Forest3DSettings, generate_forest3d
from funnelkit.online.world.sensing3d import (
    Sensor3D,
    in_cone,
    pyramid_half_angle,
    pyramid_normals,
    sees,
)

SOLVER = OsqpSweptSolver()


def samples_of(poly: HPolytope, rng, count=3000):
    """Points of the polytope: its vertices and random convex combinations."""
    w = rng.dirichlet(np.full(len(poly.vertices), 0.3), size=count)
    return np.vstack([poly.vertices, w @ poly.vertices])


def pyramid_distance(poly, forward, half_angle):
    """Distance from the origin to the polytope inside the pyramid (SLSQP)."""
    m = pyramid_normals(forward, half_angle)
    A, b = np.vstack([poly.A, -m]), np.concatenate([poly.b, np.zeros(len(m))])
    best = math.inf
    for z0 in list(poly.vertices) + [poly.center]:
        res = minimize(lambda z: z @ z, z0, jac=lambda z: 2 * z, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": lambda z: b - A @ z,
                                     "jac": lambda z: -A}], options={"ftol": 1e-12})
        if np.all(A @ res.x <= b + 1e-7):
            best = min(best, float(np.linalg.norm(res.x)))
    return best


@pytest.mark.parametrize("half_angle", [math.radians(30), math.radians(60), math.pi / 2])
def test_no_obstacle_in_range_and_view_is_missed(half_angle):
    rng = np.random.default_rng(int(math.degrees(half_angle)))
    apex, forward, reach = np.zeros(3), np.array([1.0, 0.2, -0.1]), 8.0
    forward /= np.linalg.norm(forward)
    wide = pyramid_half_angle(half_angle)
    seen = 0
    for _ in range(150):
        c = rng.uniform(-10, 10, 3)
        poly = HPolytope.from_vertices(c + rng.normal(size=(8, 3)) * rng.uniform(0.2, 1.5, 3))
        verdict = sees(poly, apex, forward, reach, half_angle, SOLVER)
        pts = samples_of(poly, rng)
        near = np.linalg.norm(pts, axis=1) <= reach
        if np.any(near & in_cone(pts, apex, forward, half_angle)):
            assert verdict, "an obstacle in range and view was not reported"
        if verdict:  # reported: it meets the ball and the pyramid (an independent QP)
            seen += 1
            assert pyramid_distance(poly, forward, half_angle) <= reach * (1 + 1e-5)
    assert 0 < seen < 150
    assert half_angle <= wide <= half_angle + math.radians(2)


def test_the_pyramid_contains_the_cone_and_lies_in_the_wide_cone():
    rng = np.random.default_rng(3)
    f = np.array([0.3, -0.5, 0.8])
    f /= np.linalg.norm(f)
    alpha = math.radians(35)
    m = pyramid_normals(f, alpha)
    d = rng.normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    in_pyramid = np.all(d @ m.T >= 0, axis=1)
    assert np.all(in_pyramid[in_cone(d, 0, f, alpha)])
    assert np.all(in_cone(d[in_pyramid], 0, f, pyramid_half_angle(alpha) + 1e-9))


def test_behind_beyond_and_off_axis_obstacles_are_not_seen():
    cube = HPolytope.from_box([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5])

    def at(p):
        return HPolytope(cube.A, cube.b + cube.A @ np.asarray(p, dtype=float),
                         cube.vertices + p)

    f, r = np.array([1.0, 0, 0]), 10.0
    assert sees(at([5, 0, 0]), np.zeros(3), f, r, math.radians(20), SOLVER)
    assert not sees(at([-5, 0, 0]), np.zeros(3), f, r, math.pi / 2, SOLVER)
    assert not sees(at([10.6, 0, 0]), np.zeros(3), f, r, math.radians(20), SOLVER)
    assert sees(at([10.4, 0, 0]), np.zeros(3), f, r, math.radians(20), SOLVER)
    assert not sees(at([5, 4, 0]), np.zeros(3), f, r, math.radians(20), SOLVER)  # 30 deg off
    assert sees(at([5, 4, 0]), np.zeros(3), f, r, math.radians(45), SOLVER)


def test_the_sensor_accumulates_what_it_has_seen():
    forest = generate_forest3d(Forest3DSettings(density_per_m2=0.15), 5)
    model = SimpleNamespace(position=(0, 1, 2), sensor_direction=lambda x: np.array([1.0, 0, 0]))
    sensor = Sensor3D(forest, 10.0, math.radians(45), model)
    first = sensor.update(np.zeros(6))
    again = sensor.update(np.zeros(6))
    assert len(again) == 0 and set(first) == set(sensor.indices)
    later = sensor.update(np.array([15.0, 0, 0, 0, 0, 0]))
    assert not set(later) & set(first)
    # Brute force over the whole forest: the same obstacles at the start.
    brute = [i for i, o in enumerate(forest.obstacles)
             if sees(o, np.zeros(3), [1.0, 0, 0], 10.0, math.radians(45), SOLVER)]
    assert sorted(first) == brute
