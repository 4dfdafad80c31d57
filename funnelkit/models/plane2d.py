"""The paper's plane (eq. 9): state [x, y, psi, psidot], input yaw acceleration.

    xdot = -v cos(psi) + w_x,  ydot = v sin(psi) + w_y,  psi' = psidot,  psidot' = u

with the speed v uncertain and a cross-wind.  The uncertainty vector is
``theta = (v, d_x, d_y)``: ``d`` is an additive velocity disturbance holding
the wind (``d_y = 0`` for the paper's x-interval wind) and, in verification,
the bound on the Taylor remainder.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.models.base import Mirror, Model
from funnelkit.polynomial import Polynomial


class Plane2D(Model):
    name = "plane2d"
    state_names = ("x", "y", "psi", "psidot")
    input_names = ("u",)
    cyclic = (True, True, True, False)
    angular = (False, False, True, False)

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

    def nominal_theta(self) -> np.ndarray:
        return np.array([self.bounds.v_nominal, 0.0, 0.0])

    def disturbance_polygon(self, extra: float = 0.0) -> np.ndarray:
        """Vertices (k, 2) of a polygon containing every additive velocity disturbance."""
        b = self.bounds
        if b.wind_set == "x-interval":
            # The remainder bounds each component by `extra` (|R_cos|, |R_sin| <= extra / v).
            lo, hi = b.wind_min - extra, b.wind_max + extra
            if extra == 0.0:
                return np.array([[lo, 0.0], [hi, 0.0]])
            return np.array([[lo, -extra], [hi, -extra], [hi, extra], [lo, extra]])
        if b.wind_set == "disc":
            # The wind disc and the remainder disc add to one disc; a regular
            # polygon circumscribing it contains it.
            n = b.disc_polygon_vertices
            radius = (b.wind_radius + extra) / math.cos(math.pi / n)
            angles = 2.0 * math.pi * np.arange(n) / n
            return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        raise ValueError(f"unknown wind set {b.wind_set!r}")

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

    def uncertainty_parts(self, extra_disturbance: float = 0.0) -> list[np.ndarray]:
        # theta = (v, d): the speed interval plus the disturbance polygon.
        polygon = self.disturbance_polygon(extra_disturbance)
        speeds = np.array([[v, 0.0, 0.0] for v in (self.bounds.v_min, self.bounds.v_max)])
        return [speeds, np.column_stack([np.zeros(len(polygon)), polygon])]

    def theta_vertices(self, extra_disturbance: float = 0.0) -> np.ndarray:
        polygon = self.disturbance_polygon(extra_disturbance)
        speeds = (self.bounds.v_min, self.bounds.v_max)
        return np.array([[v, d[0], d[1]] for v in speeds for d in polygon])

    def linearize(self, x0: np.ndarray, u0: np.ndarray):
        psi = x0[2]
        v = self.bounds.v_nominal
        A = np.zeros((4, 4))
        A[0, 2] = v * math.sin(psi)
        A[1, 2] = v * math.cos(psi)
        A[2, 3] = 1.0
        B = self.input_matrix()
        speed = [-math.cos(psi), math.sin(psi), 0.0, 0.0]
        if self.bounds.wind_set == "disc":
            D = np.array([[1.0, 0.0, speed[0]], [0.0, 1.0, speed[1]], [0, 0, 0], [0, 0, 0]])
        else:
            D = np.array([[1.0, speed[0]], [0.0, speed[1]], [0.0, 0.0], [0.0, 0.0]])
        return A, B, D

    def input_matrix(self) -> np.ndarray:
        return np.array([[0.0], [0.0], [0.0], [1.0]])

    def taylor_parts(self, x0: np.ndarray, order: int):
        n = 4
        psi0 = float(x0[2])
        p = Polynomial.variable(2, n)
        cos_t = Polynomial.constant(0.0, n)
        sin_t = Polynomial.constant(0.0, n)
        power = Polynomial.constant(1.0, n)
        for k in range(order + 1):
            # d^k/dp^k cos(psi0 + p) = cos(psi0 + k pi/2)
            cos_t = cos_t + power * (math.cos(psi0 + k * math.pi / 2) / math.factorial(k))
            sin_t = sin_t + power * (math.sin(psi0 + k * math.pi / 2) / math.factorial(k))
            power = power * p
        zero = Polynomial.constant(0.0, n)
        one = Polynomial.constant(1.0, n)
        F = [zero, zero, Polynomial.constant(float(x0[3]), n) + Polynomial.variable(3, n), zero]
        G = [
            [-cos_t, one, zero],
            [sin_t, zero, one],
            [zero, zero, zero],
            [zero, zero, zero],
        ]
        return F, G

    def path_frame(self, x0: np.ndarray) -> np.ndarray:
        # Path frame = (cross-track, along-track, heading, yaw rate); at psi = pi/2
        # it is the world frame.  Turning the heading by delta turns the
        # velocity (-cos psi, sin psi) clockwise by delta.
        delta = float(x0[2]) - math.pi / 2
        c, s = math.cos(delta), math.sin(delta)
        E = np.eye(4)
        E[:2, :2] = [[c, s], [-s, c]]
        return E

    def remainder_bound(self, S: np.ndarray, rho: float, order: int) -> float:
        # (cos, sin)(psi0 + p) = e^{i psi0} e^{i p}; the Lagrange remainder of the
        # order-k expansion of e^{ip} has modulus <= |p|^(k+1) / (k+1)!, and
        # |p| <= sqrt(rho (S^-1)[2, 2]) on the sublevel set.  It enters the
        # velocity scaled by v <= v_max.
        psi_max = math.sqrt(rho * np.linalg.inv(S)[2, 2])
        return self.bounds.v_max * psi_max ** (order + 1) / math.factorial(order + 1)

    def interval_disturbance(self, M_a, r_out, x0_a, x0_b, order: int) -> float:
        # Over an interval the level sets lie in |zeta|^2 <= r_out (zeta the
        # scaled deviation at t_a), so |p| <= sqrt(r_out (M_a^-1)[2, 2]) bounds
        # the Taylor remainder as in remainder_bound.  The unit vector
        # (-cos, sin)(psi0(tau) + p) differs from its linear interpolation
        # between the two ends' headings by at most dpsi^2 / 8 (its second
        # derivative has norm 1).  Both enter the velocity scaled by v <= v_max.
        psi_max = math.sqrt(r_out * np.linalg.inv(M_a)[2, 2])
        dpsi = float(x0_b[2] - x0_a[2])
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
