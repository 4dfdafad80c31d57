"""The libraries, configs and scenarios that ship with funnelkit, found by name.

The repository keeps them at its top level: ``libraries/NAME.h5``,
``configs/NAME.yaml`` and ``configs/scenarios/NAME.json``.  A wheel carries
them inside the package, as ``funnelkit/_shipped/libraries/...`` and so on:
``setup.py``'s build step copies them there, so the repository holds one copy
and the wheel's is made from it.  In a checkout (``pip install -e .``, or
``PYTHONPATH``) they are read where they are.  The names are the files' stems,
discovered from the files, never listed here.

Where a command or :func:`funnelkit.load` takes a library (or a config), a
path to a file that exists wins; otherwise a bare word (no folder, no suffix)
is a shipped name, and an unknown one is refused in one line that lists the
shipped names.  A path that does not exist is left to its reader's error.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from funnelkit.core.errors import ConfigError, LibraryFormatError, shown

#: The folder inside the installed package that the build copies the shipped files into.
PACKAGED = "_shipped"
#: What ships, per kind: the folder (relative to the repository's top level or
#: to ``funnelkit/_shipped``) and the pattern of its files.  ``setup.py``
#: copies exactly these.
SHIPPED_FILES = {
    "library": ("libraries", "*.h5"),
    "config": ("configs", "*.yaml"),
    "scenario": ("configs/scenarios", "*.json"),
}
#: The library a command uses when it is given none.
DEFAULT_LIBRARY = "plane2d"


def shipped_root() -> Path | None:
    """The folder holding ``libraries/`` and ``configs/``: the package's own copy in
    an installed wheel, else the checkout the package is imported from, else None
    (an install without its shipped files)."""
    packaged = importlib.resources.files("funnelkit").joinpath(PACKAGED)
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parent.parent.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / "libraries").is_dir():
        return checkout
    return None


def shipped_files(kind: str) -> dict[str, Path]:
    """The shipped files of ``kind`` ("library", "config" or "scenario") by name, sorted."""
    folder, pattern = SHIPPED_FILES[kind]
    root = shipped_root()
    if root is None or not (root / folder).is_dir():
        return {}
    return {p.stem: p for p in sorted((root / folder).glob(pattern)) if p.is_file()}


def shipped_names(kind: str) -> tuple[str, ...]:
    return tuple(shipped_files(kind))


def scenarios_dir() -> Path:
    """The folder of the shipped scenarios (``funnelkit figures``' default)."""
    root = shipped_root()
    return (root if root is not None else Path(".")) / SHIPPED_FILES["scenario"][0]


def _looks_like_name(spec: str) -> bool:
    """A bare word (no folder, no suffix): what a user types for a shipped name."""
    path = Path(spec)
    return bool(spec) and path.name == spec and not path.suffix


def _names_text(kind: str) -> str:
    names = shipped_names(kind)
    return ", ".join(names) if names else "none (this install has no shipped files)"


def resolve(spec, kind: str) -> Path:
    """The file ``spec`` names: a path that exists, else the shipped file of that
    name.  A bare word that is neither is a one-line error (LibraryFormatError for
    a library, ConfigError for a config) that lists the shipped names; any other
    path is returned as it is, for its reader to report."""
    text = str(spec)
    path = Path(spec)
    if path.exists() or not _looks_like_name(text):
        return path
    shipped = shipped_files(kind).get(text)
    if shipped is not None:
        return shipped
    problem = f"no such file, and no shipped {kind} of that name (shipped: {_names_text(kind)})"
    if kind == "library":
        raise LibraryFormatError(text, problem)
    raise ConfigError(text, problem)


def resolve_library(spec) -> Path:
    """The library file ``spec`` names (a path, or a shipped name such as ``plane2d``)."""
    return resolve(spec, "library")


def resolve_config(spec) -> Path:
    """The config file ``spec`` names (a path, or a shipped name such as ``plane2d``)."""
    return resolve(spec, "config")


def shipped_config_text(name: str) -> str:
    """The text of the shipped config ``name``; an unknown name is a ConfigError
    listing the shipped ones."""
    path = shipped_files("config").get(str(name))
    if path is None:
        raise ConfigError("NAME", f"expected a shipped config's name ({_names_text('config')}), "
                          f"found {shown(str(name))}")
    return path.read_text(encoding="utf-8")
