"""What a funnel library must satisfy, however it was stored: the cross-field
checks of the schema (README, "The library file") on a :class:`FunnelLibrary`.

:func:`funnelkit.library.io.read_library` runs them after the typed reading of a
file (:func:`funnelkit.library.schema.library_from_raw`), and
:func:`funnelkit.library.io.write_library` before writing one, so nothing is
written that the reader would refuse.  Each failure is one
LibraryFormatError naming the field.
"""

from __future__ import annotations

import hashlib

import numpy as np

from funnelkit.core.errors import ConfigError, LibraryFormatError, shown
from funnelkit.core.limits import MAX_YAML_CHARS
from funnelkit.library.fields import attr_label
from funnelkit.library.types import Funnel, FunnelLibrary


def check_library(library: FunnelLibrary, where) -> None:
    """Cross-field consistency of a library; a LibraryFormatError naming the field."""
    from funnelkit.config.flight import settings_from_config_text
    from funnelkit.models import MODELS

    def fail(name, problem):
        return LibraryFormatError(where, f"{name}: {problem}")

    cls = MODELS.get(library.model)
    if cls is None:
        raise fail("model", f"expected one of {', '.join(MODELS)}, found {shown(library.model)}")
    if tuple(library.state_names) != tuple(cls.state_names):
        raise fail(attr_label("/model", "state_names"), f"expected {list(cls.state_names)} (the "
                   f"{library.model} model's), found {shown(list(library.state_names))}")
    if len(library.input_min) != len(cls.input_names):
        raise fail(attr_label("/model", "input_min"), f"expected {len(cls.input_names)} entries "
                   f"(the {library.model} model's inputs), found {len(library.input_min)}")
    try:
        model = cls.from_parameters(library.parameters, library.input_min, library.input_max)
    except KeyError as exc:
        raise fail("/model", f"missing parameter {exc}") from None
    except ValueError as exc:  # from_parameters says "<parameter>: <problem>"
        key, _, problem = str(exc).partition(": ")
        raise fail(attr_label("/model", key) if key in cls.parameter_kinds else "/model",
                   problem or str(exc)) from None
    if library.placement not in model.placements:
        raise fail(attr_label("/composable", "placement"), f"the {library.model} model allows "
                   f"{', '.join(model.placements)}, found {shown(library.placement)}")
    if library.placement == "shift-xy-heading" and model.uncertainty.disturbance != "disc":
        raise fail(attr_label("/composable", "placement"), "shift-xy-heading rotates funnels, so "
                   "it needs /model wind_set 'disc'")
    if library.inlet_set == "projection" and library.placement == "shift-xy-heading":
        raise fail(attr_label("/composable", "inlet_set"), "projection places funnels off the "
                   "state's pose, which only translation placements support (shift-xy)")
    if library.placement == "shift-xyz-yaw":
        _check_yaw_placement(library, model, fail)
    if not library.funnels:
        raise fail("/funnel_names", "expected at least one funnel, found none")
    names = [f.name for f in library.funnels]
    if len(set(names)) != len(names):
        raise fail("/funnel_names", "expected unique funnel names")
    for funnel in library.funnels:
        _check_funnel(funnel, cls, fail)
    if len(library.config_yaml) > MAX_YAML_CHARS:
        raise fail(attr_label("/", "config_yaml"), f"expected at most {MAX_YAML_CHARS:,} "
                   "characters")
    sha = hashlib.sha256(library.config_yaml.encode()).hexdigest()
    if library.config_sha256 != sha:
        raise fail(attr_label("/", "config_sha256"), "expected the SHA-256 of config_yaml, found "
                   f"{shown(library.config_sha256)} (the stored config was changed)")
    try:
        settings_from_config_text(library.config_yaml, "config_yaml")
    except ConfigError as exc:
        raise fail(attr_label("/", "config_yaml"), f"the forest:/flight: sections are invalid "
                   f"({exc})") from None


def _check_funnel(funnel: Funnel, cls, fail) -> None:
    owner = f"/funnels/{funnel.name}"
    n, m = len(cls.state_names), len(cls.input_names)
    if funnel.x0.shape[1] != n or funnel.u0.shape[1] != m:
        raise fail(f"{owner}/x0", f"expected {n} states and {m} inputs, found "
                   f"{funnel.x0.shape[1]} and {funnel.u0.shape[1]}")
    if tuple(funnel.angular) != tuple(cls.angular):
        raise fail(attr_label(owner, "angular"), f"expected {[int(a) for a in cls.angular]} "
                   f"(the model's angular states), found {[int(a) for a in funnel.angular]}")
    if funnel.t[0] != 0.0:
        raise fail(f"{owner}/t", f"expected a funnel's time to start at 0, found {funnel.t[0]:g}")
    if not funnel.verified:
        return
    # A verified funnel's certificate: every Gram matrix positive definite by a margin
    # that the coefficient-matching residual does not eat (eig_min(G) >= ||R||_2
    # >= |r| for the residual's Gram matrix R); figures that say otherwise, or none,
    # cannot belong to a certificate that passed its check.
    eig, res = funnel.min_gram_eig, funnel.max_residual
    name = f"'{owner}' attributes 'min_gram_eig', 'max_residual'"
    if not (np.isfinite(eig) and np.isfinite(res)):
        raise fail(name, f"verified is true but the certificate figures are {eig:g}, {res:g}")
    if not (eig > 0.0 and 0.0 <= res <= eig):
        raise fail(name, f"verified is true but they do not certify it (expected "
                   f"0 <= max_residual <= min_gram_eig, 0 < min_gram_eig; found {res:g} and "
                   f"{eig:g})")
    for key, figure, reduce in (("gram_min_eig", eig, np.min), ("residual", res, np.max)):
        steps = funnel.diagnostics.get(key)
        if steps is None or not len(steps):
            continue
        steps = np.asarray(steps, dtype=float)
        if not np.all(np.isfinite(steps)) or not np.isclose(reduce(steps), figure, rtol=1e-9,
                                                             atol=0.0):
            raise fail(f"{owner}/{key}", f"verified is true but the per-step figures do not "
                       f"match the funnel's ({reduce.__name__} {reduce(steps):g}, attribute "
                       f"{figure:g})")


def _check_yaw_placement(library, model, fail) -> None:
    """A turning placement needs the projection inlet and a disturbance set that
    turns into itself (a ball, or a disc about the vertical axis)."""
    if library.inlet_set != "projection":
        raise fail(attr_label("/composable", "inlet_set"), "shift-xyz-yaw places successors "
                   "turned by the predecessor's nominal end yaw and tests the projection over "
                   f"translations: expected 'projection', found {shown(library.inlet_set)}")
    if model.uncertainty.disturbance not in ("ball", "disc"):
        raise fail(attr_label("/composable", "placement"), "shift-xyz-yaw turns funnels, so "
                   "it needs a disturbance set invariant under turns (a ball)")
