"""One loaded library's funnels as the online stage uses them, derived once.

:class:`FunnelGeometry` holds, for every funnel of a library:

- its swept sections, the shapes and position shadows QP (7) checks
  (:mod:`sections`), with the look-ahead rows grown for every start error;
- the inlet test, vectorised over the library;
- where a funnel is placed: as a first funnel at a state, and after another
  funnel at its nominal end (:mod:`placement`);
- the placed, interpolated funnel a flight tracks (:mod:`tracking`);
- the relations that chain funnels (composable, and the preview's).

Both planners, the flight and the API ask this object; none of them derives
``S/rho``, a placement or an inlet again.

*Where a first funnel goes.*  The placement moves a funnel along its
*shifted* coordinates (the position; the heading too for
``shift-xy-heading``).  Write ``A = S(0)/rho(0)`` in blocks of the shifted
coordinates ``c`` and the free ones ``f``, and ``dev = x - x0(0)``.

- ``inlet_set: slice`` (condition (5)): the funnel starts at the state's own
  pose, the shifted deviation is zero, and the test is ``dev_f' A_ff dev_f
  <= 1``: the inlet's slice.
- ``inlet_set: projection`` (condition (4)): the funnel starts where ``V`` is
  least, at shifted deviation ``c* = -A_cc^-1 A_cf dev_f``, and the test is
  ``dev_f' (A_ff - A_fc A_cc^-1 A_cf) dev_f <= 1``: the inlet's projection,
  which contains the slice.  The state lies in the funnel so placed exactly
  when the test passes.  The funnel's start position is ``p - c*``.  With
  the plane's heading placement the config and the reader refuse it; with
  ``shift-xyz-yaw`` the funnel is first turned exactly to the state's yaw
  (the velocity turned along, :meth:`_deviation`), so the yaw deviation is
  zero, and ``c*`` is turned into the world.

A later funnel ``j`` after ``i`` starts, nominally, where ``j`` would be placed
at ``i``'s nominal end: ``c*`` of ``j`` at ``x0_i(T)`` (zero for ``slice``, and
for any two funnels whose ends match).  Where the outlet lets the actual end
differ by ``y``, ``j``'s start moves by ``y_pos - C_j y`` (``C_j`` the map to
``c*``), an ellipse of start errors the grown look-ahead rows cover.  Under
``shift-xyz-yaw`` ``j`` is turned by ``i``'s nominal end yaw (not the actual
one; :meth:`FunnelGeometry.place_after`, the placement condition (4) certifies),
``y`` is turned into ``j``'s frame, and the start error is a translation only.
"""

from __future__ import annotations

import numpy as np

from funnelkit.core.arrays import wrap_angle
from funnelkit.core.choices import PREVIEW_CHAINS, YAW_PLACEMENTS
from funnelkit.library.types import FunnelLibrary
from funnelkit.models import model_for_library
from funnelkit.online.planning.collision import CollisionChecker
from funnelkit.online.planning.placement import Placement, place, pose_of, turned_pairs
from funnelkit.online.planning.sections import (
    MERGE_TOL,
    MERGE_TOL_LOOK_AHEAD,
    library_sections,
)
from funnelkit.online.planning.swept_checker import SweptCollisionChecker, SweptLibrary
from funnelkit.online.planning.tracking import PlacedTrack

#: Slack on the inlet test ``V <= rho``: zero, the test is exact.
INLET_TOL = 0.0


def place_batch(sections, rotate: bool, pose: np.ndarray, funnel: np.ndarray,
                heading: int | None, sense: float = -1.0):
    """Placements of ``funnel (n,)`` with their starts at world poses ``pose (n, d + 1)``
    (position and heading value, :func:`placement.pose_of`): arrays ``turn (n,)``,
    own ``start (n, d)``, world ``position (n, d)``, and the nominal world end
    pose ``(n, d + 1)`` (see :mod:`placement`: a turn acts on the first two
    position coordinates, the rest only shift).  ``heading``: the model's heading
    coordinate; ``sense``: its turn's (:class:`placement.Placement`)."""
    d = pose.shape[1] - 1
    start = sections.start[funnel]
    end = sections.end[funnel]
    rotate = rotate and heading is not None
    turn = wrap_angle(pose[:, d] - start[:, heading]) if rotate else np.zeros(len(funnel))
    c, s = np.cos(turn), np.sin(turn)
    if sense > 0:  # R(+turn): counter-clockwise (the quadrotor's yaw)
        s = -s
    rel = end[:, :d] - start[:, :d]
    end_pose = np.empty((len(funnel), d + 1))
    end_pose[:, 0] = c * rel[:, 0] + s * rel[:, 1] + pose[:, 0]  # R(-turn) (p - start) + P
    end_pose[:, 1] = -s * rel[:, 0] + c * rel[:, 1] + pose[:, 1]
    end_pose[:, 2:d] = rel[:, 2:] + pose[:, 2:d]
    end_pose[:, d] = (end[:, heading] if heading is not None else np.zeros(len(funnel))) + turn
    return turn, start[:, :d], pose[:, :d], end_pose


class FunnelGeometry:
    """The funnels of ``library`` as the planners and the flight use them
    (module docstring).  ``tol``, ``tol_look_ahead``: the sections' merge
    tolerances (:func:`sections.library_sections`)."""

    def __init__(self, library: FunnelLibrary, tol: float = MERGE_TOL,
                 tol_look_ahead: float = MERGE_TOL_LOOK_AHEAD):
        model = model_for_library(library)
        funnels = library.funnels
        F, n = len(funnels), model.n_states
        self.library = library
        self.model = model
        self.count = F
        #: The workspace's dimension: the model's position coordinates (the
        #: leading states, :mod:`placement`).
        self.dimension = d = len(model.position)
        if tuple(model.position) != tuple(range(d)):
            raise ValueError(f"the {model.name} model's position must be its leading states")
        self.body_radius = float(getattr(model, "body_radius", 0.0))
        self.vertical_axis = getattr(model, "vertical_axis", None)
        self.heading = model.heading_index
        self.axis = model.progress_axis  # progress is measured along this position axis
        #: ``shift-xyz-yaw``: first funnels turned to the state's yaw, successors
        #: by the predecessor's nominal end yaw, translations by the projection.
        self.yaw = library.placement in YAW_PLACEMENTS and self.heading is not None
        self.rotate = (library.placement == "shift-xy-heading" or self.yaw) and (
            self.heading is not None)
        self.sense = float(model.heading_sense)
        self.vectors = turned_pairs(model) if self.yaw else ()
        self.projection = library.inlet_set == "projection"
        self.shifted = model.shifted_coordinates(library.placement)
        # The coordinates the projection minimises V over: the position (a turn
        # is never optimised).
        self.translated = self.shifted.copy()
        if self.yaw:
            self.translated[self.heading] = False
        self.angular = np.asarray(model.angular, dtype=bool)
        self.x00 = np.array([f.x0[0] for f in funnels])
        A = np.array([f.derived.shape[0] for f in funnels])
        # offset[f] @ dev: the start's position deviation c* of funnel f (zero: slice).
        self.offset = np.zeros((F, d, n))
        if self.projection:
            pos, free = list(model.position), ~self.translated
            if set(np.flatnonzero(self.translated)) != set(pos):
                raise ValueError("inlet_set projection needs a translation-only placement")
            A_cc = A[:, pos][:, :, pos]
            self.offset[:, :, free] = -np.linalg.solve(A_cc, A[:, pos][:, :, free])
            # V at c*: the Schur complement, written in the full state (shifted rows zero).
            A = np.where((free[:, None] & free[None, :])[None], A, 0.0)
            A[:, :, free] -= np.einsum("fcm,fcn->fmn", A_cc @ self.offset, self.offset)[:, :, free]
        self.A0 = A
        #: How far (m) a first funnel's start may lie from the state: the largest
        #: position deviation inside any inlet (0 when placed at the state).
        self.start_offset = 0.0
        if self.projection:
            pos = list(model.position)
            shadows = [f.derived.shadow(pos)[0] for f in funnels]
            self.start_offset = max(float(np.sqrt(np.linalg.eigvalsh(W)[-1])) for W in shadows)
        # Nominal start offset of j after i: c* of j at i's nominal end.
        ends = np.array([f.x0[-1] for f in funnels])
        self.chain_offset = np.einsum("jcn,ijn->ijc", self.offset, self._deviation(ends))
        if d == 2:
            start_error = self.start_error if self.projection else None
            self.sections = library_sections(library, tol, tol_look_ahead, start_error)
        else:  # the swept-shadow check of any dimension (module swept_checker)
            if self.rotate and not self.yaw:
                raise ValueError("a turning placement is not supported in 3-D yet")
            self.sections = SweptLibrary(library, model.position, self.body_radius,
                                         self.position_start_error, self.sense)
        self.composable = library.composable

    def positions(self, x) -> np.ndarray:
        """The position coordinates of states ``x (..., n)``."""
        return np.asarray(x, dtype=float)[..., list(self.model.position)]

    def checker(self, mode: str = "prune"):
        """The collision checker for this library's placed funnels: the 2-D QP (7)
        checker, or the swept-shadow check of any dimension."""
        if self.dimension == 2:
            return CollisionChecker(self.sections, mode=mode)
        return SweptCollisionChecker(self.sections, self.vertical_axis)

    # -- the inlet ---------------------------------------------------------------
    def _deviation(self, x: np.ndarray, turn=None) -> np.ndarray:
        """``x (..., n) - x0_f(0)`` for every funnel ``f`` (``(..., F, n)``), angles
        wrapped, shifted coordinates zeroed.  A ``shift-xyz-yaw`` library turns
        ``x`` into each funnel's frame first, by ``turn (..., F)`` (default: the
        first funnel's, to ``x``'s own yaw, so the yaw deviation is zero)."""
        x = np.asarray(x, dtype=float)
        dev = x[..., None, :] - self.x00
        if self.yaw:
            h = self.heading
            if turn is None:
                turn = wrap_angle(x[..., h, None] - self.x00[:, h])
            angle = -self.sense * np.asarray(turn, dtype=float)
            c, s = np.cos(angle), np.sin(angle)
            for i, j in self.vectors:
                xi, xj = x[..., i, None], x[..., j, None]
                dev[..., i] = c * xi - s * xj - self.x00[:, i]
                dev[..., j] = s * xi + c * xj - self.x00[:, j]
            dev[..., h] -= turn
        dev[..., self.angular] = wrap_angle(dev[..., self.angular])
        dev[..., self.translated] = 0.0
        return dev

    def inlet(self, x: np.ndarray) -> np.ndarray:
        """``V_f / rho_f`` at time 0 of every funnel ``f`` placed for state ``x``
        (the state is in ``f``'s inlet when it is at most 1)."""
        dev = self._deviation(x)
        return np.einsum("fi,fij,fj->f", dev, self.A0, dev)

    def admits(self, x: np.ndarray) -> np.ndarray:
        """Which funnels may start at state ``x`` (the inlet test, exact)."""
        return self.inlet(x) <= 1.0 + INLET_TOL

    # -- placements -----------------------------------------------------------------
    def first_poses(self, x: np.ndarray, funnel: np.ndarray) -> np.ndarray:
        """World poses ``(k, 3)`` at which funnels ``funnel (k,)`` start when
        placed for state ``x`` (module docstring)."""
        d = self.dimension
        pose = np.tile(np.array(pose_of(x, self.heading, d)), (len(funnel), 1))
        if self.projection:
            dev = self._deviation(x)[funnel]
            shift = np.einsum("kcn,kn->kc", self.offset[funnel], dev)
            if self.yaw:  # c* is in the funnel's frame
                turn = wrap_angle(pose[:, d] - self.x00[funnel, self.heading])
                shift = self._turn_to_world(shift, turn)
            pose[:, :d] -= shift
        return pose

    def _turn_to_world(self, v: np.ndarray, turn: np.ndarray) -> np.ndarray:
        """Own-frame position vectors ``(k, d)`` turned into the world by ``turn (k,)``."""
        a = self.sense * np.asarray(turn, dtype=float)
        c, s = np.cos(a), np.sin(a)
        out = np.array(v, dtype=float, copy=True)
        out[:, 0] = c * v[:, 0] - s * v[:, 1]
        out[:, 1] = s * v[:, 0] + c * v[:, 1]
        return out

    def child_poses(self, end_pose: np.ndarray, parent: np.ndarray, child: np.ndarray):
        """Nominal start poses of funnels ``child`` after ``parent``, whose nominal
        end poses are ``end_pose (k, 3)``."""
        if not self.projection:
            return end_pose
        pose = np.array(end_pose, dtype=float, copy=True)
        shift = self.chain_offset[parent, child]
        if self.yaw:
            d = self.dimension
            turn = wrap_angle(pose[:, d] - self.x00[child, self.heading])
            shift = self._turn_to_world(shift, turn)
        pose[:, : self.dimension] -= shift
        return pose

    def place_batch(self, pose: np.ndarray, funnel: np.ndarray):
        """:func:`place_batch` for this library."""
        return place_batch(self.sections, self.rotate, pose, funnel, self.heading, self.sense)

    def place(self, funnel: int, x: np.ndarray) -> Placement:
        """Funnel ``funnel`` placed for state ``x``, as the planners place a first
        funnel."""
        pose = self.first_poses(x, np.array([funnel]))[0]
        return place(self.library.funnels[funnel].x0[0], pose, self.library.placement,
                     self.heading, self.sense, self.vectors)

    def successor_turn(self, after: Placement, parent: int, funnel: int) -> float:
        """The turn of funnel ``funnel`` after ``parent`` placed by ``after``: to
        the parent's nominal end yaw in the world (``shift-xyz-yaw``)."""
        h = self.heading
        end_yaw = self.library.funnels[parent].x0[-1][h] + after.turn
        return float(wrap_angle(end_yaw - self.x00[funnel, h]))

    def inlet_after(self, after: Placement, parent: int, funnel: int, x) -> float:
        """``V/rho`` at time 0 of ``funnel`` placed after ``parent`` (placed by
        ``after``) for state ``x``: turned by :meth:`successor_turn`, translated
        by the projection (``shift-xyz-yaw``; the relation certifies it is at most
        1 wherever in the parent's outlet ``x`` lies)."""
        turn = np.full(self.count, self.successor_turn(after, parent, funnel))
        dev = self._deviation(x, turn)[funnel]
        return float(dev @ self.A0[funnel] @ dev)

    def place_after(self, after: Placement, parent: int, funnel: int, x) -> Placement:
        """Funnel ``funnel`` placed after ``parent`` for state ``x`` (see
        :meth:`inlet_after`)."""
        turn = self.successor_turn(after, parent, funnel)
        dev = self._deviation(x, np.full(self.count, turn))[funnel]
        d = self.dimension
        shift = self._turn_to_world((self.offset[funnel] @ dev)[None], np.array([turn]))[0]
        pose = np.array(pose_of(x, self.heading, d))
        pose[:d] -= shift
        pose[d] = self.x00[funnel, self.heading] + turn
        return place(self.library.funnels[funnel].x0[0], pose, self.library.placement,
                     self.heading, self.sense, self.vectors)

    def track(self, funnel: int, placement: Placement) -> PlacedTrack:
        """Funnel ``funnel`` placed by ``placement``, evaluated along a flight."""
        return PlacedTrack(self.library.funnels[funnel], placement)

    # -- relations ----------------------------------------------------------------
    def preview_relation(self, chain: str) -> np.ndarray:
        """Which funnel may follow which in the preview levels (which only rank
        plans, nothing is certified there): the composability relation, or
        (``nominal``) any funnel whose inlet holds the previous funnel's nominal
        end (a library whose funnels do not compose can still look ahead)."""
        if chain not in PREVIEW_CHAINS:
            raise ValueError(f"unknown preview chain {chain!r}")
        if chain == "composable":
            return self.composable
        return np.array([self.admits(f.x0[-1]) for f in self.library.funnels])

    def position_start_error(self, i: int, j: int) -> np.ndarray:
        """``Sigma (d, d)``: the start position errors of funnel ``j`` placed for any
        state of funnel ``i``'s outlet fill ``{e : e' Sigma^-1 e <= 1}``."""
        outlet = self.library.funnels[i].derived.shape_inv[-1]
        if self.yaw:  # the outlet in j's frame, turned by the nominal successor turn
            h = self.heading
            f = self.library.funnels[i]
            Q = self.model.turn_matrix(float(wrap_angle(f.x0[-1][h] - self.x00[j, h])))
            outlet = Q.T @ outlet @ Q
        P = np.zeros((self.dimension, len(self.shifted)))
        P[np.arange(self.dimension), list(self.model.position)] = 1.0
        P -= self.offset[j]
        return P @ outlet @ P.T

    def start_error(self, i: int, j: int) -> np.ndarray:
        """``Sigma (3, 3)``: the start errors ``(dx, dy, 0)`` of funnel ``j`` placed
        for any state of funnel ``i``'s outlet fill ``{e : e' Sigma^-1 e <= 1}``
        (the planar pose errors: the position rows, then a zero heading row)."""
        outlet = self.library.funnels[i].derived.shape_inv[-1]
        d = self.dimension
        P = np.zeros((d + 1, len(self.shifted)))
        P[np.arange(d), list(self.model.position)] = 1.0
        P[:d] -= self.offset[j]
        return P @ outlet @ P.T
