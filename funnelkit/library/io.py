"""Reading and writing the HDF5 funnel library (format ``funnelkit.library.types`` v2).

Version 2 (funnels certified within the plant's input limits, stored as the
``/model`` attributes ``input_min`` and ``input_max``) replaced version 1,
whose files are refused: they must be rebuilt.

The only module that touches HDF5: it reads a file into plain nodes, bounded
in size, and :mod:`funnelkit.library.schema` validates them.  Writes are
atomic: a temporary file in the same folder, then a rename, so an
interrupted write never leaves a truncated library at the output path.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from funnelkit.core.errors import LibraryFormatError, OutputError
from funnelkit.core.limits import MAX_FUNNELS
from funnelkit.library.schema import (
    DIAGNOSTIC_DATASETS,
    FORMAT,
    FORMAT_VERSION,  # noqa: F401 (read by callers as libio.FORMAT_VERSION)
    FUNNEL_DATASETS,
    SUCCESSOR_TURNS,
    YAW_FORMAT_VERSION,
    format_version_of,
)
from funnelkit.library.types import Funnel, FunnelLibrary

#: Values in one dataset or attribute, and in a whole library file, at most.
MAX_DATASET_ELEMENTS = 4_000_000
MAX_LIBRARY_ELEMENTS = 40_000_000


def file_sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_writer(path, write):
    """Call ``write(tmp_path)`` then rename over ``path``; clean up on failure."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OutputError(f"{path}: cannot write, folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
        os.close(fd)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        write(tmp)
        # mkstemp creates the file 0600; give it the permissions of a file
        # the user's umask would have made.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write ({exc.strerror})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def is_library_file(path) -> bool:
    """Whether ``path`` is an HDF5 file whose ``format`` attribute says funnelkit library."""
    import h5py

    try:
        with h5py.File(path, "r") as h5:
            fmt = h5.attrs.get("format")
    except (OSError, ValueError, TypeError):
        return False
    if isinstance(fmt, bytes):
        fmt = fmt.decode("utf-8", "replace")
    return fmt == FORMAT


def write_library(library: FunnelLibrary, path) -> None:
    """Write ``library`` atomically; it is first checked as the reader will check it
    (:func:`funnelkit.library.check.check_library`), so nothing unreadable is written.
    ``config_sha256`` is the hash of ``config_yaml`` (computed here)."""
    import dataclasses

    import h5py

    from funnelkit.library.check import check_library

    sha = hashlib.sha256(library.config_yaml.encode()).hexdigest()
    library = dataclasses.replace(library, config_sha256=sha)
    check_library(library, path)

    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FORMAT
            version = format_version_of(library)
            h5.attrs["format_version"] = version
            h5.attrs["model"] = library.model
            h5.attrs["config_yaml"] = library.config_yaml
            h5.attrs["config_sha256"] = library.config_sha256
            h5.attrs["funnelkit_version"] = library.funnelkit_version
            model = h5.create_group("model")
            # The model's own parameters, by name and kind (Model.parameter_kinds).
            from funnelkit.models import MODELS

            for key, kind in MODELS[library.model].parameter_kinds.items():
                value = library.parameters[key]
                if kind == "reals":
                    model.attrs[key] = np.array(value, dtype=float)
                else:
                    model.attrs[key] = str(value) if kind == "text" else float(value)
            model.attrs["state_names"] = np.array(library.state_names, dtype=h5py.string_dtype())
            model.attrs["input_min"] = np.array(library.input_min, dtype=float)
            model.attrs["input_max"] = np.array(library.input_max, dtype=float)
            h5.create_dataset(
                "funnel_names", data=np.array(library.names, dtype=h5py.string_dtype())
            )
            group = h5.create_group("funnels")
            for funnel in library.funnels:
                write_funnel(group.create_group(funnel.name), funnel)
            comp = h5.create_dataset("composable", data=library.composable.astype(np.uint8))
            comp.attrs["placement"] = library.placement
            comp.attrs["inlet_set"] = library.inlet_set
            if version >= YAW_FORMAT_VERSION:
                comp.attrs["successor_turn"] = SUCCESSOR_TURNS[0]
            for key, value in library.extras.items():
                h5.create_dataset(f"extras/{key}", data=np.asarray(value))

    atomic_writer(path, write)


def write_funnel(group, funnel: Funnel) -> None:
    for key in FUNNEL_DATASETS:
        group.create_dataset(key, data=np.asarray(getattr(funnel, key)))
    group.attrs["verified"] = bool(funnel.verified)
    group.attrs["min_gram_eig"] = float(funnel.min_gram_eig)
    group.attrs["max_residual"] = float(funnel.max_residual)
    group.attrs["angular"] = np.array(funnel.angular, dtype=np.uint8)
    for key, value in funnel.diagnostics.items():
        if key in DIAGNOSTIC_DATASETS:
            group.create_dataset(key, data=np.asarray(value, dtype=float))
        elif isinstance(value, (str, int, float, bool, np.floating, np.integer)):
            group.attrs[key] = value
        elif _is_text_list(value):
            import h5py

            group.create_dataset(key, data=np.array(value, dtype=h5py.string_dtype()))


def _checked_size(obj, name: str, where, budget: list) -> None:
    shape = obj.shape if obj.shape is not None else ()
    elements = int(np.prod(shape, dtype=np.int64)) if shape else 1
    if elements > MAX_DATASET_ELEMENTS:
        raise LibraryFormatError(
            where, f"{name}: {elements:,} values; the limit is {MAX_DATASET_ELEMENTS:,} per dataset"
        )
    budget[0] -= elements
    if budget[0] < 0:
        raise LibraryFormatError(
            where, f"more than {MAX_LIBRARY_ELEMENTS:,} values in all; refused at {name}"
        )


def _raw_attrs(obj, name: str, where, budget: list) -> dict:
    out = {}
    for key in obj.attrs:
        _checked_size(obj.attrs.get_id(key), f"{name} attribute '{key}'", where, budget)
        out[key] = obj.attrs[key]
    return out


def _raw(obj, name: str, where, budget: list, depth: int):
    """``obj`` as plain nodes, bounded in size and depth; links other than hard
    links (soft, external) are refused, so a library never reads another file."""
    import h5py

    from funnelkit.library.schema import RawDataset, RawGroup

    attrs = _raw_attrs(obj, name, where, budget)
    if isinstance(obj, h5py.Dataset):
        _checked_size(obj, name, where, budget)
        return RawDataset(np.asarray(obj[()]), attrs)
    members = {}
    if depth > 0:
        if len(obj) > MAX_FUNNELS + 16:
            raise LibraryFormatError(where, f"{name or '/'}: {len(obj):,} members; refused")
        for key in obj:
            link = obj.get(key, getlink=True)
            if not isinstance(link, h5py.HardLink):
                kind = "an external link" if isinstance(link, h5py.ExternalLink) else "a link"
                raise LibraryFormatError(
                    where, f"{name}/{key}: {kind}, not part of the library schema"
                )
            members[key] = _raw(obj[key], f"{name}/{key}", where, budget, depth - 1)
    return RawGroup(attrs, members)


def read_funnel(group, name: str, where="<checkpoint>") -> Funnel:
    """One funnel group (a build checkpoint's), validated like a library's funnels."""
    from funnelkit.library.schema import RawDataset, funnel_from_raw

    raw = _raw(group, f"/funnels/{name}", where, [MAX_LIBRARY_ELEMENTS], depth=1)
    x0, u0 = raw.members.get("x0"), raw.members.get("u0")
    n = x0.value.shape[-1] if isinstance(x0, RawDataset) and x0.value.ndim == 2 else 0
    m = u0.value.shape[-1] if isinstance(u0, RawDataset) and u0.value.ndim == 2 else 0
    return funnel_from_raw(raw, name, where, n, m)


def read_library(path) -> FunnelLibrary:
    """Read and validate a library (:mod:`funnelkit.library.schema`); every problem is a
    one-line LibraryFormatError naming the field."""
    import h5py

    from funnelkit.library.check import check_library
    from funnelkit.library.schema import library_from_raw

    path = Path(path)
    if not path.exists():
        raise LibraryFormatError(path, "no such file")
    if path.is_dir():
        raise LibraryFormatError(path, "is a folder, not a library file")
    try:
        h5 = h5py.File(path, "r")
    except OSError:
        raise LibraryFormatError(path, "not an HDF5 file (or truncated)") from None
    try:
        with h5:
            # /funnels/<name>/<dataset> is the deepest node of the schema.
            root = _raw(h5, "", path, [MAX_LIBRARY_ELEMENTS], depth=3)
    except LibraryFormatError:
        raise
    except (KeyError, OSError, ValueError, TypeError, RuntimeError) as exc:
        raise LibraryFormatError(path, f"unreadable library ({exc})".replace("\n", " ")) from None
    library = library_from_raw(root, path)
    check_library(library, path)
    return library


def _is_text_list(value) -> bool:
    """A list, tuple or 1-d array of text (``read_library`` returns arrays)."""
    if isinstance(value, np.ndarray) and value.ndim != 1:
        return False
    return isinstance(value, (list, tuple, np.ndarray)) and all(isinstance(v, str) for v in value)
