"""The library file's raw nodes and the typed field readers that name what they
refuse: shared by :mod:`funnelkit.library.schema` (the typed reading of a file) and
:mod:`funnelkit.library.check` (the cross-field checks), so neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from funnelkit.core.arrays import ArrayValidationError, checked_array
from funnelkit.core.errors import LibraryFormatError, shown


@dataclass
class RawDataset:
    """An HDF5 dataset, read: its value and attributes."""

    value: np.ndarray
    attrs: dict = field(default_factory=dict)


@dataclass
class RawGroup:
    """An HDF5 group, read: its attributes and members (groups or datasets)."""

    attrs: dict = field(default_factory=dict)
    members: dict = field(default_factory=dict)


# -- typed values ------------------------------------------------------------------


def kind_of(value) -> str:
    """How a stored value looks, for "expected ..., found ..." (never a whole array)."""
    if isinstance(value, np.ndarray) and value.ndim > 0:
        return f"an array of shape {value.shape} ({value.dtype})"
    if isinstance(value, RawGroup):
        return "a group"
    if isinstance(value, (bool, np.bool_)):
        return f"the boolean {bool(value)}"
    if isinstance(value, (bytes, np.bytes_)):
        return f"bytes {shown(bytes(value))}"
    if isinstance(value, np.generic):
        value = value.item()
    return f"{type(value).__name__} {shown(value)}"


def attr_label(owner: str, key: str) -> str:
    """How messages name an attribute: ``'/model' attribute 'wind_set'``."""
    return f"'{owner}' attribute '{key}'"


class Fields:
    """Typed getters whose errors name the file and the field."""

    def __init__(self, where):
        self.where = where

    def fail(self, name: str, problem: str) -> LibraryFormatError:
        return LibraryFormatError(self.where, f"{name}: {problem}")

    def attr(self, node, key: str, owner: str):
        label = attr_label(owner, key)
        if key not in node.attrs:
            raise LibraryFormatError(self.where, f"missing {label} (the schema requires it)")
        return node.attrs[key], label

    def text(self, value, name: str, choices=None) -> str:
        if isinstance(value, (bytes, np.bytes_)):
            try:
                value = bytes(value).decode("utf-8")
            except UnicodeDecodeError:
                raise self.fail(name, "expected UTF-8 text") from None
        if not isinstance(value, str):
            raise self.fail(name, f"expected text, found {kind_of(value)}")
        if choices is not None and value not in choices:
            raise self.fail(name, f"expected one of {', '.join(choices)}, found {shown(value)}")
        return str(value)

    def boolean(self, value, name: str) -> bool:
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype == bool:
            value = value[()]
        if not isinstance(value, (bool, np.bool_)):
            raise self.fail(name, f"expected a boolean (HDF5 bool), found {kind_of(value)}")
        return bool(value)

    def integer(self, value, name: str, minimum=None) -> int:
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise self.fail(name, f"expected an integer, found {kind_of(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(name, f"expected an integer >= {minimum}, found {int(value)}")
        return int(value)

    def real(self, value, name: str, *, finite: bool = True, minimum=None) -> float:
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)
        ):
            raise self.fail(name, f"expected a number, found {kind_of(value)}")
        value = float(value)
        if finite and not np.isfinite(value):
            raise self.fail(name, f"expected a finite number, found {value}")
        if minimum is not None and not value >= minimum:
            raise self.fail(name, f"expected a number >= {minimum:g}, found {value:g}")
        return value

    def reals(self, value, name: str, shape: tuple, *, finite: bool = True, **checks) -> np.ndarray:
        """A real array (float or integer dtype, not bool or text) of ``shape``."""
        if isinstance(value, RawDataset):
            value = value.value
        if not isinstance(value, np.ndarray):
            value = np.asarray(value) if isinstance(value, (int, float, np.number)) else value
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiu":
            raise self.fail(name, f"expected real numbers, found {kind_of(value)}")
        try:
            return checked_array(name, value, shape, finite=finite, **checks)
        except ArrayValidationError as exc:
            raise LibraryFormatError(self.where, str(exc)) from None

    def strings(self, value, name: str) -> list[str]:
        if isinstance(value, RawDataset):
            value = value.value
        if not isinstance(value, np.ndarray) or value.ndim != 1 or value.dtype.kind not in "OSU":
            raise self.fail(name, f"expected a list of text, found {kind_of(value)}")
        return [self.text(v, f"{name}[{k}]") for k, v in enumerate(value)]

    def dataset(self, group: RawGroup, key: str, owner: str) -> RawDataset:
        node = group.members.get(key)
        if not isinstance(node, RawDataset):
            found = "missing" if node is None else "a group, not a dataset"
            raise self.fail(f"{owner}/{key}", f"{found} (the schema requires a dataset)")
        return node

    def only(self, names, allowed, owner: str, what: str) -> None:
        unknown = sorted(set(names) - set(allowed))
        if unknown:
            raise self.fail(f"'{owner}' {what} '{unknown[0]}'", "not part of the library schema")
