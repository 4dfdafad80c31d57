"""Placing funnels by rigid motions: checked against the true dynamics."""

from __future__ import annotations

import math

import numpy as np
from conftest_online import PLANE_HEADING
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.online.planning.funnels import place_batch
from funnelkit.online.planning.placement import halfplanes_to_own, place

PLANE = Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, wind_set="disc"))
#: RK4 at 1 ms over 1.5 s; both runs take the same steps, so they agree to rounding.
STEP = 1e-3
AGREE = 1e-8

poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-math.pi, math.pi))


def integrate(x, wind_of, u_of, steps=1500):
    x = np.array(x, dtype=float)
    out = [x]
    for k in range(steps):
        t = k * STEP
        theta = np.array([10.2, *wind_of(t)])
        u = np.array([u_of(t)])

        def f(z):
            return PLANE.dynamics_array(z, u, theta)

        k1 = f(x)
        k2 = f(x + 0.5 * STEP * k1)
        k3 = f(x + 0.5 * STEP * k2)
        k4 = f(x + STEP * k3)
        x = x + STEP / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


@given(poses, st.floats(-3.0, 3.0))
@settings(max_examples=25, deadline=None)
def test_a_placed_trajectory_is_a_trajectory_of_the_true_dynamics(pose, amplitude):
    """Fly the same input from an own-frame start and from its placed image; the
    world run must be the placed own-frame run (with the wind turned along)."""
    start = np.array([0.0, 0.0, math.pi / 2, 0.1])
    placement = place(start, pose, "shift-xy-heading", PLANE_HEADING)

    def u_of(t):
        return amplitude * math.sin(3.0 * t)

    def wind_own(t):
        return np.array([0.2 * math.cos(t), -0.1])

    own = integrate(start, wind_own, u_of)
    world = integrate(
        placement.to_world(start), lambda t: placement.vector_to_world(wind_own(t)), u_of
    )
    assert np.max(np.abs(placement.to_world(own) - world)) < AGREE
    placed = placement.to_world(start)
    assert np.allclose(placed[:2], pose[:2], atol=1e-9)
    assert abs(math.remainder(placed[2] - pose[2], 2 * math.pi)) < 1e-12


def test_turning_the_heading_turns_the_velocity_clockwise():
    start = np.array([0.0, 0.0, math.pi / 2, 0.0])
    placement = place(start, (0.0, 0.0, math.pi / 2 + 0.3), "shift-xy-heading", PLANE_HEADING)
    ahead = placement.to_world(np.array([0.0, 1.0]))  # one metre along +y in the own frame
    # Clockwise by 0.3 rad from +y: towards +x.
    assert np.allclose(ahead, [math.sin(0.3), math.cos(0.3)])
    velocity = np.array([-math.cos(math.pi / 2 + 0.3), math.sin(math.pi / 2 + 0.3)])
    assert np.allclose(velocity, ahead)


def test_translation_only_placement_keeps_the_heading():
    start = np.array([0.0, 0.0, math.pi / 2, 0.0])
    placement = place(start, (3.0, 4.0, 2.0), "shift-xy", PLANE_HEADING)
    assert placement.turn == 0.0
    assert np.allclose(placement.to_world(np.array([1.0, 2.0, 1.5, 0.2])), [4.0, 6.0, 1.5, 0.2])


@given(poses, st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=1, max_size=8))
@settings(max_examples=40, deadline=None)
def test_round_trips_half_planes_and_batched_placement_agree(pose, points):
    start = np.array([0.5, -1.0, 1.2, 0.0])
    placement = place(start, pose, "shift-xy-heading", PLANE_HEADING)
    p = np.array(points)
    assert np.allclose(placement.to_own(placement.to_world(p)), p, atol=1e-9)
    normals = np.array([[1.0, 0.0], [0.0, 1.0], [-0.6, 0.8]])
    offsets = np.array([1.0, -2.0, 0.5])
    own_n, own_b = halfplanes_to_own(placement, normals, offsets)
    world = placement.to_world(p)
    assert np.allclose(world @ normals.T - offsets, p @ own_n.T - own_b, atol=1e-9)

    class Sections:
        start = np.array([[0.5, -1.0, 1.2, 0.0]])
        end = np.array([[2.0, 8.0, 1.5, 0.0]])

    turn, st_, position, end = place_batch(Sections, True, np.array([pose]), np.array([0]),
                                           PLANE_HEADING)
    assert math.isclose(turn[0], placement.turn, abs_tol=1e-12)
    assert np.allclose(end[0, :2], placement.to_world(Sections.end[0])[:2])
