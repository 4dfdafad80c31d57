"""The one shared shape/finite/symmetric check used by every data object."""

from __future__ import annotations

import numpy as np

from funnelkit.core.errors import FunnelkitError

SYMMETRY_TOL = 1e-8


class ArrayValidationError(FunnelkitError, ValueError):
    """An array does not have the expected shape or properties."""


def checked_array(
    name: str,
    value,
    shape: tuple,
    *,
    finite: bool = True,
    symmetric: bool = False,
    positive_definite: bool = False,
    positive: bool = False,
    increasing: bool = False,
    readonly: bool = True,
) -> np.ndarray:
    """Return ``value`` as a float array after checking it.

    ``shape`` may hold ``None`` for a free dimension.  Messages read
    "name: expected ... found ...".  The returned array is read-only.
    """
    array = np.array(value, dtype=float)
    if array.ndim != len(shape) or any(
        want is not None and want != got for want, got in zip(shape, array.shape)
    ):
        wanted = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ArrayValidationError(f"{name}: expected shape {wanted}, found {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise ArrayValidationError(f"{name}: expected finite values, found NaN or inf")
    if symmetric or positive_definite:
        asym = np.max(np.abs(array - np.swapaxes(array, -1, -2)), initial=0.0)
        scale = max(1.0, np.max(np.abs(array), initial=0.0))
        if asym > SYMMETRY_TOL * scale:
            raise ArrayValidationError(
                f"{name}: expected a symmetric matrix, found asymmetry {asym:.3g}"
            )
        array = 0.5 * (array + np.swapaxes(array, -1, -2))
    if positive_definite:
        eig = np.linalg.eigvalsh(array).min() if array.size else 1.0
        if eig <= 0.0:
            raise ArrayValidationError(
                f"{name}: expected a positive definite matrix, found eigenvalue {eig:.3g}"
            )
    if positive and not np.all(array > 0.0):
        raise ArrayValidationError(f"{name}: expected positive values, found {array.min():.3g}")
    if increasing and not np.all(np.diff(array) > 0.0):
        raise ArrayValidationError(f"{name}: expected strictly increasing values")
    if readonly:
        array.setflags(write=False)
    return array


def wrap_angle(angle):
    """Wrap angles to (-pi, pi]."""
    wrapped = np.remainder(np.asarray(angle) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)
