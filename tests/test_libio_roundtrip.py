"""libio: a library written and read back is the library, field by field.

Two libraries go round: the synthetic one of conftest_online with the
diagnostics and extras a build writes added, and the shipped
libraries/plane2d.h5 (read, written again, read again).  HDF5 stores float64
exactly, so every array must come back bit for bit.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest
from conftest_online import make_library

from funnelkit.library.io import read_library, write_library
from funnelkit.library.types import Funnel, FunnelLibrary

SHIPPED = Path(__file__).resolve().parents[1] / "libraries" / "plane2d.h5"


def assert_same_value(a, b, where: str) -> None:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, where
        if a.dtype.kind in "OSU" or b.dtype.kind in "OSU":
            text = [
                [v.decode() if isinstance(v, bytes) else str(v) for v in x.ravel()] for x in (a, b)
            ]
            assert text[0] == text[1], where
        else:
            assert a.dtype.kind == b.dtype.kind, (where, a.dtype, b.dtype)
            np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, (list, tuple)) and a and isinstance(a[0], str):
        assert list(a) == [v.decode() if isinstance(v, bytes) else v for v in b], where
    else:
        assert type(a) is type(b) or {type(a), type(b)} <= {int, float}, (where, a, b)
        assert a == b or (a != a and b != b), (where, a, b)  # NaN equals NaN here


def assert_same_funnel(a: Funnel, b: Funnel) -> None:
    for f in dataclasses.fields(Funnel):
        if f.name != "diagnostics":
            assert_same_value(getattr(a, f.name), getattr(b, f.name), f"{a.name}.{f.name}")
    assert set(a.diagnostics) == set(b.diagnostics), a.name
    for key, value in a.diagnostics.items():
        assert_same_value(value, b.diagnostics[key], f"{a.name}.diagnostics[{key}]")


def assert_same_library(a: FunnelLibrary, b: FunnelLibrary) -> None:
    for f in dataclasses.fields(FunnelLibrary):
        if f.name == "funnels":
            assert [x.name for x in a.funnels] == [x.name for x in b.funnels]
            for x, y in zip(a.funnels, b.funnels):
                assert_same_funnel(x, y)
        elif f.name == "extras":
            assert set(a.extras) == set(b.extras)
            for key, value in a.extras.items():
                assert_same_value(value, b.extras[key], f"extras[{key}]")
        else:
            assert_same_value(getattr(a, f.name), getattr(b, f.name), f.name)


def built_like(library: FunnelLibrary) -> FunnelLibrary:
    """The synthetic library with what a build adds: per-step diagnostics,
    scalar ones, extras, a composability pattern and the config's hash."""
    rng = np.random.default_rng(0)
    funnels = []
    for k, funnel in enumerate(library.funnels):
        steps = len(funnel.t) - 1
        # The per-step certificate figures end at the funnel's own (the reader checks).
        gram = funnel.min_gram_eig * rng.uniform(1.0, 10.0, steps)
        gram[steps // 2] = funnel.min_gram_eig
        residual = funnel.max_residual * rng.uniform(0.01, 1.0, steps)
        residual[-1] = funnel.max_residual
        diagnostics = {
            "solve_time_s": rng.uniform(0.1, 0.5, steps),
            "gram_min_eig": gram,
            "residual": residual,
            "remainder": rng.uniform(1e-8, 1e-7, steps),
            "solve_status": ["optimal"] * (steps - 1) + ["optimal_inaccurate"],
            "seconds": 1.25 + k,
            "taylor_order": 3,
            "certificate": "interval",
            "remainder_bound": True,
        }
        funnels.append(dataclasses.replace(funnel, diagnostics=diagnostics))
    F = len(funnels)
    composable = np.eye(F, dtype=bool)
    composable[0, -1] = True
    return dataclasses.replace(
        library,
        funnels=tuple(funnels),
        composable=composable,
        config_sha256=hashlib.sha256(library.config_yaml.encode()).hexdigest(),
        extras={
            "composable_margin": rng.normal(size=(F, F)),
            "composable_without_shift": (rng.uniform(size=(F, F)) < 0.5).astype(np.uint8),
        },
    )


def test_a_written_library_reads_back_field_by_field(tmp_path):
    library = built_like(make_library())
    path = tmp_path / "small.h5"
    write_library(library, path)
    assert_same_library(library, read_library(path))
    assert [p.name for p in tmp_path.iterdir()] == ["small.h5"]  # no temporary left behind


def test_the_comparison_sees_a_changed_field(tmp_path):
    """The round trip's check is not vacuous: one changed number is found."""
    library = built_like(make_library())
    funnel = library.funnels[1]
    S = funnel.S.copy()
    S[3] = S[3] * (1.0 + 1e-15 * 8)
    changed = dataclasses.replace(
        library,
        funnels=(library.funnels[0], dataclasses.replace(funnel, S=S), *library.funnels[2:]),
    )
    with pytest.raises(AssertionError):
        assert_same_library(library, changed)


@pytest.mark.skipif(not SHIPPED.exists(), reason="the shipped library is not built")
def test_the_shipped_library_survives_a_rewrite(tmp_path):
    library = read_library(SHIPPED)
    path = tmp_path / "copy.h5"
    write_library(library, path)
    assert_same_library(library, read_library(path))


def test_the_inlet_set_round_trips_and_version_2_files_read_as_slice(tmp_path):
    import h5py

    from funnelkit.core.errors import LibraryFormatError

    library = dataclasses.replace(built_like(make_library(placement="shift-xy")),
                                  inlet_set="projection")
    path = tmp_path / "projection.h5"
    write_library(library, path)
    assert_same_library(library, read_library(path))
    with h5py.File(path) as h5:
        assert h5["composable"].attrs["inlet_set"] == "projection"
    # A version 2 file has no inlet set: its relation is condition (5), the slice.
    old = tmp_path / "v2.h5"
    write_library(dataclasses.replace(library, inlet_set="slice"), old)
    with h5py.File(old, "a") as h5:
        h5.attrs["format_version"] = 2
        del h5["composable"].attrs["inlet_set"]
    assert read_library(old).inlet_set == "slice"
    # Version 3 needs the attribute, and version 2 may not carry one.
    with h5py.File(old, "a") as h5:
        h5.attrs["format_version"] = 3
    with pytest.raises(LibraryFormatError, match="inlet_set"):
        read_library(old)
    with h5py.File(path, "a") as h5:
        h5.attrs["format_version"] = 2
    with pytest.raises(LibraryFormatError, match="inlet_set"):
        read_library(path)


def test_projection_with_a_turning_placement_is_refused(tmp_path):
    from funnelkit.core.errors import LibraryFormatError

    library = dataclasses.replace(built_like(make_library()), inlet_set="projection")
    with pytest.raises(LibraryFormatError, match="inlet_set"):
        write_library(library, tmp_path / "bad.h5")
