"""The 12-state quadrotor of Drake's ``QuadrotorPlant`` (examples/quadrotor).

State ``[x, y, z, roll, pitch, yaw, xdot, ydot, zdot, rolldot, pitchdot, yawdot]``
(z up, the orientation ``R = Rz(yaw) Ry(pitch) Rx(roll)``, Drake's
``RollPitchYaw``), inputs the four rotor commands ``u1..u4`` (Drake's
``u(0)..u(3)``), each in ``[0, u_max]``.  Rotor ``i`` pushes ``kF u_i`` along
the body z axis and twists ``kM u_i`` about it.  The rotors sit at ``+L Bx``
(rotor 1), ``+L By`` (2), ``-L Bx`` (3) and ``-L By`` (4); rotors 1 and 3 spin
one way, 2 and 4 the other, so with ``F_i = kF u_i``:

    Tau_B = (L (F_2 - F_4),  L (F_3 - F_1),  kM (u_1 - u_2 + u_3 - u_4))
    xyz'' = R e_z kF (u_1 + u_2 + u_3 + u_4) / m - g e_z + d
    w_B   = N(roll, pitch) rpy'            (Drake's CalcAngularVelocityInChildFromRpyDt)
    alpha = I^-1 (Tau_B - w_B x I w_B)     (Euler's equation, I diagonal)
    rpy'' = N^-1 alpha + n(rpy, rpy')      (CalcRpyDDtFromRpyDtAndAngularAccelInParent)

The last line is Drake's ``Minv (R alpha - MDt rpy')`` rewritten in the body
frame (Drake's ``CalcRpyDDtFromAngularAccelInChild``, the same function):
``N^-1 = [[1, sr tp, cr tp], [0, cr, -sr], [0, sr/cp, cr/cp]]`` and
``n = (tp r' p' + p' y'/cp, -cp r' y', tp p' y' + r' p'/cp)`` (``sr = sin roll``,
``cp = cos pitch``, ``tp = tan pitch``); neither depends on the yaw.  It is
singular at pitch = +-pi/2 (gimbal lock), as Drake's is.

The uncertainty is a world-frame disturbance acceleration ``theta = d`` in the
ball ``|d| <= disturbance_radius`` (m/s^2): gusts and the drag the plant
leaves out.  The default 0.4 m/s^2 is 4% of g, the push of a steady wind of
about 3 m/s on a 0.8 kg quadrotor with a drag area near 0.06 m^2
(0.5 rho A v^2 / m), between the planar quadrotor's 0.5 and the plane's 0.3.

The dynamics are invariant to translations in x, y, z and to turns about the
vertical axis (the yaw shifts, the velocities and ``d`` turn with it), and to
the mirror ``y -> -y`` (:meth:`Quad3D.reflection`), which needs a linear map of
the inputs, not a rotor permutation: see there.
"""

from __future__ import annotations

import math

import numpy as np

from funnelkit.models.base import Model, TaylorParts
from funnelkit.models.quad3d_taylor import (
    box_remainder,
    closed_loop_taylor,
    dynamics_taylor,
    ellipsoid_box,
)
from funnelkit.models.uncertainty import BALL, BALL_POLYHEDRA, UncertaintySet

#: Drake's ``QuadrotorPlant()`` defaults, the body ball and the disturbance ball.
DEFAULTS = {
    "m": 0.775, "arm_length": 0.15, "inertia": (0.0015, 0.0025, 0.0035), "kF": 1.0,
    "kM": 0.0245, "g": 9.81, "body_radius": 0.25, "disturbance_radius": 0.4,
}
#: Twice the hover command m g / (4 kF) = 1.9007 per rotor.
U_MAX = 3.8
#: Default circumscribing polyhedron of the disturbance ball: the icosahedron
#: (12 vertices, at 1.26 R).
BALL_VERTICES = 12


class Quad3D(Model):
    name = "quad3d"
    state_names = ("x", "y", "z", "roll", "pitch", "yaw",
                   "xdot", "ydot", "zdot", "rolldot", "pitchdot", "yawdot")
    input_names = ("u1", "u2", "u3", "u4")
    cyclic = (True, True, True, False, False, True) + (False,) * 6
    angular = (False, False, False, True, True, True) + (False,) * 6
    position = (0, 1, 2)
    position_labels = ("x [m]", "y [m]", "z [m]")
    vertical_axis = 2
    heading_index = 5
    #: The velocity turns with the yaw: the dynamics are invariant to turns about z
    #: (tests/test_quad3d_model.py), so ``shift-xyz-yaw`` turns x, y and the
    #: velocity's x, y about z and adds the turn to the yaw.
    position_vectors = ((6, 7, 8),)
    #: Adding ``a`` to the yaw turns the body counter-clockwise seen from above.
    heading_sense = 1.0
    placements = ("shift-xy", "shift-xyz-yaw")
    progress_axis = 0
    disturbance_names = ("d_x", "d_y", "d_z")
    #: Defaults of the build config's model-shaped entries (level flight at 2 m/s along x).
    config_defaults = {
        "start": (0.0,) * 6 + (2.0,) + (0.0,) * 5,
        "Q": (10.0,) * 6 + (1.0,) * 6,
        "S_T": (10.0,) * 6 + (1.0,) * 6,
        "x0_des": (0.02,) * 3 + (0.05,) * 3 + (0.2,) * 3 + (0.5,) * 3,
        "shape_weights": (10.0,) * 3 + (1.0,) * 3 + (1.0,) * 3 + (0.1,) * 3,
    }
    parameter_kinds = {
        "m": "real", "arm_length": "real", "inertia": "reals", "kF": "real", "kM": "real",
        "g": "real", "body_radius": "real", "disturbance_radius": "real",
    }

    def __init__(self, m=DEFAULTS["m"], arm_length=DEFAULTS["arm_length"],
                 inertia=DEFAULTS["inertia"], kF=DEFAULTS["kF"], kM=DEFAULTS["kM"],
                 g=DEFAULTS["g"], body_radius=DEFAULTS["body_radius"],
                 disturbance_radius=DEFAULTS["disturbance_radius"], *,
                 ball_polytope_vertices=BALL_VERTICES,
                 input_min=(0.0,) * 4, input_max=(U_MAX,) * 4):
        super().__init__(input_min, input_max)
        self.m, self.arm_length, self.kF = float(m), float(arm_length), float(kF)
        self.kM, self.g = float(kM), float(g)
        self.inertia = tuple(float(v) for v in inertia)
        if len(self.inertia) != 3:
            raise ValueError(f"inertia: expected the 3 diagonal entries, found {len(self.inertia)}")
        self.body_radius = float(body_radius)
        self.disturbance_radius = float(disturbance_radius)
        self._uncertainty = UncertaintySet(
            names=(), lower=(), nominal_values=(), upper=(), disturbance=BALL,
            radius=self.disturbance_radius, polygon_vertices=int(ball_polytope_vertices),
        )
        L, kF, kM = self.arm_length, self.kF, self.kM
        #: ``wrench = Gamma u``: total thrust (N) and the body moments (N m).
        self.Gamma = np.array([
            [kF, kF, kF, kF],
            [0.0, L * kF, 0.0, -L * kF],
            [-L * kF, 0.0, L * kF, 0.0],
            [kM, -kM, kM, -kM],
        ])
        self.Gamma.setflags(write=False)

    # -- parameters ---------------------------------------------------------------

    def parameters(self) -> dict:
        return {"m": self.m, "arm_length": self.arm_length, "inertia": self.inertia,
                "kF": self.kF, "kM": self.kM, "g": self.g, "body_radius": self.body_radius,
                "disturbance_radius": self.disturbance_radius}

    @classmethod
    def from_parameters(cls, parameters: dict, input_min, input_max) -> "Quad3D":
        p = dict(parameters)
        for key in ("m", "arm_length", "kF", "g", "body_radius"):
            if not p[key] > 0.0:
                raise ValueError(f"{key}: expected a positive number, found {p[key]:g}")
        if not p["kM"] >= 0.0:
            raise ValueError(f"kM: expected a number >= 0, found {p['kM']:g}")
        inertia = tuple(float(v) for v in np.atleast_1d(p["inertia"]))
        if len(inertia) != 3 or not all(v > 0.0 for v in inertia):
            raise ValueError(f"inertia: expected 3 positive numbers (the diagonal), "
                             f"found {list(inertia)}")
        if not p["disturbance_radius"] >= 0.0:
            raise ValueError(f"disturbance_radius: expected a radius >= 0, found "
                             f"{p['disturbance_radius']:g}")
        return cls(p["m"], p["arm_length"], inertia, p["kF"], p["kM"], p["g"],
                   p["body_radius"], p["disturbance_radius"],
                   ball_polytope_vertices=int(p.get("ball_polytope_vertices", BALL_VERTICES)),
                   input_min=input_min, input_max=input_max)

    @classmethod
    def config_parameters(cls, parameters, uncertainty) -> dict:
        """The ``parameters:`` and ``uncertainty:`` sections of a build config
        (:class:`funnelkit.config.section.Section`), read and checked."""
        out = {key: parameters.number(key, DEFAULTS[key], positive=True)
               for key in ("m", "arm_length", "kF", "g", "body_radius")}
        out["kM"] = parameters.number("kM", DEFAULTS["kM"], nonnegative=True)
        out["inertia"] = parameters.vector("inertia", 3, DEFAULTS["inertia"])
        if not all(v > 0.0 for v in out["inertia"]):
            raise ValueError("inertia: expected 3 positive numbers")
        out["disturbance_radius"] = uncertainty.number(
            "disturbance_radius", DEFAULTS["disturbance_radius"], nonnegative=True)
        out["ball_polytope_vertices"] = uncertainty.integer(
            "ball_polytope_vertices", BALL_VERTICES, minimum=6, maximum=20)
        if out["ball_polytope_vertices"] not in BALL_POLYHEDRA:
            raise ValueError(f"ball_polytope_vertices: expected one of {BALL_POLYHEDRA}")
        return out

    # -- dynamics -------------------------------------------------------------------

    @property
    def uncertainty(self) -> UncertaintySet:
        return self._uncertainty

    def dynamics(self, x, u, theta, ops=np):
        sr, cr = ops.sin(x[3]), ops.cos(x[3])
        sp, cp = ops.sin(x[4]), ops.cos(x[4])
        sy, cy = ops.sin(x[5]), ops.cos(x[5])
        rd, pd, yd = x[9], x[10], x[11]
        L, kF, kM = self.arm_length, self.kF, self.kM
        Ix, Iy, Iz = self.inertia
        thrust = kF * (u[0] + u[1] + u[2] + u[3]) / self.m
        # Body angular velocity, then Euler's equation.
        wx, wy, wz = rd - sp * yd, cr * pd + sr * cp * yd, -sr * pd + cr * cp * yd
        ax = (L * kF * (u[1] - u[3]) - (Iz - Iy) * wy * wz) / Ix
        ay = (L * kF * (u[2] - u[0]) - (Ix - Iz) * wz * wx) / Iy
        az = (kM * (u[0] - u[1] + u[2] - u[3]) - (Iy - Ix) * wx * wy) / Iz
        sec = 1.0 / cp
        tp = sp * sec
        return [
            x[6], x[7], x[8], rd, pd, yd,
            thrust * (cy * sp * cr + sy * sr) + theta[0],
            thrust * (sy * sp * cr - cy * sr) + theta[1],
            thrust * cp * cr - self.g + theta[2],
            ax + tp * (sr * ay + cr * az) + tp * rd * pd + sec * pd * yd,
            cr * ay - sr * az - cp * rd * yd,
            sec * (sr * ay + cr * az) + tp * pd * yd + sec * rd * pd,
        ]

    def dynamics_array(self, x, u, theta) -> np.ndarray:
        x, u, theta = (np.moveaxis(np.asarray(a, dtype=float), -1, 0) for a in (x, u, theta))
        out = self.dynamics(x, u, theta, ops=np)
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def uncertainty_gain(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        G = np.zeros(x.shape[:-1] + (12, 3))
        G[..., 6, 0] = G[..., 7, 1] = G[..., 8, 2] = 1.0
        return G

    def input_reference(self) -> np.ndarray:
        """Hover: each rotor carries a quarter of the weight."""
        return np.full(4, 0.25 * self.m * self.g / self.kF)

    def guess_speed(self, start, end) -> float:
        speed = 0.5 * (math.hypot(*start[6:9]) + math.hypot(*end[6:9]))
        return speed if speed > 0.1 else 1.0

    def linearize(self, x0, u0):
        # The first-order Taylor parts hold the exact first derivatives.
        parts = self.taylor_parts(np.asarray(x0, float), 1)
        n = 12
        unit = [tuple(int(i == k) for i in range(n)) for k in range(n)]
        A = np.array([[p.coefficient(e) for e in unit] for p in parts.F])
        B = np.array([[p.coefficient((0,) * n) for p in row] for row in parts.B])
        for j, uj in enumerate(np.asarray(u0, float)):
            A += uj * np.array([[row[j].coefficient(e) for e in unit] for row in parts.B])
        D = self.uncertainty_gain(np.asarray(x0, float))
        return A, B, D

    @classmethod
    def deviation_degree(cls, order: int) -> int:
        # B(x) (u0 - K xbar): the attitude's Taylor polynomials times a linear input.
        return order + 1

    def taylor_parts(self, x0, order: int) -> TaylorParts:
        """Taylor polynomials of total degree ``order`` in the 12 deviations (of
        products of the trig functions of roll, pitch and yaw, 1/cos(pitch) and
        the rates; see :mod:`funnelkit.models.quad3d_taylor`)."""
        return dynamics_taylor(self, np.asarray(x0, float), order).parts

    # -- remainder bounds ---------------------------------------------------------

    def taylor_error_bound(self, x0, u0, K, half_widths, order: int) -> np.ndarray:
        """Per-row bound (12,) on ``|f(x0 + xbar, u0 - K xbar, d) - (F_T + B_T (u0 -
        K xbar) + G d)|`` over the box ``|xbar_i| <= half_widths[i]``, for every
        ``d`` (it enters exactly).  Rows 0-5 are exact (zero).  See
        :func:`funnelkit.models.quad3d_taylor.box_remainder` for the derivation."""
        return box_remainder(self, x0, u0, K, half_widths, order)

    def taylor_error_bound_on_ellipsoid(self, x0, u0, K, S, rho, order: int) -> np.ndarray:
        """:meth:`taylor_error_bound` over the bounding box of ``xbar' S xbar <= rho``."""
        return box_remainder(self, x0, u0, K, ellipsoid_box(S, rho), order)

    def closed_loop_taylor(self, x0, u0, K, order: int) -> list:
        """The 12 polynomials ``F_T + B_T (u0 - K xbar)`` of degree ``order + 1``
        that :meth:`taylor_error_bound` bounds the error of (at ``d = 0``)."""
        return closed_loop_taylor(self, x0, u0, K, order)

    def remainder_bound(self, S, rho, order, K=None, u0=None) -> float:
        # The interface's bound is a radius in d's space, but d reaches only the
        # translational accelerations and the remainder of the rpy kinematics
        # falls on the angular accelerations (rows 9-11): no radius of d covers
        # it.  Refuse rather than return an unsound number.
        raise NotImplementedError(
            "quad3d's Taylor remainder also falls on the angular accelerations, which "
            "the disturbance d does not reach: bound it per row with "
            "taylor_error_bound / taylor_error_bound_on_ellipsoid")

    # -- symmetries -----------------------------------------------------------------

    def reflection(self):
        """The exact mirror ``y -> -y``: ``(state_scale, state_offset, input_matrix,
        theta_scale)`` with ``x_m = state_scale * x + state_offset``,
        ``u_m = input_matrix @ u``, ``d_m = theta_scale * d``.

        Reflecting the world in the x-z plane takes ``R`` to ``P R P``
        (``P = diag(1, -1, 1)``), so ``(roll, pitch, yaw) -> (-roll, pitch,
        -yaw)``, and the body moment, a pseudovector, to ``(-Mx, My, -Mz)`` with
        the thrust unchanged.  Swapping rotors 2 and 4 gives ``-Mx`` and ``My``
        but keeps ``Mz`` (the mirror image of a rotor spins the other way), so no
        rotor permutation is a symmetry of Drake's plant (``Ixx != Iyy`` rules
        out the 90-degree ones too).  The exact input map is
        ``Gamma^-1 diag(1, -1, 1, -1) Gamma``; it fixes hover but not the input
        box (``u = (0, 0, u_max, 0)`` maps to ``u_1 < 0``), which is why
        :meth:`mirror` (the pipeline's sign-flip mirror) is None.
        """
        state_scale = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1], dtype=float)
        flip = np.diag([1.0, -1.0, 1.0, -1.0])
        input_matrix = np.linalg.solve(self.Gamma, flip @ self.Gamma)
        return state_scale, np.zeros(12), input_matrix, np.array([1.0, -1.0, 1.0])

    def mirror(self):
        """None: the ``y -> -y`` mirror maps the inputs by a matrix, not by signs
        (:meth:`reflection`), which :class:`funnelkit.models.base.Mirror` cannot say."""
        return None

    # -- geometry -------------------------------------------------------------------

    def sensor_direction(self, x) -> np.ndarray:
        """The velocity direction (+x when hovering)."""
        v = np.asarray(x[6:9], dtype=float)
        speed = float(np.linalg.norm(v))
        if speed < 0.1:
            return np.array([1.0, 0.0, 0.0])
        return v / speed

    def speed_bound(self, x) -> float:
        # The speed now plus what the largest acceleration adds in a fraction of a second.
        return float(np.linalg.norm(np.asarray(x[6:9], dtype=float)) + 2.0)
