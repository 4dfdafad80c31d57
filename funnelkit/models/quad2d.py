"""A planar quadrotor: state ``[x, z, theta, xdot, zdot, thetadot]`` (x horizontal,
z up, theta the pitch, positive nose-down when flying +x), inputs the two rotor
thrusts ``u1, u2`` (N), each in ``[0, u_max]``:

    xddot = -(u1 + u2) sin(theta) / m + d_x
    zddot =  (u1 + u2) cos(theta) / m - g + d_z
    thetaddot = l (u1 - u2) / J

The uncertainty is a disturbance acceleration ``theta = (d_x, d_z)`` in a disc
of radius ``disturbance_radius`` (m/s^2): gusts, and the model error of drag.
Unlike the plane, the input enters through ``B(x)``, which depends on the
pitch, and gravity breaks rotation: funnels are placed by translation in x-z
only.  Flights progress along +x, between a floor and a ceiling.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.core.limits import MAX_DISC_VERTICES
from funnelkit.core.polynomial import Polynomial, trig_taylor
from funnelkit.models.base import Model, TaylorParts
from funnelkit.models.uncertainty import UncertaintySet

#: The issue's (and Drake's ``Quadrotor2D``'s) parameters.
DEFAULTS = {"m": 0.486, "l": 0.25, "J": 0.00383, "g": 9.81, "disturbance_radius": 0.5}


class Quad2D(Model):
    name = "quad2d"
    state_names = ("x", "z", "theta", "xdot", "zdot", "thetadot")
    input_names = ("u1", "u2")
    cyclic = (True, True, False, False, False, False)
    angular = (False, False, True, False, False, False)
    position = (0, 1)
    position_labels = ("x [m]", "z [m]")
    heading_index = None
    placements = ("shift-xy",)
    progress_axis = 0
    disturbance_names = ("d_x", "d_z")
    #: Defaults of the build config's model-shaped entries (level flight at 2 m/s).
    config_defaults = {
        "start": (0.0, 0.0, 0.0, 2.0, 0.0, 0.0),
        "Q": (10.0, 10.0, 10.0, 1.0, 1.0, 1.0),
        "S_T": (10.0, 10.0, 10.0, 1.0, 1.0, 1.0),
        "x0_des": (0.02, 0.02, 0.05, 0.2, 0.2, 0.5),
        "shape_weights": (10.0, 10.0, 1.0, 1.0, 1.0, 0.1),
    }
    parameter_kinds = {"m": "real", "l": "real", "J": "real", "g": "real",
                       "disturbance_radius": "real"}

    def __init__(self, m=DEFAULTS["m"], l=DEFAULTS["l"], J=DEFAULTS["J"], g=DEFAULTS["g"],
                 disturbance_radius=DEFAULTS["disturbance_radius"], *, disc_polygon_vertices=8,
                 input_min=(0.0, 0.0), input_max=(5.0, 5.0)):
        super().__init__(input_min, input_max)
        self.m, self.l, self.J, self.g = float(m), float(l), float(J), float(g)
        self.disturbance_radius = float(disturbance_radius)
        self._uncertainty = UncertaintySet(
            names=(), lower=(), nominal_values=(), upper=(), disturbance="disc",
            radius=self.disturbance_radius, polygon_vertices=int(disc_polygon_vertices),
        )

    # -- parameters ---------------------------------------------------------------

    def parameters(self) -> dict:
        return {"m": self.m, "l": self.l, "J": self.J, "g": self.g,
                "disturbance_radius": self.disturbance_radius}

    @classmethod
    def from_parameters(cls, parameters: dict, input_min, input_max) -> "Quad2D":
        p = parameters
        for key in ("m", "l", "J", "g"):
            if not p[key] > 0.0:
                raise ValueError(f"{key}: expected a positive number, found {p[key]:g}")
        if not p["disturbance_radius"] >= 0.0:
            raise ValueError(f"disturbance_radius: expected a radius >= 0, found "
                             f"{p['disturbance_radius']:g}")
        return cls(p["m"], p["l"], p["J"], p["g"], p["disturbance_radius"],
                   disc_polygon_vertices=int(p.get("disc_polygon_vertices", 8)),
                   input_min=input_min, input_max=input_max)

    @classmethod
    def config_parameters(cls, parameters, uncertainty) -> dict:
        """The ``parameters:`` and ``uncertainty:`` sections of a build config
        (:class:`funnelkit.config.section.Section`), read and checked."""
        out = {key: parameters.number(key, DEFAULTS[key], positive=True)
               for key in ("m", "l", "J", "g")}
        out["disturbance_radius"] = uncertainty.number(
            "disturbance_radius", DEFAULTS["disturbance_radius"], nonnegative=True)
        out["disc_polygon_vertices"] = uncertainty.integer("disc_polygon_vertices", 8,
                                                           minimum=3, maximum=MAX_DISC_VERTICES)
        return out

    # -- dynamics -------------------------------------------------------------------

    @property
    def uncertainty(self) -> UncertaintySet:
        return self._uncertainty

    def dynamics(self, x, u, theta, ops=np):
        thrust = (u[0] + u[1]) / self.m
        return [
            x[3],
            x[4],
            x[5],
            -thrust * ops.sin(x[2]) + theta[0],
            thrust * ops.cos(x[2]) - self.g + theta[1],
            self.l * (u[0] - u[1]) / self.J,
        ]

    def dynamics_array(self, x, u, theta) -> np.ndarray:
        thrust = (u[..., 0] + u[..., 1]) / self.m
        pitch = x[..., 2]
        return np.stack(
            [
                x[..., 3],
                x[..., 4],
                x[..., 5],
                -thrust * np.sin(pitch) + theta[..., 0],
                thrust * np.cos(pitch) - self.g + theta[..., 1],
                self.l * (u[..., 0] - u[..., 1]) / self.J,
            ],
            axis=-1,
        )

    def uncertainty_gain(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        G = np.zeros(x.shape[:-1] + (6, 2))
        G[..., 3, 0] = G[..., 4, 1] = 1.0
        return G

    def input_reference(self) -> np.ndarray:
        """Hover: each rotor carries half the weight."""
        return np.full(2, 0.5 * self.m * self.g)

    def guess_speed(self, start, end) -> float:
        speed = 0.5 * (math.hypot(start[3], start[4]) + math.hypot(end[3], end[4]))
        return speed if speed > 0.1 else 1.0

    def linearize(self, x0, u0):
        thrust = (u0[0] + u0[1]) / self.m
        c, s = math.cos(x0[2]), math.sin(x0[2])
        A = np.zeros((6, 6))
        A[0, 3] = A[1, 4] = A[2, 5] = 1.0
        A[3, 2] = -thrust * c
        A[4, 2] = -thrust * s
        B = np.zeros((6, 2))
        B[3] = -s / self.m
        B[4] = c / self.m
        B[5] = self.l / self.J, -self.l / self.J
        D = np.zeros((6, 2))
        D[3, 0] = D[4, 1] = 1.0
        return A, B, D

    @classmethod
    def deviation_degree(cls, order: int) -> int:
        # B(x) (u0 - K xbar): the pitch's Taylor polynomial times a linear input.
        return order + 1

    def taylor_parts(self, x0, order: int) -> TaylorParts:
        n = 6
        cos_t, sin_t = trig_taylor(2, float(x0[2]), order, n)
        zero = Polynomial.constant(0.0, n)
        one = Polynomial.constant(1.0, n)

        def rate(k):  # x0[k] + xbar[k]
            return Polynomial.constant(float(x0[k]), n) + Polynomial.variable(k, n)

        F = [rate(3), rate(4), rate(5), zero, Polynomial.constant(-self.g, n), zero]
        push_x = sin_t * (-1.0 / self.m)
        push_z = cos_t * (1.0 / self.m)
        arm = self.l / self.J
        B = [
            [zero, zero],
            [zero, zero],
            [zero, zero],
            [push_x, push_x],
            [push_z, push_z],
            [Polynomial.constant(arm, n), Polynomial.constant(-arm, n)],
        ]
        G = [[zero, zero], [zero, zero], [zero, zero], [one, zero], [zero, one], [zero, zero]]
        return TaylorParts(F=F, B=B, G=G)

    # -- remainder bounds ---------------------------------------------------------

    @staticmethod
    def _thrust_row(K) -> np.ndarray:
        """``k`` with ``u1 + u2 = (u0_1 + u0_2) - k xbar``."""
        return np.asarray(K, float)[0] + np.asarray(K, float)[1]

    def remainder_bound(self, S, rho, order, K=None, u0=None) -> float:
        # The thrust direction (-sin, cos)(theta0 + p) is i e^{i(theta0 + p)}; the
        # Lagrange remainder of the order-k expansion of e^{ip} has modulus
        # <= |p|^(k+1) / (k+1)!, |p| <= sqrt(rho (S^-1)_pp) on the sublevel set,
        # and it is scaled by the total thrust over m, bounded on the set too.
        if K is None or u0 is None:
            raise ValueError("quad2d's remainder bound needs the controller (K, u0)")
        S_inv = np.linalg.inv(S)
        p_max = math.sqrt(rho * S_inv[2, 2])
        k = self._thrust_row(K)
        thrust = abs(float(u0[0] + u0[1])) + math.sqrt(max(rho * k @ S_inv @ k, 0.0))
        return thrust / self.m * p_max ** (order + 1) / math.factorial(order + 1)

    def interval_disturbance(self, M_a, r_out, a, b, order: int) -> float:
        # On [t_a, t_b] the stored x0, u0 and K are linear in tau, so the thrust
        # s(tau) = sum(u0 - K xbar) is affine in tau and the thrust direction
        # e(tau) = (-sin, cos)(theta0(tau) + p) has second derivative of norm
        # dtheta^2.  The certificate uses (1 - tau) s_a e_T,a + tau s_b e_T,b with
        # e_T the Taylor polynomials at the ends; the truth s(tau) e(tau) differs
        # from it by at most
        #   max|s| (|p|^(k+1)/(k+1)! + dtheta^2/8) + |s_a - s_b| |dtheta| / 4
        # (the product of two affine interpolants is off by tau (1 - tau)
        # (s_a - s_b)(e_b - e_a), and |e_b - e_a| <= |dtheta|), all over m.  On
        # the shell |zeta|^2 <= r_out, xbar = M_a^(-1/2) zeta, a row k of xbar
        # is at most sqrt(r_out k M_a^-1 k').
        M_inv = np.linalg.inv(M_a)

        def reach(row):
            return math.sqrt(max(r_out * float(row @ M_inv @ row), 0.0))

        p_max = math.sqrt(r_out * M_inv[2, 2])
        k_a, k_b = self._thrust_row(a.K), self._thrust_row(b.K)
        s_a, s_b = float(a.u0[0] + a.u0[1]), float(b.u0[0] + b.u0[1])
        thrust = max(abs(s_a) + reach(k_a), abs(s_b) + reach(k_b))
        change = abs(s_a - s_b) + reach(k_a - k_b)
        dtheta = abs(float(b.x0[2] - a.x0[2]))
        taylor = p_max ** (order + 1) / math.factorial(order + 1)
        return (thrust * (taylor + dtheta**2 / 8.0) + change * dtheta / 4.0) / self.m

    # -- geometry -------------------------------------------------------------------

    def sensor_direction(self, x) -> np.ndarray:
        """The velocity direction in x-z (+x when hovering)."""
        speed = math.hypot(x[3], x[4])
        if speed < 0.1:
            return np.array([1.0, 0.0])
        return np.array([x[3], x[4]]) / speed

    def speed_bound(self, x) -> float:
        # The speed now plus what the largest acceleration adds in a fraction of a second.
        return float(math.hypot(x[3], x[4]) + 2.0)
