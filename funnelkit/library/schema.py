"""The library file's schema, checked once at the door (README, "The library file").

:mod:`funnelkit.library.io` turns an HDF5 file into plain nodes (:class:`RawGroup`
and :class:`RawDataset`, numpy values, sizes bounded) and
:func:`library_from_raw` turns those into a :class:`FunnelLibrary` or refuses
with a one-line LibraryFormatError that names the field, e.g.
``'/funnels/left20' attribute 'verified': expected a boolean (HDF5 bool), found str 'False'``.

Types are strict: a boolean must be stored as a boolean, a number as a number,
text as text; nothing is coerced (the string ``"False"`` is not false, and
``7.5`` in ``/composable`` is not true).  Every attribute the schema names is
required, and nothing outside the schema is accepted, except scalar
diagnostics on a funnel and numeric ``/extras``.

:func:`funnelkit.library.io.read_library` then runs
:func:`funnelkit.library.check.check_library`, the checks that do not depend on how
the file typed its values (this module does not: it only reads);
:func:`funnelkit.library.io.write_library` runs them too, so nothing is written that
the reader would refuse.
"""

from __future__ import annotations

import re

import numpy as np

from funnelkit.core.arrays import ArrayValidationError
from funnelkit.core.errors import LibraryFormatError, shown
from funnelkit.core.limits import MAX_FUNNEL_SAMPLES, MAX_FUNNELS
from funnelkit.library.fields import Fields as _Fields
from funnelkit.library.fields import RawDataset, RawGroup, attr_label, kind_of
from funnelkit.library.types import Funnel, FunnelLibrary

FORMAT = "funnelkit.library"
#: Version 3 adds ``/composable`` attribute ``inlet_set`` (what the relation means
#: and where a first funnel is placed); version 2 files are read as ``slice``.
FORMAT_VERSION = 3
#: Version 4 is written for a library whose placement turns the state
#: (:data:`funnelkit.core.choices.YAW_PLACEMENTS`): ``/composable`` gains attribute
#: ``successor_turn = "nominal-end"`` (a successor is turned by its predecessor's
#: nominal end yaw, its inlet the projection over translations).  Every other
#: library is still written, and read, as version 3.
YAW_FORMAT_VERSION = 4
READABLE_VERSIONS = (2, 3, 4)
#: The values of ``/composable`` attribute ``successor_turn`` (version 4).
SUCCESSOR_TURNS = ("nominal-end",)


def format_version_of(library) -> int:
    """The format version a library is written in (see :data:`YAW_FORMAT_VERSION`)."""
    from funnelkit.core.choices import YAW_PLACEMENTS

    return YAW_FORMAT_VERSION if library.placement in YAW_PLACEMENTS else FORMAT_VERSION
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
    from funnelkit.config.build import CERTIFICATES, SHAPES, UNCERTAINTY_METHODS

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
        raise f.fail(angular_name, f"expected {n} flags 0 or 1, found {kind_of(angular_value)}")
    diagnostics = {}
    for key, value in group.attrs.items():
        if key in FUNNEL_ATTRS:
            continue
        label = attr_label(owner, key)
        if key in DIAGNOSTIC_ATTRS:
            diagnostics[key] = _diagnostic_attr(f, value, label, key)
        elif isinstance(value, np.ndarray) and value.ndim > 0:
            raise f.fail(label, f"expected a scalar diagnostic, found {kind_of(value)}")
        else:
            diagnostics[key] = value.item() if hasattr(value, "item") else value
    for key, node in group.members.items():
        if key in FUNNEL_DATASETS:
            continue
        label = f"{owner}/{key}"
        if not isinstance(node, RawDataset) or node.value.ndim != 1 or len(node.value) > N:
            raise f.fail(label, f"expected a per-step diagnostic of at most {N} entries, found "
                                f"{kind_of(node.value if isinstance(node, RawDataset) else node)}")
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
    from funnelkit.core.choices import INLET_SETS, PLACEMENTS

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
    names += ("successor_turn",) if version >= YAW_FORMAT_VERSION else ()
    f.only(node.attrs, names, "/composable", "attribute")
    placement = f.text(*f.attr(node, "placement", "/composable"), choices=PLACEMENTS)
    inlet_set = "slice"
    if version >= 3:
        inlet_set = f.text(*f.attr(node, "inlet_set", "/composable"), choices=INLET_SETS)
    _check_yaw_version(f, node, version, placement)
    return value.astype(bool), placement, inlet_set


def _check_yaw_version(f: _Fields, node, version: int, placement: str) -> None:
    """Version 4 and a turning placement come together (:data:`YAW_FORMAT_VERSION`)."""
    from funnelkit.core.choices import YAW_PLACEMENTS

    turning = placement in YAW_PLACEMENTS
    if turning != (version >= YAW_FORMAT_VERSION):
        need = YAW_FORMAT_VERSION if turning else f"{FORMAT_VERSION} or below"
        raise f.fail(attr_label("/composable", "placement"),
                     f"placement {placement!r} needs format_version {need}, found {version}")
    if turning:
        f.text(*f.attr(node, "successor_turn", "/composable"), choices=SUCCESSOR_TURNS)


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
                                   f"{kind_of(node.value)}")
            out[key] = node.value
        elif key == "composable_margin":
            out[key] = f.reals(node, name, (F, F), finite=False)
        else:
            out[key] = f.reals(node, name, (None,) * node.value.ndim, finite=False)
    return out


def library_from_raw(root: RawGroup, where) -> FunnelLibrary:
    """The typed library of a file read into raw nodes (see the module docstring);
    the cross-field checks are :func:`funnelkit.library.check.check_library`'s."""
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
    return library
