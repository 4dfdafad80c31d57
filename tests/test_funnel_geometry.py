"""The funnel geometry of a library (online/planning/funnels.py), and condition
(4) of the paper, the projection inlet set, against brute-force oracles:

- the inlet test equals ``V/rho`` of the funnel placed where the planner
  places it, and that placement minimises ``V`` over every translation;
- condition (4) holds exactly for the pairs the relation says compose: every
  sampled outlet state lies in the successor placed for it, and a state that
  does not is found for every pair it refuses;
- the start errors the look-ahead rows are grown by cover every placement an
  outlet state gets, and the nominal successor start is the placement at the
  nominal end.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest_online import make_library
from scipy.optimize import minimize
from test_composability_relation import outlet_boundary

from funnelkit.library.io import read_library
from funnelkit.models import model_for_library
from funnelkit.offline.composability import RULES, composability_matrix
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.placement import Placement


def projected(library):
    """``library`` with condition (4): the relation recomputed, inlet set projection."""
    model = model_for_library(library)
    C, _ = composability_matrix(library.funnels, library.placement, model,
                                rule=RULES["projection"])
    return dataclasses.replace(library, composable=C, inlet_set="projection")


@pytest.fixture(scope="module")
def plane():
    """A plane library placed by translation (heading free, angular), condition (4)."""
    return projected(make_library(placement="shift-xy", rho_scale=3.0))


@pytest.fixture(scope="module")
def geometry(plane):
    return FunnelGeometry(plane)


@pytest.fixture(scope="module")
def slice_geometry(plane):
    """The same funnels under condition (5)."""
    return FunnelGeometry(dataclasses.replace(plane, inlet_set="slice"))


QUAD = Path(__file__).resolve().parents[1] / "libraries" / "quad2d.h5"
#: Outlet boundary states sampled per funnel for the brute-force check of condition (4).
OUTLET_SAMPLES = 600


@pytest.fixture(scope="module")
def quad():
    """The shipped quadrotor library (tracked in git: a missing file fails), whose
    stored relation is condition (4), as recomputed here."""
    library = read_library(QUAD)
    assert library.inlet_set == "projection"
    np.testing.assert_array_equal(library.composable, projected(library).composable)
    return library, FunnelGeometry(library)


def shrunk(library, factors):
    """``library`` with each funnel's inlet level scaled by ``factors`` (smaller
    inlets: some pairs stop composing), the relation recomputed."""
    funnels = []
    for f, k in zip(library.funnels, factors):
        rho = f.rho.copy()
        rho[0] *= k
        funnels.append(dataclasses.replace(f, rho=rho))
    return projected(dataclasses.replace(library, funnels=tuple(funnels)))


def near_inlet(rng, funnel, scale=1.5):
    """A random state around funnel's start, some inside its inlet, some not."""
    L = np.linalg.cholesky(np.linalg.inv(funnel.S[0]) * funnel.rho[0])
    return funnel.x0[0] + scale * rng.uniform() * L @ rng.normal(size=len(funnel.x0[0]))


def value_at(funnel, placement, x):
    return funnel.value(placement.to_own(x), funnel.t[0]) / funnel.rho[0]


@pytest.mark.parametrize("seed", range(6))
def test_the_inlet_test_is_the_least_V_over_translations(plane, geometry, seed):
    rng = np.random.default_rng(seed)
    for f, funnel in enumerate(plane.funnels):
        x = near_inlet(rng, funnel) + np.r_[rng.normal(size=2) * 5.0, 0.0, 0.0]
        placement = geometry.place(f, x)
        value = geometry.inlet(x)[f]
        assert np.isclose(value, value_at(funnel, placement, x), rtol=1e-9, atol=1e-12)
        if value <= 1.0:  # the planner's tree filter counts on this bound
            offset = placement.to_world(funnel.x0[0])[:2] - x[:2]
            assert np.linalg.norm(offset) <= geometry.start_offset + 1e-12

        def shifted(d):
            p = placement
            moved = Placement(p.turn, p.start, (p.position[0] + d[0], p.position[1] + d[1]),
                              p.heading)
            return value_at(funnel, moved, x)

        # An independent minimiser over the translation finds nothing lower.
        best = minimize(shifted, rng.normal(size=2) * 0.3, method="Nelder-Mead",
                        options=dict(xatol=1e-10, fatol=1e-14, maxiter=4000))
        assert best.fun >= value - 1e-9 * max(1.0, value)
        assert np.linalg.norm(best.x) < 1e-4


@pytest.mark.parametrize("seed", range(3))
def test_the_projection_holds_every_state_the_slice_holds(plane, geometry, slice_geometry, seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        x = near_inlet(rng, plane.funnels[0], 2.0)
        assert np.all(geometry.inlet(x) <= slice_geometry.inlet(x) * (1 + 1e-12) + 1e-12)


def placed_value(geometry, j, x) -> float:
    """``V_j / rho_j`` at t = 0 of funnel ``j`` placed for state ``x`` by the
    placement rule, evaluated in its own frame (not the geometry's inlet test)."""
    funnel = geometry.library.funnels[j]
    return value_at(funnel, geometry.place(j, x), x)


@pytest.mark.parametrize("inlets", ["shipped", "shrunk"])
def test_condition_4_is_exact_on_the_relation(quad, inlets):
    """Composable pairs: every sampled outlet state is in the successor placed for
    it.  Refused pairs: some outlet state is not (a witness, found by search from
    the worst sample).  Whatever the shipped library's relation says is checked;
    with some inlets shrunk, both kinds of pair occur."""
    plane, geometry = quad
    if inlets == "shrunk":
        plane = shrunk(plane, [1.0, 0.5, 0.6, 0.7, 0.8][: len(plane.funnels)])
        geometry = FunnelGeometry(plane)
        assert plane.composable.any() and not plane.composable.all()
    rng = np.random.default_rng(1)
    for i, fi in enumerate(plane.funnels):
        states = outlet_boundary(fi, rng, OUTLET_SAMPLES)
        L = np.linalg.cholesky(np.linalg.inv(fi.S[-1]) * fi.rho[-1])
        for j in range(len(plane.funnels)):
            values = np.array([placed_value(geometry, j, x) for x in states])
            if plane.composable[i, j]:
                assert values.max() <= 1.0 + 1e-9, (fi.name, j)
                continue

            def negative(z, j=j):
                return -placed_value(geometry, j, fi.x0[-1] + L @ (z / np.linalg.norm(z)))

            z0 = np.linalg.solve(L, states[np.argmax(values)] - fi.x0[-1])
            worst = -minimize(negative, z0, method="Nelder-Mead").fun
            assert worst > 1.0, (fi.name, j, worst)


@pytest.mark.parametrize("which", ["plane", "quad"])
def test_look_ahead_start_errors_cover_every_outlet_state(which, request):
    """The successor placed for any outlet state starts inside the nominal start
    (+) the start-error ellipse the grown rows are built for, and at the nominal
    end it starts at the nominal start."""
    if which == "plane":
        plane, geometry = request.getfixturevalue("plane"), request.getfixturevalue("geometry")
    else:
        plane, geometry = request.getfixturevalue("quad")
    heading = geometry.heading
    rng = np.random.default_rng(2)
    P = np.array([3.0, -2.0, 0.0])  # where the predecessor starts (world)
    for i, fi in enumerate(plane.funnels):
        placed = geometry.place_batch(P[None], np.array([i]))
        first = Placement(float(placed[0][0]), tuple(placed[1][0]), tuple(placed[2][0]), heading)
        end_pose = placed[3]
        for j in range(len(plane.funnels)):
            nominal = geometry.child_poses(end_pose, np.array([i]), np.array([j]))[0]
            at_end = geometry.place(j, first.to_world(fi.x0[-1]))
            start_j = plane.funnels[j].x0[0][:2]
            assert np.allclose(at_end.to_world(start_j)[:2], nominal[:2], atol=1e-9)
            Sigma = geometry.start_error(i, j)[:2, :2]
            worst = 0.0
            for x in outlet_boundary(fi, rng, 400):
                start = geometry.place(j, first.to_world(x)).to_world(start_j)[:2]
                e = start - nominal[:2]
                worst = max(worst, float(e @ np.linalg.solve(Sigma, e)))
            # Covered, and not loosely: the samples come near the ellipse's edge.
            assert 0.8 <= worst <= 1.0 + 1e-9, (i, j, worst)
            assert np.sqrt(np.linalg.eigvalsh(Sigma)[-1]) <= geometry.sections.outlet_shift[i] \
                + 1e-12


def test_the_config_refuses_projection_with_a_turning_placement():
    from funnelkit.config.build import parse_config
    from funnelkit.core.errors import ConfigError

    root = Path(__file__).resolve().parents[1]
    text = (root / "configs" / "plane2d.yaml").read_text()
    assert "composability:" in text
    text = text.replace("composability:", "composability:\n  inlet_set: projection", 1)
    with pytest.raises(ConfigError, match="composability.inlet_set"):
        parse_config(text)
    quad = (root / "configs" / "quad2d.yaml").read_text()  # it declares projection itself
    assert parse_config(quad).inlet_set == "projection"
