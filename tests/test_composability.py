"""Composability: the S-lemma containment against sampling."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.offline.composability import ellipsoid_contains

#: Cases with a margin this close to zero are left to the exact test only.
AMBIGUOUS = 1e-3


def random_ellipse(rng, scale):
    M = rng.normal(size=(2, 2))
    return np.linalg.inv(scale**2 * (M @ M.T + 0.2 * np.eye(2)))


def boundary(A, c, n=2000):
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    eigvals, eigvecs = np.linalg.eigh(A)
    A_inv_half = (eigvecs / np.sqrt(eigvals)) @ eigvecs.T
    return c + u @ A_inv_half


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.2, 1.5))
def test_containment_agrees_with_boundary_sampling(seed, inner_scale):
    rng = np.random.default_rng(seed)
    A_out, A_in = random_ellipse(rng, 1.0), random_ellipse(rng, inner_scale)
    c_in = rng.normal(size=2) * 0.5
    contained, margin = ellipsoid_contains(A_out, np.zeros(2), A_in, c_in)
    points = boundary(A_in, c_in)
    q = np.einsum("ni,ij,nj->n", points, A_out, points)
    if abs(margin) < AMBIGUOUS:
        return
    if contained:
        assert np.all(q <= 1 + 1e-9)
    else:
        assert np.any(q > 1)


def test_one_dimensional_intervals():
    # [c - r, c + r] inside [-1, 1] iff |c| + r <= 1.
    for c, r, expect in [(0.4, 0.5, True), (0.6, 0.5, False), (0.0, 1.0, True), (-0.3, 0.69, True)]:
        contained, _ = ellipsoid_contains(np.eye(1), [0.0], np.eye(1) / r**2, [c])
        assert contained == expect
