"""Reading the YAML build config into plain, validated dataclasses.

Configs are read with :func:`funnelkit.config.yamltext.load_yaml` (``yaml.safe_load``
with bounded alias expansion): nothing in them is executed.  Every problem is a
ConfigError naming the dotted key.  The ``forest:`` and ``flight:`` sections,
which the build stores for ``fly`` and ``evaluate``, are validated here too
(:mod:`funnelkit.config.flight`), so a build never writes a library that
those commands refuse.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funnelkit.config.section import Section
from funnelkit.core.choices import INLET_SETS
from funnelkit.core.errors import ConfigError, shown
from funnelkit.core.limits import MAX_FUNNELS
from funnelkit.models import MODELS as MODEL_CLASSES

MODELS = tuple(MODEL_CLASSES)
#: Collocation samples per trajectory, and extra tail samples per funnel, at most.
MAX_TRAJECTORY_SAMPLES = 1000

UNCERTAINTY_METHODS = ("vertices", "s-procedure")
CERTIFICATES = ("interval", "samples", "quadratic")
SHAPES = ("free", "riccati")


@dataclass(frozen=True)
class TrajectorySpec:
    name: str
    end: tuple[float, ...]


@dataclass(frozen=True)
class TrajectoryConfig:
    start: tuple[float, ...]
    samples: int
    R: float
    #: The plant's input limits (one per input); ``input_bound: b`` gives ``[-b, b]``.
    input_min: tuple[float, ...]
    input_max: tuple[float, ...]
    #: ``|x_k| <= bound`` on the trajectory, by state name (the plane's ``psidot_bound``).
    state_bounds: dict
    duration_bounds: tuple[float, float]
    defect_tol: float
    library: tuple[TrajectorySpec, ...]
    #: The fraction of each input's range kept free for feedback on the trajectory.
    input_margin: float = 0.0
    #: Weight of ``integral |du/dt|^2 dt`` in the cost (0: the cost is unchanged);
    #: a smoother input makes a smaller chord term in the certificate.
    input_rate_weight: float = 0.0
    #: The input at both ends is the model's reference (hover): every manoeuvre
    #: enters and leaves steady flight with no residual torque.
    trim_end_inputs: bool = False

    @property
    def planning_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The input limits the trajectory optimiser uses: the plant's, shrunk by
        ``input_margin`` of the range on each side."""
        lo, hi = np.array(self.input_min), np.array(self.input_max)
        room = self.input_margin * (hi - lo)
        return lo + room, hi - room


@dataclass(frozen=True)
class ControllerConfig:
    Q: np.ndarray
    R: np.ndarray
    gamma: float
    S_T: np.ndarray | None  # None: the steady state of the Riccati equation at the end
    steady_horizon: float = 5.0  # s, the backward integration that gives the steady state


@dataclass(frozen=True)
class FunnelConfig:
    x0_des: np.ndarray  # shape matrix P of X0_des = {xbar' P xbar <= 1}
    rho0: float | None
    taylor_order: int
    remainder: bool
    multiplier_degree: int
    uncertainty_method: str
    gram_margin: float
    derivatives: str = "interpolant"  # or "riccati" (the paper's and the reference's choice)
    tail_samples: int = 0  # extra samples, geometrically spaced, in the last tail_fraction of T
    tail_fraction: float = 0.1
    certificate: str = "samples"  # the paper's condition at the samples; "interval"; "quadratic"
    shape: str = "riccati"  # M = S_riccati / rho; or "free" (needs certificate: interval)
    shape_weights: tuple[float, ...] = ()  # path frame, for tr(W M^-1) (model's default)
    max_step_change: float = 0.05  # shell half-thickness: M changes by at most this per step
    input_limits: bool = True  # every funnel lies where its controller is unsaturated
    mirror: bool = True  # compute one side of a mirror-symmetric library, mirror the other
    chain_margin: float = 0.0  # > 0: non-cyclic extent <= inlet, tapering to this fraction at T
    #: "box": the inlet is x0_des; "invariant": the robust invariant ellipsoid of the
    #: linearised closed loop at the start, times inlet_scale, in every coordinate
    #: (it replaces x0_des; :func:`funnelkit.offline.inlet.invariant_inlet`).
    inlet: str = "box"
    inlet_scale: float = 2.0
    #: Per state: a push added to the invariant inlet's disturbance directions
    #: (state units / s; None: none), for states the disturbance does not reach.
    inlet_floor: tuple[float, ...] | None = None
    #: s; the quadratic sweep's steps are at most this long (None: the knot
    #: spacing), which bounds the chord term ``f(x0) - chord velocity ~ h/2 x0''``.
    max_step: float | None = None
    #: > 0 (quadratic, invariant inlet): the free shape's objective measures the
    #: funnel against the inlet's cylinder over the placed coordinates plus this
    #: weight times the invariant target, so the sweep keeps what composability
    #: asks small rather than the positions.  0: the invariant target alone.
    outlet_target: float = 0.0
    #: s of trim flight appended to every trajectory (:mod:`funnelkit.offline.tail`).
    trim_tail: float = 0.0


@dataclass(frozen=True)
class BuildConfig:
    model: str
    #: The model's parameters (:meth:`funnelkit.models.base.Model.config_parameters`).
    parameters: dict
    trajectories: TrajectoryConfig
    controller: ControllerConfig
    funnel: FunnelConfig
    placement: str
    text: str
    extra_sections: dict
    #: composability.inlet_set (:data:`funnelkit.core.choices.INLET_SETS`).
    inlet_set: str = "slice"

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()



# -- the loader -----------------------------------------------------------------

# Sections owned by other stages (the online flight); passed through verbatim.
PASSTHROUGH_SECTIONS = ("forest", "flight")


def parse_config(text: str, where: str = "<yaml>") -> BuildConfig:
    """The build config in YAML ``text`` (``where`` names it in errors), every key
    checked: one section after the other, then the choices that must agree."""
    from funnelkit.config.yamltext import load_yaml

    data = load_yaml(text, where)
    root = Section(data, "")
    model = root.choice("model", MODELS, "plane2d")
    cls = MODEL_CLASSES[model]
    parameters = _parse_parameters(root, cls)
    trajectories = _parse_trajectories(root.sub("trajectories"), cls, model)
    controller = _parse_controller(root.sub("controller", {}), cls)
    funnel = _parse_funnel(root.sub("funnel", {}), cls)
    comp = root.sub("composability", {})
    placement = comp.choice("placement", cls.placements, cls.placements[0])
    inlet_set = comp.choice("inlet_set", INLET_SETS, INLET_SETS[0])
    comp.finish()
    _check_choices_agree(cls, model, parameters, funnel, placement, inlet_set)
    extra = _passthrough_sections(root)
    root.finish()
    _check_online_sections(data)
    return BuildConfig(
        model=model,
        parameters=parameters,
        trajectories=trajectories,
        controller=controller,
        funnel=funnel,
        placement=placement,
        inlet_set=inlet_set,
        text=text,
        extra_sections=extra,
    )


def _parse_parameters(root: Section, cls) -> dict:
    """The model's parameters from ``uncertainty:`` and ``parameters:``."""
    unc = root.sub("uncertainty", {})
    par = root.sub("parameters", {})
    try:
        parameters = cls.config_parameters(par, unc)
    except ValueError as exc:
        key, _, problem = str(exc).partition(": ")
        section = "uncertainty" if key in unc.data or key not in par.data else "parameters"
        raise ConfigError(f"{section}.{key}", problem or str(exc)) from None
    unc.finish()
    par.finish()
    return parameters


def _parse_trajectories(tr: Section, cls, model: str) -> TrajectoryConfig:
    n, m = len(cls.state_names), len(cls.input_names)
    defaults = cls.config_defaults
    specs = _parse_trajectory_specs(tr, n)
    duration_bounds = tr.vector("duration_bounds", 2, [0.2, 5.0])
    if not 0 < duration_bounds[0] < duration_bounds[1]:
        raise ConfigError("trajectories.duration_bounds", "expected 0 < min < max")
    input_min, input_max = _parse_input_limits(tr, m)
    state_bounds = _parse_state_bounds(tr, cls, model)
    trajectories = TrajectoryConfig(
        start=tr.vector("start", n, list(defaults["start"])),
        samples=tr.integer("samples", 41, minimum=3, maximum=MAX_TRAJECTORY_SAMPLES),
        R=tr.number("R", 0.1, positive=True),
        input_min=tuple(input_min),
        input_max=tuple(input_max),
        state_bounds=state_bounds,
        duration_bounds=duration_bounds,
        defect_tol=tr.number("defect_tol", 1e-6, positive=True),
        library=tuple(specs),
        input_margin=tr.number("input_margin", 0.0, nonnegative=True),
        input_rate_weight=tr.number("input_rate_weight", 0.0, nonnegative=True),
        trim_end_inputs=tr.boolean("trim_end_inputs", False),
    )
    if not trajectories.input_margin < 0.5:
        raise ConfigError("trajectories.input_margin", "expected a fraction below 0.5")
    tr.finish()
    return trajectories


def _parse_trajectory_specs(tr: Section, n: int) -> list[TrajectorySpec]:
    """``trajectories.library``: named trajectory ends, names simple and unique."""
    library = tr.get("library")
    if not isinstance(library, list) or not library:
        raise ConfigError("trajectories.library", "expected a non-empty list of trajectories")
    if len(library) > MAX_FUNNELS:
        raise ConfigError(
            "trajectories.library", f"expected at most {MAX_FUNNELS} trajectories, found "
            f"{len(library)}"
        )
    specs, names = [], set()
    for k, item in enumerate(library):
        s = Section(item, f"trajectories.library[{k}]")
        name = s.get("name")
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise ConfigError(
                s.key("name"),
                f"expected a simple name (letters, digits, - and _), found {shown(name)}",
            )
        if name in names:
            raise ConfigError(s.key("name"), f"duplicate trajectory name {name!r}")
        names.add(name)
        specs.append(TrajectorySpec(name=name, end=s.vector("end", n)))
        s.finish()
    return specs


def _parse_input_limits(tr: Section, m: int) -> tuple[list, list]:
    """``input_bound`` (symmetric, the default) or ``input_min`` and ``input_max``."""
    if "input_bound" in tr.data or not ("input_min" in tr.data or "input_max" in tr.data):
        bound = tr.number("input_bound", 20.0, positive=True)
        return (-bound,) * m, (bound,) * m
    input_min, input_max = tr.vector("input_min", m), tr.vector("input_max", m)
    if not all(lo < hi for lo, hi in zip(input_min, input_max)):
        raise ConfigError("trajectories.input_max", "expected input_min < input_max")
    return input_min, input_max


def _parse_state_bounds(tr: Section, cls, model: str) -> dict:
    """``trajectories.state_bounds`` by state name, then the model's own keys
    (e.g. ``psidot_bound``) for the states it bounds and the mapping does not."""
    bounds_data = tr.get("state_bounds", {})
    if not isinstance(bounds_data, dict):
        raise ConfigError("trajectories.state_bounds", "expected a mapping of state names to "
                          "bounds")
    sb = Section(bounds_data, "trajectories.state_bounds")
    state_bounds = {}
    for name in sorted(bounds_data, key=str):
        if name not in cls.state_names:
            raise ConfigError(sb.key(str(name)), f"expected one of the {model} model's states "
                              f"({', '.join(cls.state_names)})")
        state_bounds[name] = sb.number(name, positive=True)
    for name, key in cls.state_bound_keys.items():
        if name not in state_bounds:
            state_bounds[name] = tr.number(key, cls.config_defaults["state_bounds"][name],
                                           positive=True)
    return state_bounds


def _parse_controller(co: Section, cls) -> ControllerConfig:
    n, m = len(cls.state_names), len(cls.input_names)
    defaults = cls.config_defaults
    controller = ControllerConfig(
        Q=co.matrix("Q", n, list(defaults["Q"])),
        R=co.matrix("R", m, [0.1] * m),
        gamma=co.number("gamma", 5.0, positive=True),
        S_T=None
        if co.get("S_T", None) == "steady"
        else co.matrix("S_T", n, list(defaults["S_T"])),
        steady_horizon=co.number("steady_horizon", 5.0, positive=True),
    )
    co.finish()
    return controller


def _parse_x0_des(fu: Section, n: int, default: list) -> np.ndarray:
    """``funnel.x0_des``: half-widths (a diagonal shape) or a full matrix."""
    x0_des = fu.get("x0_des", default)
    if (
        isinstance(x0_des, list)
        and len(x0_des) == n
        and all(not isinstance(v, list) for v in x0_des)
    ):
        halfw = fu.vector("x0_des", n, default)
        if min(halfw) <= 0:
            raise ConfigError("funnel.x0_des", "expected positive half-widths")
        return np.diag(1.0 / np.square(halfw))
    return fu.matrix("x0_des", n)


def _check_outlet_keys(funnel: FunnelConfig) -> None:
    """``funnel.outlet_target`` and ``funnel.max_step`` are the quadratic sweep's."""
    for key, used in (("outlet_target", funnel.outlet_target > 0.0),
                      ("max_step", funnel.max_step is not None)):
        if used and funnel.certificate != "quadratic":
            raise ConfigError(f"funnel.{key}", "only the quadratic sweep takes it: set "
                              "funnel.certificate: quadratic, or drop the key")
    if funnel.outlet_target > 0.0 and (funnel.shape != "free" or funnel.inlet != "invariant"):
        raise ConfigError("funnel.outlet_target", "needs funnel.shape: free and funnel.inlet: "
                          "invariant (the common trim inlet the outlet is measured against)")


def _parse_funnel(fu: Section, cls) -> FunnelConfig:
    n = len(cls.state_names)
    defaults = cls.config_defaults
    rho0 = fu.get("rho0", None)
    if rho0 is not None:
        rho0 = fu.number("rho0", positive=True)
    funnel = FunnelConfig(
        x0_des=_parse_x0_des(fu, n, list(defaults["x0_des"])),
        rho0=rho0,
        taylor_order=fu.integer("taylor_order", 3, minimum=1),
        remainder=fu.boolean("remainder", True),
        multiplier_degree=fu.integer("multiplier_degree", 2, minimum=0),
        uncertainty_method=fu.choice("uncertainty_method", UNCERTAINTY_METHODS, "vertices"),
        gram_margin=fu.number("gram_margin", 1e-6, nonnegative=True),
        derivatives=fu.choice("derivatives", ("interpolant", "riccati"), "interpolant"),
        tail_samples=fu.integer("tail_samples", 20, minimum=0, maximum=MAX_TRAJECTORY_SAMPLES),
        tail_fraction=fu.number("tail_fraction", 0.1, positive=True),
        certificate=fu.choice("certificate", CERTIFICATES, "samples"),
        shape=fu.choice("shape", SHAPES, "riccati"),
        shape_weights=fu.vector("shape_weights", n, list(defaults["shape_weights"])),
        max_step_change=fu.number("max_step_change", 0.05, positive=True),
        input_limits=fu.boolean("input_limits", True),
        chain_margin=fu.number("chain_margin", 0.0, nonnegative=True),
        mirror=fu.boolean("mirror", True),
        inlet=fu.choice("inlet", ("box", "invariant"), "box"),
        inlet_scale=fu.number("inlet_scale", 2.0, positive=True),
        inlet_floor=(tuple(fu.vector("inlet_floor", n, [0.0] * n))
                     if "inlet_floor" in fu.data else None),
        max_step=(fu.number("max_step", positive=True) if "max_step" in fu.data else None),
        outlet_target=fu.number("outlet_target", 0.0, nonnegative=True),
        trim_tail=fu.number("trim_tail", 0.0, nonnegative=True),
    )
    if min(funnel.shape_weights) <= 0:
        raise ConfigError("funnel.shape_weights", "expected positive weights")
    if not funnel.max_step_change < 1.0:
        raise ConfigError("funnel.max_step_change", "expected a fraction below 1")
    if funnel.certificate == "samples" and funnel.shape == "free":
        raise ConfigError(
            "funnel.shape",
            "the free shape needs funnel.certificate: interval (the sample-only sweep "
            "decides rho alone)",
        )
    if not funnel.tail_fraction < 1.0:
        raise ConfigError("funnel.tail_fraction", "expected a fraction below 1")
    _check_outlet_keys(funnel)
    fu.finish()
    if funnel.multiplier_degree % 2:
        raise ConfigError("funnel.multiplier_degree", "expected an even degree")
    return funnel


def _check_choices_agree(cls, model: str, parameters: dict, funnel: FunnelConfig,
                         placement: str, inlet_set: str) -> None:
    """Choices of different sections that only work together."""
    if inlet_set == "projection" and placement == "shift-xy-heading":
        raise ConfigError(
            "composability.inlet_set",
            "projection places a funnel off the state's pose, which only translation "
            "placements support: use composability.placement: shift-xy",
        )
    if placement == "shift-xyz-yaw" and inlet_set != "projection":
        raise ConfigError(
            "composability.inlet_set",
            "shift-xyz-yaw places a successor turned by its predecessor's nominal end yaw "
            "and tests the projection over translations: use composability.inlet_set: "
            "projection",
        )
    if funnel.inlet == "invariant" and funnel.shape != "free":
        raise ConfigError("funnel.inlet", "the invariant inlet needs funnel.shape: free")
    if placement == "shift-xy-heading" and parameters.get("wind_set", "disc") != "disc":
        raise ConfigError(
            "composability.placement",
            "shift-xy-heading rotates funnels, so it needs uncertainty.wind_set: disc "
            "(an x-interval wind is not invariant under rotation)",
        )
    degree_limit = 3  # the interval certificate proves quartics: deviation degree <= 3
    degree = cls.deviation_degree(funnel.taylor_order)
    if funnel.certificate == "interval" and degree > degree_limit:
        raise ConfigError(
            "funnel.taylor_order",
            f"the interval certificate needs a deviation of degree <= {degree_limit}; the "
            f"{model} model's is {degree} at order "
            f"{funnel.taylor_order}",
        )


def _passthrough_sections(root: Section) -> dict:
    """The ``forest:`` and ``flight:`` mappings, kept as written for the library."""
    extra = {}
    for name in PASSTHROUGH_SECTIONS:
        if name in root.data:
            value = root.get(name)
            if not isinstance(value, dict):
                raise ConfigError(name, "expected a mapping")
            extra[name] = value
    return extra


def _check_online_sections(data: dict) -> None:
    """The ``forest:`` and ``flight:`` sections, as ``fly`` will read them from the library."""
    from funnelkit.config.flight import parse_flight_settings, parse_forest_section

    parse_forest_section(data)
    parse_flight_settings(data.get("flight"))


def read_config_text(path) -> str:
    """The text of a config file, bounded in size; problems are ConfigErrors on the path."""
    from funnelkit.core.limits import MAX_YAML_CHARS

    path = Path(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_YAML_CHARS * 4 + 1)
    except FileNotFoundError:
        raise ConfigError(str(path), "no such config file") from None
    except IsADirectoryError:
        raise ConfigError(str(path), "is a folder, not a config file") from None
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(str(path), "cannot read (not UTF-8 text)") from None
    if len(raw) > MAX_YAML_CHARS * 4 or len(text) > MAX_YAML_CHARS:
        raise ConfigError(str(path), f"expected at most {MAX_YAML_CHARS:,} characters of YAML")
    return text


def load_config(path) -> BuildConfig:
    return parse_config(read_config_text(path), str(path))


def make_model(config: BuildConfig):
    """The config's model, with the plant's input limits (``trajectories.input_bound``,
    or ``input_min`` and ``input_max``)."""
    cls = MODEL_CLASSES[config.model]
    tr = config.trajectories
    return cls.from_parameters(config.parameters, tr.input_min, tr.input_max)
