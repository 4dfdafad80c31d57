"""The composability relation (condition (5)) against a brute-force oracle.

The oracle does what the planner does: it samples states on funnel i's outlet
boundary, places funnel j at each state's pose (``online.placement.place``, the
library's placement rule) and asks whether the state lies in j's placed inlet
(``Funnel.value <= rho``).  Nothing of composability.py's projection, slice or
S-lemma is used.  Pairs whose sampled worst case lies within AMBIGUOUS of the
inlet's level are left to the exact test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest_online import PLANE_HEADING

from funnelkit.core.arrays import wrap_angle
from funnelkit.models import model_for_library
from funnelkit.offline.composability import (
    composability_matrix,
    composable_fixed,
    composable_pair,
    heading_rotation,
)
from funnelkit.online.planning.placement import place, pose_of

#: Outlet boundary states sampled per pair.
SAMPLES = 2000
#: Boundary sampling underestimates the worst ratio by ~(1/SAMPLES)^(2/3) (a
#: 4-sphere's cap); pairs closer than this to the inlet's level are ambiguous.
AMBIGUOUS = 0.03
#: Placing exactly reproduces the funnel's own level sets (rounding).
PLACEMENT_TOL = 1e-9
#: Successor inlets scaled by these factors give pairs on both sides of (5).
INLET_SCALES = (0.5, 0.85, 1.0, 15.0, 25.0, 300.0)


def outlet_boundary(funnel, rng, count=SAMPLES) -> np.ndarray:
    S, rho, centre = funnel.S[-1], funnel.rho[-1], funnel.x0[-1]
    w, V = np.linalg.eigh(S)
    root_inv = (V / np.sqrt(w)) @ V.T
    z = rng.normal(size=(count, len(centre)))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    return centre + math.sqrt(rho) * z @ root_inv


def worst_ratio(f_i, f_j, mode, rng, fixed=False) -> float:
    """Largest ``V_j / rho_j`` at t = 0 over sampled outlet states of i, j placed
    at each state's pose (or, ``fixed``, once at i's nominal end pose)."""
    states = outlet_boundary(f_i, rng)
    if fixed:
        pose = pose_of(f_i.x0[-1], PLANE_HEADING)
        own = place(f_j.x0[0], pose, mode, PLANE_HEADING).to_own(states)
    else:
        own = np.array([place(f_j.x0[0], pose_of(x, PLANE_HEADING), mode, PLANE_HEADING).to_own(x)
                        for x in states])
    xbar = own - f_j.x0[0]
    xbar = np.where(f_j.angular, wrap_angle(xbar), xbar)  # as Funnel.deviation
    values = np.einsum("ki,ij,kj->k", xbar, f_j.S[0], xbar)
    if not fixed:  # the vectorised value is Funnel.value's
        assert math.isclose(values[0], f_j.value(own[0], f_j.t[0]), rel_tol=1e-12)
    return float(values.max() / f_j.rho[0])


def successors(lib):
    """The library's funnels and variants: inlets scaled, heading turned by 2 pi."""
    out = []
    for funnel in lib.funnels:
        for scale in INLET_SCALES:
            out.append(
                dataclasses.replace(funnel, name=f"{funnel.name}*{scale}", rho=funnel.rho * scale)
            )
    x0 = lib.funnels[0].x0.copy()
    x0[:, 2] += 2.0 * math.pi  # the same funnel: headings are angles
    out.append(
        dataclasses.replace(lib.funnels[0], name="wrapped", x0=x0, rho=lib.funnels[0].rho * 30)
    )
    return out


def predecessors(lib):
    """The library's funnels, and each with its yaw rate coupled to the other
    coordinates (the synthetic outlets are diagonal, where the projection onto
    the yaw rate and the slice through it coincide)."""
    P = np.eye(4)
    P[3, :3] = [0.4, -0.3, 0.8]
    out = list(lib.funnels)
    for funnel in lib.funnels:
        S = P @ funnel.S @ P.T
        out.append(
            dataclasses.replace(funnel, name=f"{funnel.name}~", S=S, Sdot=P @ funnel.Sdot @ P.T)
        )
    return out


@pytest.mark.parametrize("mode", ["shift-xy-heading", "shift-xy"])
@pytest.mark.parametrize("rule", [composable_pair, composable_fixed], ids=["pair", "fixed"])
def test_relation_agrees_with_placing_sampled_outlet_states(lib, mode, rule):
    model = model_for_library(lib)
    rng = np.random.default_rng(0)
    verdicts = {True: 0, False: 0}
    for f_i in predecessors(lib):
        for f_j in successors(lib):
            contained, _ = rule(f_i, f_j, mode, model)
            worst = worst_ratio(f_i, f_j, mode, rng, fixed=rule is composable_fixed)
            if contained:
                assert worst <= 1.0 + PLACEMENT_TOL, (f_i.name, f_j.name, worst)
            elif worst < 1.0 - AMBIGUOUS:
                raise AssertionError(f"{f_i.name} -> {f_j.name}: refused, but sampled {worst}")
            if abs(worst - 1.0) > AMBIGUOUS:
                verdicts[bool(contained)] += 1
    # Both verdicts occur, clear of the ambiguous band: the oracle can disagree either way.
    assert verdicts[True] >= 3 and verdicts[False] >= 3, verdicts


def test_a_pair_that_must_fail(lib):
    """A straight outlet into a straight inlet of a quarter of its size: some
    outlet state has a yaw rate the inlet does not hold."""
    straight = lib.funnel("straight")
    small = dataclasses.replace(straight, rho=straight.rho * 0.25)
    contained, margin = composable_pair(straight, small, "shift-xy-heading", model_for_library(lib))
    assert not contained and margin < 0
    assert worst_ratio(straight, small, "shift-xy-heading", np.random.default_rng(1)) > 1.0


def test_matrix_matches_the_yaw_rate_closed_form(lib):
    """For this library only the yaw rate is left after placement, and both ends
    have zero nominal yaw rate, so ``i -> j`` iff the outlet's yaw-rate half-width
    is at most the inlet slice's: ``rho_i(T) (S_i(T)^-1)[3,3] <= rho_j(0) / S_j(0)[3,3]``
    (conftest_online builds ``lib.composable`` from it)."""
    model = model_for_library(lib)
    funnels = [f for f in successors(lib)]
    C, _ = composability_matrix(lib.funnels, "shift-xy-heading", model)
    np.testing.assert_array_equal(C, lib.composable)
    for f_i in predecessors(lib):
        for f_j in funnels:
            outlet = f_i.rho[-1] * np.linalg.inv(f_i.S[-1])[3, 3]
            inlet = f_j.rho[0] / f_j.S[0][3, 3]
            if abs(outlet / inlet - 1.0) > 1e-6:
                assert composable_pair(f_i, f_j, "shift-xy-heading", model)[0] == (outlet <= inlet)


def test_heading_rotation_is_the_placements_linear_part():
    """composable_fixed turns the inlet's shape by heading_rotation; it must be the
    placement's own map of deviations."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        start = np.array([*rng.normal(size=2), rng.uniform(-math.pi, math.pi), rng.normal()])
        pose = (*rng.normal(size=2) * 10, rng.uniform(-math.pi, math.pi))
        placement = place(start, pose, "shift-xy-heading", PLANE_HEADING)
        dx = rng.normal(size=4)
        moved = placement.to_world(start + dx) - placement.to_world(start)
        np.testing.assert_allclose(moved, heading_rotation(placement.turn) @ dx, atol=1e-12)
