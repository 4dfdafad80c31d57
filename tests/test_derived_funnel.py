"""The derived-funnel object (funnelkit.library.types.derived): each quantity against an
independent computation from the stored arrays, and one copy shared by every
consumer."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from funnelkit.library.io import read_library

ROOT = Path(__file__).resolve().parents[1]
#: Residual of M M^-1 = I, relative to the condition number.
INVERSE_TOL = 1e-10
#: How close the optimised support of a section comes to sqrt(d' W d) (relative).
SUPPORT_TOL = 1e-6
#: Points on a sampled section boundary lie in the shadow up to this much (V/rho).
BOUNDARY_TOL = 1e-9
#: Boundary points sampled per section.
POINTS = 4000


@pytest.fixture(scope="module", params=["plane2d", "quad3d"])
def library(request):
    return read_library(ROOT / "libraries" / f"{request.param}.h5")


def boundary_points(S: np.ndarray, rho: float, rng, count: int = POINTS) -> np.ndarray:
    """Deviations on ``xbar' S xbar = rho``, from S's own eigen-decomposition."""
    lam, V = np.linalg.eigh(S)
    u = rng.normal(size=(count, len(S)))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return np.sqrt(rho) * (u / np.sqrt(lam)) @ V.T


def largest_along(S: np.ndarray, rho: float, coords, direction) -> float:
    """``max d . xbar[coords]`` over the section ``xbar' S xbar <= rho``, by SLSQP."""
    c = np.zeros(len(S))
    c[list(coords)] = direction
    result = minimize(lambda x: -c @ x, np.zeros(len(S)), jac=lambda x: -c, method="SLSQP",
                      constraints=[{"type": "ineq", "fun": lambda x: rho - x @ S @ x,
                                    "jac": lambda x: -2.0 * S @ x}],
                      options={"ftol": 1e-14, "maxiter": 500})
    return float(-result.fun)


def test_shape_and_its_inverse(library):
    for f in library.funnels:
        d = f.derived
        residual = np.einsum("kij,kjl->kil", d.shape, d.shape_inv) - np.eye(f.S.shape[1])
        scale = np.linalg.cond(f.S)
        assert np.max(np.abs(residual) / scale[:, None, None]) < INVERSE_TOL
        np.testing.assert_array_equal(d.shape * f.rho[:, None, None], f.S * 1.0)


def test_the_shadow_is_the_projection_of_the_section(library):
    rng = np.random.default_rng(3)
    coords = [0, 1]
    for f in library.funnels[:4]:
        W = f.derived.shadow(coords)
        for k in (0, len(f.t) // 2, len(f.t) - 1):
            p = boundary_points(f.S[k], f.rho[k], rng)[:, coords]
            inside = np.einsum("ki,ij,kj->k", p, np.linalg.inv(W[k]), p)
            assert inside.max() <= 1.0 + BOUNDARY_TOL  # every point projects inside
            for direction in rng.normal(size=(3, 2)):
                support = np.sqrt(direction @ W[k] @ direction)
                assert np.max(p @ direction) <= (1 + BOUNDARY_TOL) * support
                best = largest_along(f.S[k], f.rho[k], coords, direction)
                assert best == pytest.approx(support, rel=SUPPORT_TOL)
            half = f.derived.half_widths(k)
            assert np.all(np.max(np.abs(boundary_points(f.S[k], f.rho[k], rng)), axis=0)
                          <= half * (1 + BOUNDARY_TOL))
            np.testing.assert_allclose(half[coords], np.sqrt(np.diag(W[k])), rtol=1e-12)


def test_interpolation_is_linear_between_samples_and_clipped_outside(library):
    rng = np.random.default_rng(4)
    for f in library.funnels[:3]:
        times = np.concatenate([rng.uniform(f.t[0] - 0.5, f.t[-1] + 0.5, 40), f.t])
        for t in times:
            expected = [np.interp(t, f.t, f.x0[:, j]) for j in range(f.x0.shape[1])]
            np.testing.assert_allclose(f.interpolate("x0", t), expected, rtol=0, atol=1e-12)
            assert f.interpolate("rho", t) == pytest.approx(np.interp(t, f.t, f.rho), rel=1e-12)
            i, a = f.derived.weights(t)
            assert 0 <= i <= len(f.t) - 2 and 0.0 <= a <= 1.0


def test_ratio_is_the_inlet_test(library):
    rng = np.random.default_rng(5)
    for f in library.funnels[:4]:
        xbar = boundary_points(f.S[0], f.rho[0], rng, 50)
        angular = np.asarray(f.angular)
        for scale, inside in ((0.99, True), (1.01, False)):
            for e in scale * xbar:
                if np.any(np.abs(e[angular]) >= np.pi):
                    continue  # wrapping would move the point
                ratio = f.derived.ratio(f.x0[0] + e, f.t[0])
                assert (ratio <= 1.0) == inside
                assert ratio == pytest.approx(scale**2, rel=1e-9)


def test_one_copy_read_only(library):
    f = library.funnels[0]
    assert f.derived is f.derived
    for array in (f.derived.S_inv, f.derived.shape, f.derived.shape_inv):
        assert not array.flags.writeable


#: The consumers that once derived rho S^-1, shadows or S/rho themselves.
CONSUMERS = ("online/planning/sections.py", "online/planning/funnels.py",
             "online/planning/swept_shadow.py", "online/planning/tracking.py",
             "offline/composability.py", "plots/flight.py", "plots/flight3d.py", "api.py",
             "library/check.py", "library/types.py")


def test_no_consumer_inverts_a_stored_funnels_S():
    pattern = re.compile(r"inv\(\s*\w+\.S\b|\w+\.S\[[^\]]*\]\s*/\s*\w+\.rho|\w+\.S\s*/\s*\w+\.rho")
    found = {}
    for name in CONSUMERS:
        text = (ROOT / "funnelkit" / name).read_text()
        hits = pattern.findall(text)
        if hits:
            found[name] = hits
    assert found == {}
