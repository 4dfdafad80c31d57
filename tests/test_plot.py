"""Projected funnel ellipses against brute force, and the Figure 3 file."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.core.errors import ConfigError, OutputError
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.plots.library import plot_library, projected_ellipse

#: Sampled 4-D points must project inside the ellipse up to rounding (relative).
INSIDE_TOL = 1e-9
#: Max over 2e5 sphere samples reaches the support function to within this (relative).
SAMPLED_SUPPORT_TOL = 2e-3
#: A polygon of DENSE_POINTS boundary points reaches the support function to within 1 - cos(pi/n).
DENSE_POINTS = 2048
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def random_ellipsoid(seed: int) -> tuple[np.ndarray, float, np.ndarray]:
    """A strongly correlated 4-D ``S``, a level ``rho`` and a centre."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((4, 4))
    S = A @ A.T + 0.05 * np.eye(4)
    return S, float(rng.uniform(0.1, 3.0)), rng.uniform(-10.0, 10.0, 4)


def sphere_points(S: np.ndarray, rho: float, center: np.ndarray, count: int, seed: int):
    """``count`` points on the boundary of ``{(x - c)' S (x - c) <= rho}``."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((count, 4))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w, Q = np.linalg.eigh(S)
    return center + np.sqrt(rho) * u @ ((Q / np.sqrt(w)) @ Q.T)


def closed_form_support(S: np.ndarray, rho: float, d: np.ndarray, coords=(0, 1)) -> float:
    M = np.linalg.inv(S)[np.ix_(coords, coords)]
    return float(np.sqrt(rho * d @ M @ d))


@pytest.mark.parametrize("coords", [(0, 1), (1, 2), (0, 3)])
def test_projected_samples_lie_inside(coords):
    S, rho, center = random_ellipsoid(0)
    points = sphere_points(S, rho, center, 20000, seed=1)[:, list(coords)]
    M = np.linalg.inv(S)[np.ix_(coords, coords)]
    z = points - center[list(coords)]
    level = np.einsum("ni,ij,nj->n", z, np.linalg.inv(M), z)
    assert np.all(level <= rho * (1.0 + INSIDE_TOL))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_support_function_matches_samples_and_closed_form(seed):
    S, rho, center = random_ellipsoid(seed)
    boundary = projected_ellipse(S, rho, center, n=DENSE_POINTS) - center[:2]
    samples = sphere_points(S, rho, center, 200000, seed=seed)[:, :2] - center[:2]
    for angle in np.linspace(0.0, np.pi, 5):
        d = np.array([np.cos(angle), np.sin(angle)])
        exact = closed_form_support(S, rho, d)
        assert np.max(boundary @ d) <= exact * (1.0 + INSIDE_TOL)
        assert np.max(boundary @ d) >= exact * np.cos(np.pi / DENSE_POINTS) * (1.0 - INSIDE_TOL)
        assert np.max(samples @ d) <= exact * (1.0 + INSIDE_TOL)
        assert np.max(samples @ d) >= exact * (1.0 - SAMPLED_SUPPORT_TOL)


def test_boundary_points_lie_on_the_projected_ellipse_counter_clockwise():
    S, rho, center = random_ellipsoid(3)
    boundary = projected_ellipse(S, rho, center)
    assert boundary.shape == (64, 2)
    M = np.linalg.inv(S)[:2, :2]
    z = boundary - center[:2]
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", z, np.linalg.inv(M), z), rho)
    x, y = z.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0.0
    np.testing.assert_allclose(projected_ellipse(S, rho, center[:2]), boundary)


def test_projection_is_larger_than_the_slice():
    S, rho, center = random_ellipsoid(4)
    d = np.array([1.0, 0.0])
    slice_support = float(np.sqrt(rho * d @ np.linalg.inv(S[:2, :2]) @ d))
    assert closed_form_support(S, rho, d) > slice_support


def small_library() -> FunnelLibrary:
    t = np.linspace(0.0, 1.0, 11)
    N = len(t)
    funnels = []
    for k, (rate, verified) in enumerate([(-0.6, True), (0.0, True), (0.6, False)]):
        psi = np.pi / 2 + rate * t
        x0 = np.stack([-4.0 * rate * t**2, 10.0 * t, psi, np.full(N, rate)], axis=1)
        S = np.diag([4.0, 1.0, 10.0, 1.0]) + 0.5 * np.ones((4, 4))
        funnels.append(
            Funnel(
                f"F{k}", t, x0, np.zeros((N, 1)), np.zeros((N, 1, 4)),
                np.repeat(S[None], N, 0), np.zeros((N, 4, 4)), 0.5 + t, verified=verified,
            )
        )  # fmt: skip
    return FunnelLibrary(
        "plane2d", ("x", "y", "psi", "psidot"),
        {"v_nominal": 10.0, "v_min": 9.5, "v_max": 10.5, "wind_min": -0.3, "wind_max": 0.3,
         "wind_set": "x-interval"},
        tuple(funnels), np.zeros((3, 3)), "end", input_min=(-20.0,), input_max=(20.0,),
    )  # fmt: skip


@pytest.fixture(scope="module")
def library() -> FunnelLibrary:
    return small_library()


@pytest.mark.parametrize("trajectories_only", [False, True])
def test_plot_writes_a_png(library, tmp_path, trajectories_only):
    path = plot_library(library, tmp_path / "library.png", trajectories_only)
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert path.stat().st_size > 10_000


def test_plot_of_selected_funnels(library, tmp_path):
    path = plot_library(library, tmp_path / "three.png", names=["F0", "F2"])
    assert path.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(ConfigError):
        plot_library(library, tmp_path / "bad.png", names=["nope"])


def test_unwritable_path_raises_output_error(library, tmp_path):
    with pytest.raises(OutputError):
        plot_library(library, tmp_path / "missing" / "library.png")
    with pytest.raises(OutputError):
        plot_library(library, tmp_path)  # a directory
