"""The library file's schema, checked once at the door (README, "The library file").

:mod:`funnelkit.libio` turns an HDF5 file into plain nodes (:class:`RawGroup`
and :class:`RawDataset`, numpy values, sizes bounded) and
:func:`library_from_raw` turns those into a :class:`FunnelLibrary` or refuses
with a one-line LibraryFormatError that names the field, e.g.
``'/funnels/left20' attribute 'verified': expected a boolean (HDF5 bool), found str 'False'``.

Types are strict: a boolean must be stored as a boolean, a number as a number,
text as text; nothing is coerced (the string ``"False"`` is not false, and
``7.5`` in ``/composable`` is not true).  Every attribute the schema names is
required, and nothing outside the schema is accepted, except scalar
diagnostics on a funnel and numeric ``/extras``.

:func:`funnelkit.libcheck.check_library` then checks what does not depend on
how the file typed its values; :func:`funnelkit.libio.write_library` runs it
too, so nothing is written that the reader would refuse.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from funnelkit.arrays import ArrayValidationError, checked_array
from funnelkit.errors import LibraryFormatError, shown
from funnelkit.library import Funnel, FunnelLibrary
from funnelkit.limits import MAX_FUNNEL_SAMPLES, MAX_FUNNELS

FORMAT = "funnelkit.library"
#: Version 3 adds ``/composable`` attribute ``inlet_set`` (what the relation means
#: and where a first funnel is placed); version 2 files are read as ``slice``.
FORMAT_VERSION = 3
READABLE_VERSIONS = (2, 3)
FUNNEL_DATASETS = ("t", "x0", "u0", "K", "S", "Sdot", "rho")
#: Per-step float diagnostics the build writes (one entry per step, N - 1).
DIAGNOSTIC_DATASETS = ("solve_time_s", "gram_min_eig", "residual", "remainder", "rho_lower_bound")
ROOT_ATTRS = ("format", "format_version", "model", "config_yaml", "config_sha256",
              "funnelkit_version")
ROOT_MEMBERS = ("model", "funnel_names", "funnels", "composable", "extras")
#: ``/model`` attributes every model has; the rest are its ``parameter_kinds``.
MODEL_COMMON = ("state_names", "input_min", "input_max")
FUNNEL_ATTRS = ("verified", "min_gram_eig", "max_residual", "angular")
#: Funnel attributes the build writes besides FUNNEL_ATTRS, with their kind.
DIAGNOSTIC_ATTRS = {
    "seconds": "duration", "seconds_controller": "duration", "seconds_funnel": "duration",
    "seconds_trajectory": "duration", "trajectory_cost": "real",
    "trajectory_max_defect": "real", "inlet_rho0": "real", "inlet_gram_eig": "real",
    "max_step_change": "real", "taylor_order": "count", "sdp_attempts": "count",
    "remainder_bound": "boolean", "certificate": "text", "shape": "text",
    "uncertainty_method": "text", "mirror_of": "text",
}
NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
SHA256 = re.compile(r"^[0-9a-f]{64}$")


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


def _kind(value) -> str:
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


class _Fields:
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
            raise self.fail(name, f"expected text, found {_kind(value)}")
        if choices is not None and value not in choices:
            raise self.fail(name, f"expected one of {', '.join(choices)}, found {shown(value)}")
        return str(value)

    def boolean(self, value, name: str) -> bool:
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype == bool:
            value = value[()]
        if not isinstance(value, (bool, np.bool_)):
            raise self.fail(name, f"expected a boolean (HDF5 bool), found {_kind(value)}")
        return bool(value)

    def integer(self, value, name: str, minimum=None) -> int:
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise self.fail(name, f"expected an integer, found {_kind(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(name, f"expected an integer >= {minimum}, found {int(value)}")
        return int(value)

    def real(self, value, name: str, *, finite: bool = True, minimum=None) -> float:
        if isinstance(value, np.ndarray) and value.shape == ():
            value = value[()]
        if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)
        ):
            raise self.fail(name, f"expected a number, found {_kind(value)}")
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
            raise self.fail(name, f"expected real numbers, found {_kind(value)}")
        try:
            return checked_array(name, value, shape, finite=finite, **checks)
        except ArrayValidationError as exc:
            raise LibraryFormatError(self.where, str(exc)) from None

    def strings(self, value, name: str) -> list[str]:
        if isinstance(value, RawDataset):
            value = value.value
        if not isinstance(value, np.ndarray) or value.ndim != 1 or value.dtype.kind not in "OSU":
            raise self.fail(name, f"expected a list of text, found {_kind(value)}")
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


# -- the file ---------------------------------------------------------------------


def _header(f: _Fields, root: RawGroup) -> int:
    fmt = root.attrs.get("format")
    if not isinstance(fmt, (str, bytes, np.bytes_)) or f.text(fmt, "format") != FORMAT:
        raise LibraryFormatError(
            f.where, f"not a funnelkit library (format attribute is not '{FORMAT}')"
        )
    value, name = f.attr(root, "format_version", "/")
    version = f.integer(value, name)
    if version not in READABLE_VERSIONS:
        hint = "; rebuild it with `funnelkit build CONFIG.yaml`" if 0 < version < 2 else ""
        expected = " or ".join(map(str, READABLE_VERSIONS))
        raise LibraryFormatError(
            f.where, f"format_version {version} is not supported (expected {expected}){hint}",
        )
    for key in ("model", "funnel_names", "funnels", "composable"):
        if key not in root.members:
            raise LibraryFormatError(f.where, f"missing '/{key}'")
    f.only(root.attrs, ROOT_ATTRS, "/", "attribute")
    f.only(root.members, ROOT_MEMBERS, "/", "member")
    return version


def _model_fields(f: _Fields, root: RawGroup) -> dict:
    from funnelkit.models import MODELS

    model_name = f.text(*f.attr(root, "model", "/"), choices=tuple(MODELS))
    cls = MODELS[model_name]
    group = root.members["model"]
    if not isinstance(group, RawGroup):
        raise f.fail("/model", "expected a group")
    f.only(group.attrs, MODEL_COMMON + tuple(cls.parameter_kinds), "/model", "attribute")
    out = {"model": model_name}
    parameters = {}
    for key, kind in cls.parameter_kinds.items():
        value, name = f.attr(group, key, "/model")
        if kind == "reals":  # a vector, read as a tuple of floats
            parameters[key] = tuple(float(v) for v in f.reals(value, name, (None,)))
        else:
            parameters[key] = f.text(value, name) if kind == "text" else f.real(value, name)
    out["parameters"] = parameters
    out["state_names"] = tuple(f.strings(*f.attr(group, "state_names", "/model")))
    limits = []
    for key in ("input_min", "input_max"):
        value, name = f.attr(group, key, "/model")
        limits.append(f.reals(np.atleast_1d(value) if isinstance(value, np.ndarray) else value,
                              name, (None,)))
    out["input_min"], out["input_max"] = limits
    # The model fixes the dimensions every dataset is read with: check them first.
    if out["state_names"] != tuple(cls.state_names):
        raise f.fail(attr_label("/model", "state_names"), f"expected {list(cls.state_names)} "
                     f"(the {model_name} model's), found {shown(list(out['state_names']))}")
    for key in ("input_min", "input_max"):
        if len(out[key]) != len(cls.input_names):
            raise f.fail(attr_label("/model", key), f"expected {len(cls.input_names)} entries "
                         f"(the {model_name} model's inputs), found {len(out[key])}")
    return out


def _names(f: _Fields, root: RawGroup) -> list[str]:
    names = f.strings(root.members["funnel_names"], "/funnel_names")
    if not names:
        raise f.fail("/funnel_names", "expected at least one funnel, found none")
    if len(names) > MAX_FUNNELS:
        raise f.fail("/funnel_names", f"expected at most {MAX_FUNNELS} funnels, found {len(names)}")
    for name in names:
        if not NAME.match(name):
            raise f.fail("/funnel_names", f"expected simple names (letters, digits, - and _), "
                                          f"found {shown(name)}")
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise f.fail("/funnel_names", f"the name {duplicate!r} appears twice")
    group = root.members["funnels"]
    if not isinstance(group, RawGroup):
        raise f.fail("/funnels", "expected a group")
    for name in names:
        if not isinstance(group.members.get(name), RawGroup):
            raise LibraryFormatError(f.where, f"missing group '/funnels/{name}'")
    extra = sorted(set(group.members) - set(names))
    if extra:
        raise f.fail(f"/funnels/{extra[0]}", "not listed in /funnel_names")
    return names


def _diagnostic_attr(f: _Fields, value, name: str, key: str):
    from funnelkit.config import CERTIFICATES, SHAPES, UNCERTAINTY_METHODS

    kind = DIAGNOSTIC_ATTRS[key]
    if kind == "duration":
        return f.real(value, name, minimum=0.0)
    if kind == "real":
        return f.real(value, name, finite=False)
    if kind == "count":
        return f.integer(value, name, minimum=0)
    if kind == "boolean":
        return f.boolean(value, name)
    choices = {"certificate": CERTIFICATES, "shape": SHAPES,
               "uncertainty_method": UNCERTAINTY_METHODS}.get(key)
    return f.text(value, name, choices=choices)


def funnel_from_raw(group: RawGroup, name: str, where, n: int, m: int) -> Funnel:
    """One validated funnel of ``n`` states and ``m`` inputs (a checkpoint's, say)."""
    return _funnel(_Fields(where), group, name, n, m)


def _funnel(f: _Fields, group: RawGroup, name: str, n: int, m: int) -> Funnel:
    owner = f"/funnels/{name}"
    t_node = f.dataset(group, "t", owner)
    N = t_node.value.shape[0] if t_node.value.ndim == 1 else -1
    if not 2 <= N <= MAX_FUNNEL_SAMPLES:
        raise f.fail(f"{owner}/t", f"expected 2 to {MAX_FUNNEL_SAMPLES:,} samples, found shape "
                                   f"{t_node.value.shape}")
    shapes = {"t": (N,), "x0": (N, n), "u0": (N, m), "K": (N, m, n), "S": (N, n, n),
              "Sdot": (N, n, n), "rho": (N,)}
    checks = {"t": {"increasing": True}, "S": {"positive_definite": True},
              "Sdot": {"symmetric": True}, "rho": {"positive": True}}
    data = {key: f.reals(f.dataset(group, key, owner), f"{owner}/{key}", shapes[key],
                         **checks.get(key, {}))
            for key in FUNNEL_DATASETS}
    verified = f.boolean(*f.attr(group, "verified", owner))
    min_gram_eig = f.real(*f.attr(group, "min_gram_eig", owner), finite=False)
    max_residual = f.real(*f.attr(group, "max_residual", owner), finite=False)
    angular_value, angular_name = f.attr(group, "angular", owner)
    if not isinstance(angular_value, np.ndarray) or angular_value.dtype.kind not in "biu" \
            or angular_value.shape != (n,) or not np.all(np.isin(angular_value, (0, 1))):
        raise f.fail(angular_name, f"expected {n} flags 0 or 1, found {_kind(angular_value)}")
    diagnostics = {}
    for key, value in group.attrs.items():
        if key in FUNNEL_ATTRS:
            continue
        label = attr_label(owner, key)
        if key in DIAGNOSTIC_ATTRS:
            diagnostics[key] = _diagnostic_attr(f, value, label, key)
        elif isinstance(value, np.ndarray) and value.ndim > 0:
            raise f.fail(label, f"expected a scalar diagnostic, found {_kind(value)}")
        else:
            diagnostics[key] = value.item() if hasattr(value, "item") else value
    for key, node in group.members.items():
        if key in FUNNEL_DATASETS:
            continue
        label = f"{owner}/{key}"
        if not isinstance(node, RawDataset) or node.value.ndim != 1 or len(node.value) > N:
            raise f.fail(label, f"expected a per-step diagnostic of at most {N} entries, found "
                                f"{_kind(node.value if isinstance(node, RawDataset) else node)}")
        if key in DIAGNOSTIC_DATASETS or node.value.dtype.kind in "fiu":
            diagnostics[key] = f.reals(node, label, (None,), finite=False)
        else:
            diagnostics[key] = np.array(f.strings(node, label), dtype=object)
    try:
        return Funnel(name=name, verified=verified, min_gram_eig=min_gram_eig,
                      max_residual=max_residual, angular=tuple(bool(a) for a in angular_value),
                      diagnostics=diagnostics, **data)
    except ArrayValidationError as exc:
        raise LibraryFormatError(f.where, f"{owner}: {exc}") from None


def _composable(f: _Fields, root: RawGroup, F: int, version: int) -> tuple[np.ndarray, str, str]:
    from funnelkit.choices import INLET_SETS, PLACEMENTS

    node = f.dataset(root, "composable", "")
    value = node.value
    if value.dtype.kind not in "biu":
        raise f.fail("/composable", f"expected 0/1 integers (uint8), found dtype {value.dtype}")
    if value.shape != (F, F):
        raise f.fail("/composable", f"expected shape ({F}, {F}), found {value.shape}")
    if not np.all(np.isin(value, (0, 1))):
        bad = value[~np.isin(value, (0, 1))].flat[0]
        raise f.fail("/composable", f"expected entries 0 or 1, found {bad}")
    names = ("placement",) if version < 3 else ("placement", "inlet_set")
    f.only(node.attrs, names, "/composable", "attribute")
    placement = f.text(*f.attr(node, "placement", "/composable"), choices=PLACEMENTS)
    inlet_set = "slice"
    if version >= 3:
        inlet_set = f.text(*f.attr(node, "inlet_set", "/composable"), choices=INLET_SETS)
    return value.astype(bool), placement, inlet_set


def _extras(f: _Fields, root: RawGroup, F: int) -> dict:
    group = root.members.get("extras")
    if group is None:
        return {}
    if not isinstance(group, RawGroup):
        raise f.fail("/extras", "expected a group")
    out = {}
    for key, node in group.members.items():
        name = f"/extras/{key}"
        if not isinstance(node, RawDataset):
            raise f.fail(name, "expected a dataset")
        if key == "composable_without_shift":
            if node.value.dtype.kind not in "biu" or node.value.shape != (F, F) \
                    or not np.all(np.isin(node.value, (0, 1))):
                raise f.fail(name, f"expected ({F}, {F}) entries 0 or 1, found "
                                   f"{_kind(node.value)}")
            out[key] = node.value
        elif key == "composable_margin":
            out[key] = f.reals(node, name, (F, F), finite=False)
        else:
            out[key] = f.reals(node, name, (None,) * node.value.ndim, finite=False)
    return out


def library_from_raw(root: RawGroup, where) -> FunnelLibrary:
    """The validated library of a file read into raw nodes (see the module docstring)."""
    f = _Fields(where)
    version = _header(f, root)
    model = _model_fields(f, root)
    names = _names(f, root)
    n, m = len(model["state_names"]), len(model["input_min"])
    funnels = [_funnel(f, root.members["funnels"].members[name], name, n, m) for name in names]
    composable, placement, inlet_set = _composable(f, root, len(names), version)
    texts = {key: f.text(*f.attr(root, key, "/"))
             for key in ("config_yaml", "config_sha256", "funnelkit_version")}
    try:
        library = FunnelLibrary(
            funnels=tuple(funnels), composable=composable, placement=placement,
            inlet_set=inlet_set,
            extras=_extras(f, root, len(names)), **model, **texts,
        )
    except ArrayValidationError as exc:
        raise LibraryFormatError(where, f"/model: {exc}") from None
    from funnelkit.libcheck import check_library

    check_library(library, where)
    return library
