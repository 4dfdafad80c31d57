"""One row per registered model for the conformance suite (test_model_conformance.py).

A row says what the :class:`Model` interface does not (yet) say of itself: how
to build instances (one per uncertainty variant worth checking), the true
uncertainty set written out independently of the model's vertices (members,
extreme points and near misses), the typical size of states and of funnel
deviations, and how the pipeline places the model (:mod:`funnelkit.online.planning.placement`).
Adding a model to :data:`funnelkit.models.MODELS` means adding its rows to
:data:`CASES`; the suite fails for a registered model that has none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from funnelkit.models.base import Model
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds, plane_uncertainty_description
from funnelkit.models.quad2d import Quad2D
from funnelkit.models.quad3d import Quad3D
from funnelkit.offline.verify import random_extreme_uncertainty, worst_case_uncertainty
from funnelkit.online.planning.placement import place, pose_of


@dataclass(frozen=True)
class Frame:
    """A placement: own-frame states and disturbances into the world, and back."""

    to_world: Callable[[np.ndarray], np.ndarray]
    to_own: Callable[[np.ndarray], np.ndarray]
    theta_to_world: Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ModelCase:
    """One model instance and the independent description of its uncertainty."""

    label: str
    model: Model
    #: Typical |state| per coordinate for random states (angular ones are uniform).
    state_scale: np.ndarray
    #: Typical funnel half-widths per coordinate (units of the state).
    deviation_scale: np.ndarray
    #: Typical |input - input_centre| per input.
    input_scale: np.ndarray
    #: ``members(rng, k)``: points of the true set, spread through it.
    members: Callable[[np.random.Generator, int], np.ndarray]
    #: ``extremes(rng, k)``: extreme points of the true set (its whole boundary if curved).
    extremes: Callable[[np.random.Generator, int], np.ndarray]
    #: ``outsiders(rng, k)``: points just outside the true set.
    outsiders: Callable[[np.random.Generator, int], np.ndarray]
    #: The set's own membership test (the one the pipeline uses).
    contains: Callable[[np.ndarray], bool]
    #: How far (in ``contains``' absolute tolerance) a vertex of ``theta_vertices(0)``
    #: may lie outside the set: zero for a polytope, more for a circumscribed curve.
    vertex_excess: float
    #: ``linearize``'s ``D`` is ``df/dtheta[:, disturbance_columns]``.
    disturbance_columns: tuple[int, ...]
    #: The placement modes the pipeline allows for this instance.
    placement_modes: tuple[str, ...]
    #: ``frame_at(mode, start, x)``: the placement putting a funnel that starts
    #: at own-frame ``start`` at the world state ``x`` (its pose).
    frame_at: Callable[[str, np.ndarray, np.ndarray], Frame]
    #: Optional: Monte Carlo's worst case ``(x, grad_V) -> theta`` maximising grad_V . f.
    worst_case: Callable | None = None
    #: Optional: Monte Carlo's random extreme points ``(rng, k) -> thetas``.
    random_extremes: Callable | None = None
    #: Optional: the S-procedure description ``extra -> (active, centre, radius, W_j)``.
    sprocedure: Callable | None = None
    #: Where random inputs are centred (zero when None).
    input_centre_at: np.ndarray | None = None
    #: Typical size of a feedback gain's entries (random ``K`` for the remainder checks).
    gain_scale: float = 1.0
    #: Half-range of the uniform draw of each angular coordinate (pi where None):
    #: smaller for a pitch that must stay away from gimbal lock.
    angle_range: np.ndarray | None = None
    #: RK4 steps and input amplitude of the open-loop runs (the suite's defaults
    #: where None): shorter and gentler for a plant whose open-loop runs soon
    #: reach a singularity (the quadrotor's pitch of pi/2).
    run_steps: int | None = None
    run_input_scale: np.ndarray | None = None

    @property
    def input_centre(self) -> np.ndarray:
        if self.input_centre_at is None:
            return np.zeros(self.model.n_inputs)
        return np.asarray(self.input_centre_at, dtype=float)


# -- plane2d ---------------------------------------------------------------------

#: Speeds just outside the interval, winds just outside the disc or interval.
PLANE_OUTSIDE = 1e-3


def _plane_frame_at(mode: str, start: np.ndarray, x: np.ndarray) -> Frame:
    heading = Plane2D.heading_index
    p = place(start, pose_of(x, heading), mode, heading=heading)

    def theta_to_world(theta):
        theta = np.asarray(theta, dtype=float)
        return np.concatenate([theta[..., :1], p.vector_to_world(theta[..., 1:])], axis=-1)

    return Frame(to_world=p.to_world, to_own=p.to_own, theta_to_world=theta_to_world)


def plane_case(label: str, wind_set: str, wind_min: float, wind_max: float) -> ModelCase:
    """The paper's plane: theta = (v, d_x, d_y), v in [v_min, v_max] and the wind
    d in the disc of radius max(|wind_min|, |wind_max|) or in [wind_min, wind_max] x {0}."""
    v_min, v_max = 9.5, 10.5
    bounds = UncertaintyBounds(10.0, v_min, v_max, wind_min, wind_max, wind_set=wind_set)
    model = Plane2D(bounds, input_min=[-20.0], input_max=[20.0])
    radius = max(abs(wind_min), abs(wind_max))
    disc = wind_set == "disc"

    def winds(rng, k, on_boundary):
        if disc:
            angle = rng.uniform(0.0, 2.0 * math.pi, k)
            r = radius * (np.ones(k) if on_boundary else np.sqrt(rng.uniform(0.0, 1.0, k)))
            return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1)
        if on_boundary:
            dx = rng.choice([wind_min, wind_max], k)
        else:
            dx = rng.uniform(wind_min, wind_max, k)
        return np.stack([dx, np.zeros(k)], axis=1)

    def members(rng, k):
        return np.column_stack([rng.uniform(v_min, v_max, k), winds(rng, k, False)])

    def extremes(rng, k):
        return np.column_stack([rng.choice([v_min, v_max], k), winds(rng, k, True)])

    def outsiders(rng, k):
        out = members(rng, k)
        speed = rng.uniform(size=k) < 0.5
        ends = rng.choice([v_min - PLANE_OUTSIDE, v_max + PLANE_OUTSIDE], k)
        out[speed, 0] = ends[speed]
        wind = ~speed
        if disc:
            angle = rng.uniform(0.0, 2.0 * math.pi, wind.sum())
            unit = np.stack([np.cos(angle), np.sin(angle)], axis=1)
            out[wind, 1:] = (radius + PLANE_OUTSIDE) * unit
        else:
            past = rng.choice([wind_min - PLANE_OUTSIDE, wind_max + PLANE_OUTSIDE], k)
            lateral = rng.choice([-PLANE_OUTSIDE, PLANE_OUTSIDE], k)
            sideways = rng.uniform(size=k) < 0.5
            out[wind & ~sideways, 1] = past[wind & ~sideways]
            out[wind & sideways, 2] = lateral[wind & sideways]
        return out

    n_polygon = bounds.disc_polygon_vertices
    return ModelCase(
        label=label,
        model=model,
        state_scale=np.array([20.0, 20.0, math.pi, 1.0]),
        deviation_scale=np.array([0.5, 0.5, 0.35, 1.0]),
        input_scale=np.array([5.0]),
        members=members,
        extremes=extremes,
        outsiders=outsiders,
        contains=bounds.contains,
        # A regular polygon circumscribing a circle of radius R has its vertices
        # at R / cos(pi / n).
        vertex_excess=radius * (1.0 / math.cos(math.pi / n_polygon) - 1.0) if disc else 0.0,
        disturbance_columns=(1, 2, 0) if disc else (1, 0),
        # A rotated x-interval wind is not an x-interval wind (config refuses it).
        placement_modes=("shift-xy-heading", "shift-xy") if disc else ("shift-xy",),
        frame_at=_plane_frame_at,
        worst_case=lambda x, grad: worst_case_uncertainty(model, x, grad),
        random_extremes=lambda rng, k: random_extreme_uncertainty(model.uncertainty, k, rng),
        sprocedure=lambda extra: plane_uncertainty_description(model, extra),
    )


# -- quad2d ----------------------------------------------------------------------

#: Disturbances just outside the disc.
QUAD_OUTSIDE = 1e-3


def _quad_frame_at(mode: str, start: np.ndarray, x: np.ndarray) -> Frame:
    # No heading: placements translate in x-z only, and the disturbance
    # acceleration (a free vector of that plane) goes along unchanged.
    p = place(start, pose_of(x, None), mode, heading=None)
    return Frame(to_world=p.to_world, to_own=p.to_own, theta_to_world=p.vector_to_world)


def quad_case(label: str, disturbance_radius: float, input_scale: float,
              gain_scale: float) -> ModelCase:
    """The planar quadrotor: theta = (d_x, d_z), a disturbance acceleration in the
    disc of radius ``disturbance_radius``; random thrusts about hover, spread by
    ``input_scale`` (N), and random gains of entries ``gain_scale``."""
    model = Quad2D(disturbance_radius=disturbance_radius)
    radius = disturbance_radius

    def disc(rng, k, r):
        angle = rng.uniform(0.0, 2.0 * math.pi, k)
        return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1)

    def members(rng, k):
        return disc(rng, k, radius * np.sqrt(rng.uniform(0.0, 1.0, k)))

    def extremes(rng, k):
        return disc(rng, k, radius * np.ones(k))

    def outsiders(rng, k):
        return disc(rng, k, (radius + QUAD_OUTSIDE) * np.ones(k))

    n_polygon = 8
    return ModelCase(
        label=label,
        model=model,
        state_scale=np.array([20.0, 20.0, math.pi, 2.0, 2.0, 1.0]),
        deviation_scale=np.array([0.5, 0.5, 0.35, 0.5, 0.5, 1.0]),
        # Thrusts about hover (m g / 2 = 2.4 N per rotor).
        input_scale=np.full(2, input_scale),
        input_centre_at=np.full(2, 0.5 * model.m * model.g),
        gain_scale=gain_scale,
        members=members,
        extremes=extremes,
        outsiders=outsiders,
        contains=model.uncertainty.contains,
        vertex_excess=radius * (1.0 / math.cos(math.pi / n_polygon) - 1.0),
        disturbance_columns=(0, 1),
        placement_modes=("shift-xy",),
        frame_at=_quad_frame_at,
        worst_case=lambda x, grad: worst_case_uncertainty(model, x, grad),
        random_extremes=lambda rng, k: random_extreme_uncertainty(model.uncertainty, k, rng),
    )


# -- quad3d ----------------------------------------------------------------------

#: Disturbances just outside the ball.
QUAD3D_OUTSIDE = 1e-3


def _quad3d_frame_at(mode: str, start: np.ndarray, x: np.ndarray) -> Frame:
    """Translation in x, y and z taking ``start``'s position to ``x``'s (written
    here, not taken from placement.py, which is 2-D); ``d`` goes along unchanged."""
    if mode != "shift-xy":
        raise ValueError(f"quad3d is placed by translation only, not {mode!r}")
    shift = np.zeros(12)
    shift[:3] = np.asarray(x, float)[:3] - np.asarray(start, float)[:3]

    def identity(theta):
        return np.asarray(theta, dtype=float)

    return Frame(to_world=lambda y: np.asarray(y, float) + shift,
                 to_own=lambda y: np.asarray(y, float) - shift, theta_to_world=identity)


def quad3d_case(label: str, disturbance_radius: float, input_scale: float,
                gain_scale: float, deviation_factor: float = 1.0) -> ModelCase:
    """Drake's quadrotor: theta = d, a disturbance acceleration in the ball of radius
    ``disturbance_radius``; random commands about hover, spread by ``input_scale``,
    random gains of entries ``gain_scale``, and funnels ``deviation_factor`` times
    the typical size."""
    model = Quad3D(disturbance_radius=disturbance_radius)
    radius = disturbance_radius

    def sphere(rng, k, r):
        z = rng.normal(size=(k, 3))
        return np.asarray(r)[:, None] * z / np.linalg.norm(z, axis=1, keepdims=True)

    def members(rng, k):
        return sphere(rng, k, radius * rng.uniform(0.0, 1.0, k) ** (1.0 / 3.0))

    def extremes(rng, k):
        return sphere(rng, k, radius * np.ones(k))

    def outsiders(rng, k):
        return sphere(rng, k, (radius + QUAD3D_OUTSIDE) * np.ones(k))

    # The icosahedron's vertices are 1.258 times its inscribed ball's radius away.
    golden = (1.0 + math.sqrt(5.0)) / 2.0
    vertex_ratio = math.sqrt(1.0 + golden**2) / (golden**2 / math.sqrt(3.0))
    return ModelCase(
        label=label,
        model=model,
        state_scale=np.array([20.0] * 3 + [1.0] * 3 + [2.0] * 3 + [1.0] * 3),
        deviation_scale=deviation_factor * np.array([0.5] * 3 + [0.35] * 3 + [0.5] * 3
                                                    + [1.0] * 3),
        # Commands about hover (m g / 4 = 1.9 per rotor).
        input_scale=np.full(4, input_scale),
        input_centre_at=model.input_reference(),
        gain_scale=gain_scale,
        # Roll and yaw anywhere; pitch away from +-pi/2, where the rpy rates are singular.
        angle_range=np.array([0.0] * 3 + [math.pi, 1.0, math.pi] + [0.0] * 6),
        # 0.3 s of open loop with differential commands of 0.01 (1 rad/s^2 about x).
        run_steps=30,
        run_input_scale=np.full(4, 0.01),
        members=members,
        extremes=extremes,
        outsiders=outsiders,
        contains=model.uncertainty.contains,
        vertex_excess=radius * (vertex_ratio - 1.0),
        disturbance_columns=(0, 1, 2),
        placement_modes=("shift-xy",),
        frame_at=_quad3d_frame_at,
        worst_case=lambda x, grad: worst_case_uncertainty(model, x, grad),
        random_extremes=lambda rng, k: random_extreme_uncertainty(model.uncertainty, k, rng),
    )


#: Each registered model's cases.  The zero-radius disc leaves the remainder
#: alone in the disturbance polygon, so its bound is checked with no wind to hide it.
CASES: dict[str, list[ModelCase]] = {
    "plane2d": [
        plane_case("plane2d-disc", "disc", -0.3, 0.3),
        plane_case("plane2d-calm-disc", "disc", 0.0, 0.0),
        plane_case("plane2d-interval", "x-interval", -0.3, 0.3),
        plane_case("plane2d-skew-interval", "x-interval", -0.1, 0.4),
    ],
    # The quadrotor's thrust multiplies the remainder; its bounds add the largest
    # thrust on the set to the terms, so they are tight where the thrust is
    # nearly steady (small gains): the calm case, where the bounds must be reached.
    "quad2d": [
        quad_case("quad2d-disc", 0.5, input_scale=2.5, gain_scale=1.0),
        quad_case("quad2d-calm-disc", 0.0, input_scale=0.5, gain_scale=0.05),
    ],
    # Its remainder falls on the angular accelerations too, which no radius of d
    # covers: it has the per-row bound (taylor_error_bound) instead.  The bound adds
    # each trig factor's Lagrange remainder at its worst point, so it is tight
    # where those points meet: small funnels with nearly steady thrust (the calm
    # case, where samples reach 90% of it at order 1).
    "quad3d": [
        quad3d_case("quad3d-ball", 0.4, input_scale=0.5, gain_scale=0.3),
        quad3d_case("quad3d-calm-ball", 0.0, input_scale=0.2, gain_scale=0.05,
                    deviation_factor=0.5),
    ],
}
