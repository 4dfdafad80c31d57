"""Core geometry (funnelkit.core) in 2-D and 3-D: polytopes from vertices, shadows,
rigid motions, and the touch value against independent oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from funnelkit.core import Ellipsoid, GeometryError, HPolytope, RigidMotion
from funnelkit.core.ellipsoid import inflate_shape, touch_value
from funnelkit.core.osqp_adapter import OsqpSweptSolver

#: The QP's answers against an independent optimiser (relative).
ORACLE_TOL = 1e-4
SOLVER = OsqpSweptSolver()


def random_polytope(rng, d, center=None, k=None):
    center = rng.uniform(-3, 3, d) if center is None else center
    k = k or int(rng.integers(d + 2, 12))
    return HPolytope.from_vertices(center + rng.normal(size=(k, d)) * rng.uniform(0.3, 1.5, d))


def random_spd(rng, d, lo=0.2, hi=2.0):
    Q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    return Q @ np.diag(rng.uniform(lo, hi, d)) @ Q.T


def oracle_touch(W, c, delta, poly, s_hi=1.0):
    """Least value by SLSQP from many starts (independent of OSQP)."""
    W_inv = np.linalg.inv(W)
    d = len(c)

    def f(z):
        r = z[:d] - c - z[d] * delta
        return r @ W_inv @ r

    cons = [{"type": "ineq", "fun": lambda z: poly.b - poly.A @ z[:d]}]
    best = math.inf
    for v in poly.vertices:
        z0 = np.concatenate([0.5 * (v + poly.vertices.mean(axis=0)), [0.5 * s_hi]])
        res = minimize(f, z0, method="SLSQP", constraints=cons, bounds=[(None, None)] * d
                       + [(0.0, s_hi)], options={"ftol": 1e-12, "maxiter": 500})
        if res.success and np.all(poly.A @ res.x[:d] <= poly.b + 1e-7):
            best = min(best, res.fun)
    return best


@pytest.mark.parametrize("d", [2, 3])
def test_hull_of_vertices_contains_them_and_drops_inner_points(d):
    rng = np.random.default_rng(d)
    pts = rng.normal(size=(30, d))
    poly = HPolytope.from_vertices(pts)
    assert poly.ambient_dimension() == d
    assert np.all(poly.point_in_set(pts, tol=1e-9))
    assert np.allclose(np.linalg.norm(poly.A, axis=1), 1.0)
    assert len(poly.vertices) <= len(pts)
    # Points outside the hull are outside the H-form.
    far = rng.normal(size=(500, d)) * 3
    from scipy.spatial import Delaunay

    assert np.array_equal(poly.point_in_set(far, 1e-12),
                          Delaunay(poly.vertices).find_simplex(far) >= 0)


def test_box_faces_are_merged():
    cube = HPolytope.from_vertices(np.array(np.meshgrid([0, 1], [0, 2], [0, 3])).reshape(3, -1).T)
    assert len(cube.A) == 6
    box = HPolytope.from_box([0, 0, 0], [1, 2, 3])
    assert np.allclose(sorted(cube.b), sorted(box.b))


@pytest.mark.parametrize("bad, words", [
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "flat"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "at least 4"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, math.nan]], "NaN"),
    ([[0, 0], [1, 1], [2, 2]], "flat"),
    ([[0, 0, 0], [1, 0]], "list of points"),
])
def test_bad_vertices_are_refused(bad, words):
    with pytest.raises(GeometryError, match=words):
        HPolytope.from_vertices(bad)


def test_projection_is_the_shadow():
    rng = np.random.default_rng(3)
    P = random_spd(rng, 5)
    E = Ellipsoid(rng.normal(size=5), P)
    shadow = E.projection([0, 2, 4])
    # The shadow's support function equals the ellipsoid's in the kept directions.
    for _ in range(20):
        u = rng.normal(size=3)
        full = np.zeros(5)
        full[[0, 2, 4]] = u
        assert math.isclose(math.sqrt(u @ shadow.W @ u), math.sqrt(full @ E.W @ full))
    assert shadow.ambient_dimension() == 3


@pytest.mark.parametrize("d", [2, 3])
def test_touch_value_matches_an_independent_optimiser(d):
    rng = np.random.default_rng(10 + d)
    for _ in range(15):
        poly = random_polytope(rng, d)
        W = random_spd(rng, d)
        c = rng.uniform(-4, 4, d)
        delta = rng.normal(size=d)
        result = touch_value(W, c, delta, poly, SOLVER)
        want = oracle_touch(W, c, delta, poly)
        assert result.lower <= want * (1 + ORACLE_TOL) + 1e-9
        assert result.lower >= want * (1 - ORACLE_TOL) - 1e-6
        assert result.upper >= result.lower


def test_halfspace_touch_is_the_closed_form():
    E = Ellipsoid.from_shape_inverse([0.0, 0.0, 1.0], np.diag([1.0, 4.0, 9.0]))
    wall = HPolytope.halfspace([0.0, 0.0, 1.0], -2.0)  # z <= -2, 3 below the centre
    result = E.minimum_uniform_scaling_to_touch(wall)
    assert math.isclose(result.lower, 1.0) and math.isclose(result.scaling, 1.0)
    assert not result.qp


def test_ellipsoid_intersects_with_polytope():
    cube = HPolytope.from_box([1, 1, 1], [2, 2, 2])
    assert not Ellipsoid.ball([0, 0, 0], 1.7).intersects_with(cube, SOLVER)  # sqrt(3) = 1.732
    assert Ellipsoid.ball([0, 0, 0], 1.74).intersects_with(cube, SOLVER)
    assert cube.intersects_with(HPolytope.from_box([1.9, 0, 0], [3, 1.5, 1.5]))
    assert not cube.intersects_with(HPolytope.from_box([2.1, 0, 0], [3, 1.5, 1.5]))


def test_inflated_shape_contains_the_minkowski_sum():
    rng = np.random.default_rng(4)
    for d in (2, 3):
        W = random_spd(rng, d)
        r = 0.4
        Wr = inflate_shape(W, r)
        for _ in range(50):  # support functions: h_W + r <= h_Wr
            u = rng.normal(size=d)
            u /= np.linalg.norm(u)
            assert math.sqrt(u @ W @ u) + r <= math.sqrt(u @ Wr @ u) + 1e-12


angles = st.floats(-math.pi, math.pi)
vectors3 = st.lists(st.floats(-5, 5), min_size=3, max_size=3)


@settings(max_examples=50, deadline=None)
@given(t1=vectors3, y1=angles, t2=vectors3, y2=angles, axis=st.sampled_from([0, 1, 2]))
def test_rigid_motions_compose_and_invert(t1, y1, t2, y2, axis):
    a, b = RigidMotion(t1, y1, axis), RigidMotion(t2, y2, axis)
    p = np.array([[0.3, -1.0, 2.0], [4.0, 0.5, -0.5]])
    assert np.allclose(a.compose(b).apply(p), a.apply(b.apply(p)))
    assert np.allclose(a.inverse().apply(a.apply(p)), p)
    assert math.isclose(np.linalg.det(a.rotation), 1.0)
    assert np.allclose(a.apply(p)[:, axis] - p[:, axis], a.translation[axis])  # yaw keeps height


def test_yaw_turns_x_towards_y_and_needs_a_vertical_axis():
    m = RigidMotion([0, 0, 0], math.pi / 2, vertical_axis=2)
    assert np.allclose(m.apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    with pytest.raises(GeometryError, match="cannot turn"):
        RigidMotion([0, 0, 0], 0.1)
    assert np.allclose(RigidMotion([0, 0], math.pi / 2).apply([1.0, 0.0]), [0.0, 1.0])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), yaw=angles)
def test_touch_value_is_invariant_under_a_rigid_motion(seed, yaw):
    rng = np.random.default_rng(seed)
    poly = random_polytope(rng, 3)
    E = Ellipsoid.from_shape_inverse(rng.uniform(-3, 3, 3), random_spd(rng, 3))
    m = RigidMotion(rng.uniform(-10, 10, 3), yaw, 2)
    a = E.minimum_uniform_scaling_to_touch(poly, SOLVER)
    b = E.transformed(m).minimum_uniform_scaling_to_touch(poly.transformed(m), SOLVER)
    assert math.isclose(a.lower, b.lower, rel_tol=1e-4, abs_tol=1e-7)
    assert np.all(poly.transformed(m).point_in_set(m.apply(poly.vertices), tol=1e-9))


def test_core_imports_no_stage_and_no_offline_solver():
    """core/ is the lowest room (LAYOUT.md): it imports neither stage, nor CasADi or cvxpy."""
    import subprocess
    import sys

    code = ("import sys, funnelkit.core, funnelkit.core.osqp_adapter; "
            "bad = [m for m in sys.modules if m.startswith(('funnelkit.online', "
            "'funnelkit.offline', 'casadi', 'cvxpy'))]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
