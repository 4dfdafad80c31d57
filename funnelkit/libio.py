"""Reading and writing the HDF5 funnel library (format ``funnelkit.library`` v2).

Version 2 (funnels certified within the plant's input limits, stored as the
``/model`` attributes ``input_min`` and ``input_max``) replaced version 1,
whose files are refused: they must be rebuilt.

The only module that touches HDF5.  Writes are atomic: a temporary file in the
same folder, then a rename, so an interrupted write never leaves a truncated
library at the output path.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from funnelkit.arrays import ArrayValidationError
from funnelkit.errors import LibraryFormatError, OutputError
from funnelkit.library import Funnel, FunnelLibrary

FORMAT = "funnelkit.library"
FORMAT_VERSION = 2
FUNNEL_DATASETS = ("t", "x0", "u0", "K", "S", "Sdot", "rho")
DIAGNOSTIC_DATASETS = (
    "solve_time_s",
    "gram_min_eig",
    "residual",
    "remainder",
    "rho_lower_bound",
)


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


def write_library(library: FunnelLibrary, path) -> None:
    import h5py

    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FORMAT
            h5.attrs["format_version"] = FORMAT_VERSION
            h5.attrs["model"] = library.model
            h5.attrs["config_yaml"] = library.config_yaml
            h5.attrs["config_sha256"] = library.config_sha256
            h5.attrs["funnelkit_version"] = library.funnelkit_version
            model = h5.create_group("model")
            for key in ("v_nominal", "v_min", "v_max", "wind_min", "wind_max"):
                model.attrs[key] = float(getattr(library, key))
            model.attrs["state_names"] = np.array(library.state_names, dtype=h5py.string_dtype())
            model.attrs["wind_set"] = library.wind_set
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
        elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
            import h5py

            group.create_dataset(key, data=np.array(value, dtype=h5py.string_dtype()))


def read_funnel(group, name: str) -> Funnel:
    missing = [key for key in FUNNEL_DATASETS if key not in group]
    if missing:
        raise KeyError(f"funnel '{name}' has no dataset '{missing[0]}'")
    data = {key: np.asarray(group[key][()]) for key in FUNNEL_DATASETS}
    diagnostics = {}
    for key in group:
        if key not in FUNNEL_DATASETS:
            value = group[key][()]
            diagnostics[key] = value
    for key, value in group.attrs.items():
        if key not in ("verified", "min_gram_eig", "max_residual", "angular"):
            diagnostics[key] = value.item() if hasattr(value, "item") else value
    angular = tuple(bool(a) for a in group.attrs.get("angular", (0, 0, 1, 0)))
    return Funnel(
        name=name,
        verified=bool(group.attrs.get("verified", False)),
        min_gram_eig=float(group.attrs.get("min_gram_eig", np.nan)),
        max_residual=float(group.attrs.get("max_residual", np.nan)),
        angular=angular,
        diagnostics=diagnostics,
        **data,
    )


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_library(path) -> FunnelLibrary:
    """Read and validate a library; every problem is a one-line LibraryFormatError."""
    import h5py

    path = Path(path)
    if not path.exists():
        raise LibraryFormatError(path, "no such file")
    try:
        h5 = h5py.File(path, "r")
    except OSError:
        raise LibraryFormatError(path, "not an HDF5 file (or truncated)") from None
    try:
        with h5:
            if _text(h5.attrs.get("format", "")) != FORMAT:
                raise LibraryFormatError(
                    path, f"not a funnelkit library (format attribute is not '{FORMAT}')"
                )
            version = int(h5.attrs.get("format_version", -1))
            if version != FORMAT_VERSION:
                hint = ""
                if 0 < version < FORMAT_VERSION:
                    hint = "; rebuild it with `funnelkit build CONFIG.yaml`"
                raise LibraryFormatError(
                    path,
                    f"format_version {version} is not supported "
                    f"(expected {FORMAT_VERSION}){hint}",
                )
            for key in ("model", "funnel_names", "funnels", "composable"):
                if key not in h5:
                    raise LibraryFormatError(path, f"missing '/{key}'")
            model = h5["model"]
            for key in ("input_min", "input_max"):
                if key not in model.attrs:
                    raise LibraryFormatError(path, f"missing '/model' attribute '{key}'")
            names = [_text(n) for n in h5["funnel_names"][()]]
            funnels = []
            for name in names:
                if name not in h5["funnels"]:
                    raise LibraryFormatError(path, f"missing group '/funnels/{name}'")
                funnels.append(read_funnel(h5["funnels"][name], name))
            extras = {}
            if "extras" in h5:
                extras = {k: h5["extras"][k][()] for k in h5["extras"]}
            return FunnelLibrary(
                model=_text(h5.attrs.get("model", "")),
                state_names=tuple(_text(s) for s in model.attrs["state_names"]),
                v_nominal=float(model.attrs["v_nominal"]),
                v_min=float(model.attrs["v_min"]),
                v_max=float(model.attrs["v_max"]),
                wind_min=float(model.attrs["wind_min"]),
                wind_max=float(model.attrs["wind_max"]),
                wind_set=_text(model.attrs.get("wind_set", "x-interval")),
                funnels=tuple(funnels),
                composable=np.asarray(h5["composable"][()]),
                placement=_text(h5["composable"].attrs.get("placement", "")),
                input_min=np.atleast_1d(np.asarray(model.attrs["input_min"], dtype=float)),
                input_max=np.atleast_1d(np.asarray(model.attrs["input_max"], dtype=float)),
                config_yaml=_text(h5.attrs.get("config_yaml", "")),
                config_sha256=_text(h5.attrs.get("config_sha256", "")),
                funnelkit_version=_text(h5.attrs.get("funnelkit_version", "")),
                extras=extras,
            )
    except LibraryFormatError:
        raise
    except ArrayValidationError as exc:
        raise LibraryFormatError(path, str(exc)) from None
    except (KeyError, OSError, ValueError, TypeError) as exc:
        raise LibraryFormatError(path, f"unreadable library ({exc})".replace("\n", " ")) from None
