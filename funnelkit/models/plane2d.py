"""The paper's plane (eq. 9): state [x, y, psi, psidot], input yaw acceleration.

    xdot = -v cos(psi) + w_x,  ydot = v sin(psi) + w_y,  psi' = psidot,  psidot' = u

with the speed v uncertain and a cross-wind.  The uncertainty vector is
``theta = (v, d_x, d_y)``: ``d`` is an additive velocity disturbance holding
the wind (``d_y = 0`` for the paper's x-interval wind) and, in verification,
the bound on the Taylor remainder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funnelkit.core.limits import MAX_DISC_VERTICES
from funnelkit.core.polynomial import Polynomial, trig_taylor
from funnelkit.models.base import Mirror, Model, TaylorParts
from funnelkit.models.uncertainty import DISTURBANCE_SETS, UncertaintySet


@dataclass(frozen=True)
class UncertaintyBounds:
    """The plane's parameters: bounds of the uncertain speed (m/s) and cross-wind (m/s)."""

    v_nominal: float
    v_min: float
    v_max: float
    wind_min: float
    wind_max: float
    wind_set: str = "x-interval"  # or "disc": a wind vector of norm <= max(|wind_min|, |wind_max|)
    disc_polygon_vertices: int = 8

    @property
    def wind_radius(self) -> float:
        return max(abs(self.wind_min), abs(self.wind_max))

    def contains(self, theta, tol: float = 1e-9) -> bool:
        """Is ``theta = (v, w_x, w_y)`` in the set (the true set, not a polygon)?"""
        return uncertainty_set(self).contains(theta, tol)


def uncertainty_set(b: UncertaintyBounds) -> UncertaintySet:
    """``theta = (v, d_x, d_y)``: the speed interval times the wind set."""
    return UncertaintySet(
        names=("v",),
        lower=(b.v_min,),
        nominal_values=(b.v_nominal,),
        upper=(b.v_max,),
        disturbance=b.wind_set,
        radius=b.wind_radius,
        d_min=b.wind_min,
        d_max=b.wind_max,
        polygon_vertices=b.disc_polygon_vertices,
    )


class Plane2D(Model):
    name = "plane2d"
    state_names = ("x", "y", "psi", "psidot")
    input_names = ("u",)
    cyclic = (True, True, True, False)
    angular = (False, False, True, False)
    position = (0, 1)
    position_labels = ("x [m]", "y [m]")
    heading_index = 2
    placements = ("shift-xy-heading", "shift-xy")
    progress_axis = 1
    disturbance_names = ("wind_x", "wind_y")
    #: Defaults of the build config's model-shaped entries.
    config_defaults = {
        "start": (0.0, 0.0, math.pi / 2, 0.0),
        "Q": (10.0, 0.1, 10.0, 1.0),
        "S_T": (100.0, 0.5, 100.0, 300.0),
        "x0_des": (0.02, 0.02, 0.02, 0.4),
        "shape_weights": (1.0, 1.0, 100.0, 1.0),
        "state_bounds": {"psidot": 3.0},
    }
    state_bound_keys = {"psidot": "psidot_bound"}
    parameter_kinds = {
        "v_nominal": "real", "v_min": "real", "v_max": "real",
        "wind_min": "real", "wind_max": "real", "wind_set": "text",
    }

    def __init__(self, bounds: UncertaintyBounds, input_min=None, input_max=None):
        super().__init__(input_min, input_max)
        self.bounds = bounds
        self._uncertainty = uncertainty_set(bounds)

    @property
    def uncertainty(self) -> UncertaintySet:
        return self._uncertainty

    def parameters(self) -> dict:
        b = self.bounds
        return {"v_nominal": b.v_nominal, "v_min": b.v_min, "v_max": b.v_max,
                "wind_min": b.wind_min, "wind_max": b.wind_max, "wind_set": b.wind_set}

    @classmethod
    def from_parameters(cls, parameters: dict, input_min, input_max) -> "Plane2D":
        p = parameters
        if not 0.0 < p["v_min"] <= p["v_nominal"] <= p["v_max"]:
            raise ValueError(f"v_nominal: expected 0 < v_min <= v_nominal <= v_max, found "
                             f"{p['v_min']:g}, {p['v_nominal']:g}, {p['v_max']:g}")
        if not p["wind_min"] <= 0.0 <= p["wind_max"]:
            raise ValueError(f"wind_min: expected wind_min <= 0 <= wind_max, found "
                             f"{p['wind_min']:g}, {p['wind_max']:g}")
        if p["wind_set"] not in DISTURBANCE_SETS:
            raise ValueError(f"wind_set: expected 'x-interval' or 'disc', found {p['wind_set']!r}")
        bounds = UncertaintyBounds(**{k: p[k] for k in cls.parameter_kinds},
                                   disc_polygon_vertices=int(p.get("disc_polygon_vertices", 8)))
        return cls(bounds, input_min=input_min, input_max=input_max)

    @classmethod
    def config_parameters(cls, parameters, uncertainty) -> dict:
        unc = uncertainty
        out = {
            "v_nominal": unc.number("v_nominal", 10.0, positive=True),
            "v_min": unc.number("v_min", 9.5, positive=True),
            "v_max": unc.number("v_max", 10.5, positive=True),
            "wind_min": unc.number("wind_min", -0.3),
            "wind_max": unc.number("wind_max", 0.3),
            "wind_set": unc.choice("wind_set", DISTURBANCE_SETS, "disc"),
            "disc_polygon_vertices": unc.integer("disc_polygon_vertices", 8, minimum=3,
                                                 maximum=MAX_DISC_VERTICES),
        }
        if not out["v_min"] <= out["v_nominal"] <= out["v_max"]:
            raise ValueError("v_nominal: expected v_min <= v_nominal <= v_max")
        if not out["wind_min"] <= 0.0 <= out["wind_max"]:
            raise ValueError("wind_min: expected wind_min <= 0 <= wind_max")
        return out

    def nominal_speed(self) -> float:
        return float(self.bounds.v_nominal)

    def sensor_direction(self, x) -> np.ndarray:
        """The velocity direction ``(-cos psi, sin psi)`` (eq. 9)."""
        return np.array([-math.cos(x[2]), math.sin(x[2])])

    def speed_bound(self, x) -> float:
        return float(self.bounds.v_max + self.bounds.wind_radius)

    def uncertainty_gain(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        psi = x[..., 2]
        G = np.zeros(x.shape[:-1] + (4, 3))
        G[..., 0, 0], G[..., 1, 0] = -np.cos(psi), np.sin(psi)
        G[..., 0, 1] = G[..., 1, 2] = 1.0
        return G

    def dynamics(self, x, u, theta, ops=np):
        v, dx, dy = theta[0], theta[1], theta[2]
        psi = x[2]
        return [
            -v * ops.cos(psi) + dx,
            v * ops.sin(psi) + dy,
            x[3],
            u[0],
        ]

    def dynamics_array(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Vectorised numpy dynamics: ``x (..., 4)``, ``u (..., 1)``, ``theta (..., 3)``."""
        v, dx, dy = theta[..., 0], theta[..., 1], theta[..., 2]
        psi = x[..., 2]
        return np.stack(
            [-v * np.cos(psi) + dx, v * np.sin(psi) + dy, x[..., 3], u[..., 0]], axis=-1
        )

    def disturbance_polygon(self, extra: float = 0.0) -> np.ndarray:
        """Vertices (k, 2) of a polygon containing every additive velocity disturbance."""
        return self.uncertainty.disturbance_polygon(extra)

    def mirror(self):
        # Reflection in the y axis: x -> -x, psi -> pi - psi, psidot -> -psidot,
        # u -> -u, wind (d_x, d_y) -> (-d_x, d_y).  The dynamics commute with it
        # and the disc (and its regular polygon, vertex 0 on the x axis) is
        # symmetric, so a funnel's image is a funnel of the mirrored trajectory.
        if self.bounds.wind_set != "disc" and self.bounds.wind_min != -self.bounds.wind_max:
            return None
        return Mirror(
            state_scale=np.array([-1.0, 1.0, -1.0, -1.0]),
            state_offset=np.array([0.0, 0.0, math.pi, 0.0]),
            input_scale=np.array([-1.0]),
            theta_scale=np.array([1.0, -1.0, 1.0]),
        )

    def linearize(self, x0: np.ndarray, u0: np.ndarray):
        psi = x0[2]
        v = self.bounds.v_nominal
        A = np.zeros((4, 4))
        A[0, 2] = v * math.sin(psi)
        A[1, 2] = v * math.cos(psi)
        A[2, 3] = 1.0
        B = np.array([[0.0], [0.0], [0.0], [1.0]])
        speed = [-math.cos(psi), math.sin(psi), 0.0, 0.0]
        if self.bounds.wind_set == "disc":
            D = np.array([[1.0, 0.0, speed[0]], [0.0, 1.0, speed[1]], [0, 0, 0], [0, 0, 0]])
        else:
            D = np.array([[1.0, speed[0]], [0.0, speed[1]], [0.0, 0.0], [0.0, 0.0]])
        return A, B, D

    def taylor_parts(self, x0: np.ndarray, order: int):
        n = 4
        cos_t, sin_t = trig_taylor(2, float(x0[2]), order, n)
        zero = Polynomial.constant(0.0, n)
        one = Polynomial.constant(1.0, n)
        F = [zero, zero, Polynomial.constant(float(x0[3]), n) + Polynomial.variable(3, n), zero]
        G = [
            [-cos_t, one, zero],
            [sin_t, zero, one],
            [zero, zero, zero],
            [zero, zero, zero],
        ]
        B = [[zero], [zero], [zero], [one]]
        return TaylorParts(F=F, B=B, G=G)

    def path_frame(self, x0: np.ndarray) -> np.ndarray:
        # Path frame = (cross-track, along-track, heading, yaw rate); at psi = pi/2
        # it is the world frame.  Turning the heading by delta turns the
        # velocity (-cos psi, sin psi) clockwise by delta.
        delta = float(x0[2]) - math.pi / 2
        c, s = math.cos(delta), math.sin(delta)
        E = np.eye(4)
        E[:2, :2] = [[c, s], [-s, c]]
        return E

    def remainder_bound(self, S: np.ndarray, rho: float, order: int, K=None, u0=None) -> float:
        # (cos, sin)(psi0 + p) = e^{i psi0} e^{i p}; the Lagrange remainder of the
        # order-k expansion of e^{ip} has modulus <= |p|^(k+1) / (k+1)!, and
        # |p| <= sqrt(rho (S^-1)[2, 2]) on the sublevel set.  It enters the
        # velocity scaled by v <= v_max.
        psi_max = math.sqrt(rho * np.linalg.inv(S)[2, 2])
        return self.bounds.v_max * psi_max ** (order + 1) / math.factorial(order + 1)

    def interval_disturbance(self, M_a, r_out, a, b, order: int) -> float:
        # Over an interval the level sets lie in |zeta|^2 <= r_out (zeta the
        # scaled deviation at t_a), so |p| <= sqrt(r_out (M_a^-1)[2, 2]) bounds
        # the Taylor remainder as in remainder_bound.  The unit vector
        # (-cos, sin)(psi0(tau) + p) differs from its linear interpolation
        # between the two ends' headings by at most dpsi^2 / 8 (its second
        # derivative has norm 1).  Both enter the velocity scaled by v <= v_max.
        psi_max = math.sqrt(r_out * np.linalg.inv(M_a)[2, 2])
        dpsi = float(b.x0[2] - a.x0[2])
        taylor = psi_max ** (order + 1) / math.factorial(order + 1)
        return self.bounds.v_max * (taylor + dpsi**2 / 8.0)


def plane_uncertainty_description(model: Plane2D, extra: float = 0.0):
    """The uncertainty set as ``theta = centre + radius * u`` with semialgebraic
    constraints ``W_j(u) >= 0`` on the active components ``u`` (the paper's
    general route, section 4.1).  Returns (active, centre, radius, constraints)."""
    b = model.bounds
    centre = np.array([0.5 * (b.v_min + b.v_max), 0.0, 0.0])
    radius = np.array([0.5 * (b.v_max - b.v_min), 0.0, 0.0])
    if b.wind_set == "x-interval":
        centre[1] = 0.5 * (b.wind_min + b.wind_max)
        radius[1] = 0.5 * (b.wind_max - b.wind_min) + extra
        radius[2] = extra
        shapes = [(0,), (1,), (2,)]  # each component in [-1, 1]
    else:
        radius[1] = radius[2] = b.wind_radius + extra
        shapes = [(0,), (1, 2)]  # the speed interval and the wind disc
    active = [k for k in range(3) if radius[k] > 0.0]
    index = {k: a for a, k in enumerate(active)}
    p = len(active)
    constraints = []
    for shape in shapes:
        members = [k for k in shape if k in index]
        if not members:
            continue
        W = Polynomial.constant(1.0, p)
        for k in members:
            u = Polynomial.variable(index[k], p)
            W = W - u * u
        constraints.append(W)
    return active, centre, radius, constraints
