"""Use funnelkit from your own code: load (or build) a funnel library, replan
around obstacles with Algorithm 1, and ask a planned funnel whether a state is
inside it and which input to apply.

    library = load("plane2d")              # a shipped library by name, or a path
    planner = Planner(library)
    plan = planner.replan(state, obstacles, walls=(-15.0, 15.0), start_edge=0.0)  # None: none
    u = plan.first.control(state, t)        # t: seconds since entering the funnel

To run Algorithm 1 exactly as ``funnelkit fly`` does, replanning and keeping
or dropping funnels as new obstacles appear, use a :class:`Supervisor`:

    supervisor = Supervisor(library)
    decision = supervisor.start(state, obstacles, walls, start_edge)
    while decision.status != "no_safe_plan":     # each control step:
        u = decision.first.control(state, decision.funnel_time(t))
        ...                                        # apply u, sense, advance t
        decision = supervisor.update(state, t, obstacles, walls, start_edge)

This module is a thin layer over the stages the CLI uses: :func:`build` runs
the offline pipeline of ``funnelkit build`` (imported only when called, so the
online side never loads CasADi or cvxpy); :class:`Planner` is
:class:`~funnelkit.online.planning.planner.FunnelPlanner` over the library's
:class:`~funnelkit.online.planning.funnels.FunnelGeometry` and its collision
checker (:meth:`FunnelGeometry.checker`: QP (7) in 2-D, the swept-shadow check
in 3-D, as ``fly`` uses them); a
:class:`Supervisor` is :class:`~funnelkit.online.supervisor.Supervisor`, the
object ``fly`` runs, over such a planner; a
:class:`PlannedFunnel` evaluates the funnel as the flight does
(:meth:`FunnelGeometry.track`) and clips the input with the model's
``saturate``.  Every error is a one-line :class:`~funnelkit.core.errors.FunnelkitError`.

*Which funnel is certified.*  ``plan.first`` is placed for the state (at its
own pose, or where ``V`` is least for a library with ``inlet_set:
projection``) and checked exactly there: flown from a state inside it, the robot stays in
it and clear of the obstacles given, whatever the disturbance (within the
library's bounds) does.  The later funnels of a plan are placed at the
nominal end pose of their predecessor; Algorithm 1 does not fly them there
but replans when the first funnel ends (or when new obstacles appear), and
the new first funnel is again placed at the actual pose.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from funnelkit.config.flight import (
    FlightSettings,
    parse_flight_settings,
    settings_from_config_text,
)
from funnelkit.core.arrays import checked_array
from funnelkit.core.errors import ArgumentError, ConfigError, UnverifiedFunnelError, shown
from funnelkit.core.limits import MAX_JOBS
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.models import Model, model_for_library
from funnelkit.online.planning.collision import TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.placement import Placement
from funnelkit.online.planning.planner import FunnelPlanner, PlanStep
from funnelkit.online.planning.swept_checker import ObstacleSet
from funnelkit.online.supervisor import Supervisor as OnlineSupervisor
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.walls import start_edge_halfplane, wall_halfplanes

#: A time this far (s) outside ``[0, duration]`` is taken as the nearer end.
TIME_TOL = 1e-9
#: The box of a 3-D obstacle set given no walls (its walls are dropped).
PLACEHOLDER_BOX = (-1.0, 1.0, -1.0, 1.0, -1.0, 1.0)
#: The planner settings a :class:`Planner` may override (the config's ``flight:`` keys).
PLANNER_OPTIONS = ("horizon", "preview", "objective", "look_ahead", "collision_check",
                   "margin_cap")


def load(path) -> Library:
    """Read and validate the library file at ``path``, or the shipped library of
    that name (``"plane2d"``; a file that exists wins).  LibraryFormatError if it
    is not a library, or neither a file nor a shipped name (the message lists
    the shipped names)."""
    from funnelkit.library.io import read_library
    from funnelkit.library.shipped import resolve_library

    path = resolve_library(path)
    return Library(read_library(path), path)


def build(
    config,
    output,
    *,
    jobs: int = 1,
    resume: bool = False,
    allow_unverified: bool = False,
    force: bool = False,
    reporter=None,
) -> Library:
    """Build a library from the YAML ``config`` and write it to ``output``, as
    ``funnelkit build CONFIG -o OUTPUT`` does; returns it as read back.
    ``config`` is a path or a shipped config's name (``"plane2d"``).

    ``jobs`` funnels are built in parallel processes; ``resume`` reuses the
    funnels an interrupted build left in ``OUTPUT.ckpt/``.  A funnel that fails
    its certificate check raises UnverifiedFunnelError and nothing is written,
    unless ``allow_unverified``.  ``output`` must be new or a funnelkit library
    (``force``: anything).  ``reporter``: an object with ``stage(name, total) ->
    advance(n=1)`` and ``log(message)`` for progress (default: silent).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise ArgumentError("jobs", f"expected an integer in [1, {MAX_JOBS}], found {shown(jobs)}")
    written = build_library_file(config, output, jobs=jobs, resume=resume,
                                 allow_unverified=allow_unverified, force=force, reporter=reporter)
    return load(written.path)


@dataclass(frozen=True)
class WrittenLibrary:
    """What :func:`build_library_file` wrote: the library, its path, the stage
    timings (s) and the funnels written unverified (``allow_unverified``)."""

    library: FunnelLibrary
    path: Path
    timings: dict
    unverified: tuple[str, ...]


def build_library_file(
    config_path,
    output,
    *,
    jobs: int = 1,
    resume: bool = False,
    allow_unverified: bool = False,
    force: bool = False,
    reporter=None,
    scheduler: str | None = None,
    on_built=None,
) -> WrittenLibrary:
    """``funnelkit build`` and :func:`funnelkit.api.build`: read the YAML config,
    check the output path, build (resuming from the checkpoint if asked), refuse
    an unverified library unless ``allow_unverified``, write it and drop the
    checkpoint.  ``on_built(library)`` is called once the library is built,
    before it is judged (the CLI prints its table there)."""
    from funnelkit.config.build import load_config
    from funnelkit.library.io import write_library
    from funnelkit.library.outputs import check_output_file
    from funnelkit.library.shipped import resolve_config

    config = load_config(resolve_config(config_path))
    output = check_output_file(output, "library", force)
    # The offline stage (CasADi, cvxpy) is imported here only, once the inputs are good.
    from funnelkit.offline.build import (
        build_library,
        check_checkpoint_dir,
        checkpoint_dir,
        remove_checkpoint,
    )

    check_checkpoint_dir(output)
    library, timings = build_library(config, jobs=jobs, output=output, resume=resume,
                                     reporter=reporter, scheduler=scheduler)
    if on_built is not None:
        on_built(library)
    unverified = tuple(f.name for f in library.funnels if not f.verified)
    if unverified and not allow_unverified:
        raise UnverifiedFunnelError(
            "build",
            f"funnel(s) {', '.join(unverified)} failed the certificate check; nothing written",
            f"allow unverified funnels to write anyway (--allow-unverified, or "
            f"allow_unverified=True in Python); checkpoint kept in {checkpoint_dir(output)}",
        )
    write_library(library, output)
    remove_checkpoint(output)
    return WrittenLibrary(library, output, timings, unverified)


def _checked_time(t, duration: float) -> float:
    try:
        value = float(t)
    except (TypeError, ValueError):
        raise ArgumentError("t", f"expected a time in seconds, found {shown(t)}") from None
    if not -TIME_TOL <= value <= duration + TIME_TOL:  # NaN fails too
        raise ArgumentError(
            "t", f"expected a time in [0, {duration:.6g}] s (since the funnel was entered), "
            f"found {shown(t)}"
        )
    return min(max(value, 0.0), duration)


class Library:
    """A loaded funnel library: its data (:class:`~funnelkit.library.types.FunnelLibrary`),
    its model (dynamics, input limits) and the check data every planner on it shares."""

    def __init__(self, data: FunnelLibrary, path: Path | None = None):
        if not isinstance(data, FunnelLibrary):
            raise ArgumentError(
                "data", f"expected a FunnelLibrary (or use funnelkit.load(path)), found "
                f"{shown(data)}"
            )
        self.data = data
        self.path = path
        self.model: Model = model_for_library(data)

    def __repr__(self) -> str:
        where = f"{str(self.path)!r}, " if self.path is not None else ""
        return f"Library({where}{len(self)} funnels, placement {self.data.placement})"

    def __len__(self) -> int:
        return len(self.data.funnels)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.data.names)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(self.model.state_names)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(self.model.input_names)

    @property
    def input_min(self) -> np.ndarray:
        """The plant's lower input limits ``(m,)`` (read-only)."""
        return self.model.input_min

    @property
    def input_max(self) -> np.ndarray:
        return self.model.input_max

    @cached_property
    def geometry(self) -> FunnelGeometry:
        """The funnels' sections, inlet test and placements (computed once, shared
        by the planners)."""
        return FunnelGeometry(self.data)

    def index(self, funnel) -> int:
        """The library index of ``funnel``, given by name or index."""
        names = self.names
        if isinstance(funnel, str) and funnel in names:
            return names.index(funnel)
        if isinstance(funnel, (int, np.integer)) and not isinstance(funnel, bool):
            if 0 <= funnel < len(names):
                return int(funnel)
        raise ArgumentError(
            "funnel", f"expected a name of {shown(list(names))} or an index below {len(names)}, "
            f"found {shown(funnel)}"
        )

    def funnel(self, funnel) -> Funnel:
        """The funnel (own frame, stored arrays) named or numbered ``funnel``."""
        return self.data.funnels[self.index(funnel)]

    def checked_state(self, state) -> np.ndarray:
        """``state`` as a finite ``(n,)`` float array (ArrayValidationError if not)."""
        return checked_array("state", state, (self.model.n_states,), readonly=False)

    def place(self, funnel, state) -> PlannedFunnel:
        """``funnel`` (name or index) placed for ``state``, as the planner places a
        first funnel.  Not checked against any obstacle (see
        :meth:`Planner.is_clear`)."""
        index = self.index(funnel)
        return PlannedFunnel(self, index, self.geometry.place(index, self.checked_state(state)))


class PlannedFunnel:
    """A library funnel placed in the world: ``{x : V(to_own(x), t) <= rho(t)}``
    with its controller ``u = u0(t) - K(t) (to_own(x) - x0(t))``.

    ``t`` is the funnel's own time, seconds since it was entered, in ``[0,
    duration]``; everything is linearly interpolated between the stored samples.
    ``start_time``: when the funnel starts, in seconds after the replan that
    planned it.  ``certified``: checked exactly where it is placed (a plan's
    first funnel; see the module docstring).
    """

    def __init__(
        self,
        library: Library,
        index: int,
        placement: Placement,
        start_time: float = 0.0,
        certified: bool = False,
    ):
        self.library = library
        self.index = int(index)
        self.funnel: Funnel = library.data.funnels[self.index]
        self.placement = placement
        self.start_time = float(start_time)
        self.certified = bool(certified)
        self._track = library.geometry.track(self.index, placement)

    def __repr__(self) -> str:
        p = self.placement
        return (
            f"PlannedFunnel({self.name!r}, position=({p.position[0]:.4g}, {p.position[1]:.4g}), "
            f"turn={p.turn:.4g}, start_time={self.start_time:.4g}, certified={self.certified})"
        )

    @property
    def name(self) -> str:
        return self.funnel.name

    @property
    def duration(self) -> float:
        """Seconds from entering the funnel to its outlet."""
        return self.funnel.duration

    def _evaluate(self, state, t):
        x = self.library.checked_state(state)
        tau = self.funnel.t[0] + _checked_time(t, self.duration)
        return self._track.evaluate(x, tau)

    def ratio(self, state, t: float) -> float:
        """``V(x, t) / rho(t)`` at world state ``state``: at most 1 inside the funnel."""
        return self._evaluate(state, t)[0]

    def contains(self, state, t: float) -> bool:
        """Is ``state`` (world frame) in the funnel at time ``t``, ``V <= rho``?"""
        return self.ratio(state, t) <= 1.0

    def control(self, state, t: float, clip: bool = True) -> np.ndarray:
        """The input ``(m,)`` for world state ``state`` at time ``t``: the funnel's
        feedback ``u0 - K (x - x0)``, clipped to the library's input limits as the
        plant clips it (``clip=False``: the demand itself).  Inside the funnel
        the library certifies the demand within the limits, so clipping only
        matters outside."""
        demand = np.asarray(self._evaluate(state, t)[1], dtype=float)
        return self.library.model.saturate(demand) if clip else demand

    def nominal_state(self, t: float) -> np.ndarray:
        """The funnel's nominal state ``x0(t)`` in the world frame."""
        tau = self.funnel.t[0] + _checked_time(t, self.duration)
        return self.placement.to_world(self.funnel.interpolate("x0", tau))


@dataclasses.dataclass(frozen=True)
class Plan:
    """A sequence of composable placed funnels chosen by Algorithm 1.

    ``guaranteed``: the second funnel is also clear wherever in the first
    funnel's outlet the robot arrives; ``depth``: the deepest level found clear
    (preview included); ``progress``: nominal advance (m) in the direction of
    flight (+y for the plane); ``margin``: the least ``V*/rho`` over the plan's
    funnels and obstacles (objective ``margin`` only, capped at ``margin_cap``;
    ``inf`` otherwise); ``seconds``: the replan's wall time.
    """

    funnels: tuple[PlannedFunnel, ...]
    guaranteed: bool
    depth: int
    progress: float
    margin: float
    seconds: float

    @property
    def first(self) -> PlannedFunnel:
        """The funnel to fly now (certified; see the module docstring)."""
        return self.funnels[0]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.funnels)


def known_obstacles_3d(obstacles, walls=None, progress_axis: int = 0) -> ObstacleSet:
    """Obstacles as the 3-D collision check reads them: ``obstacles``, each the
    convex hull of its vertices (a ``(k, 3)`` array, metres, as in a 3-D forest
    file), and ``walls = (xmin, xmax, ymin, ymax, zmin, zmax)``, the box of
    ``funnelkit fly``'s 3-D forest: the floor, the ceiling, the two sides and the
    start edge (the progress axis's minimum); the far end is open, as there.
    ``None``: no walls."""
    from funnelkit.online.world.forest3d import Forest3D

    if isinstance(obstacles, (str, bytes)):
        obstacles = None
    try:
        vertex_lists = tuple(obstacles)
    except TypeError:
        raise ArgumentError(
            "obstacles", f"expected a list of (k, 3) vertex arrays, found {shown(obstacles)}"
        ) from None
    bounds = PLACEHOLDER_BOX if walls is None else checked_array("walls", walls, (6,))
    if not np.all(np.asarray(bounds[0::2]) < np.asarray(bounds[1::2])):
        raise ArgumentError("walls", "expected (xmin, xmax, ymin, ymax, zmin, zmax) with each "
                            f"min below its max, found {shown(list(walls))}")
    forest = Forest3D(goal=0.0, bounds=tuple(bounds), obstacles=vertex_lists,
                      progress_axis=progress_axis)
    known = ObstacleSet.of(forest)
    return known if walls is not None else dataclasses.replace(known, walls=np.zeros((0, 4)))


def known_obstacles(obstacles, walls=None, axis: int = 0, start_edge=None) -> TreeSet:
    """Obstacles as the collision checker reads them: ``obstacles``, convex
    polygons listed counter-clockwise (``(k, 2)`` vertex arrays, metres),
    ``walls = (lo, hi)``, the half-planes ``p[axis] <= lo`` and ``p[axis] >= hi``
    (``None``: no walls; ``axis`` 0 for the plane's sides, 1 for the
    quadrotor's floor and ceiling, the model's lateral axis), and
    ``start_edge``, the start edge on the other axis (the direction of
    progress): what reaches behind it is refused, as ``funnelkit fly`` refuses
    it at its forest's lower bound (``None``: no start edge)."""
    if isinstance(obstacles, (str, bytes)):
        obstacles = None  # a string is iterable, but no list of polygons
    try:
        polygons = tuple(obstacles)
    except TypeError:
        raise ArgumentError(
            "obstacles", f"expected a list of (k, 2) vertex arrays, found {shown(obstacles)}"
        ) from None
    # The Forest only validates the polygons and packs them as TreeSet reads
    # them; its bounds and goal line are not used here.
    trees = TreeSet.of(Forest(goal_y=0.0, bounds=(0.0, 1.0, 0.0, 1.0), obstacles=polygons))
    if walls is None:
        rows = np.zeros((0, 3))
    else:
        x_min, x_max = checked_array("walls", walls, (2,))
        if not x_min < x_max:
            raise ArgumentError("walls", f"expected (x_min, x_max) with x_min < x_max, found "
                                f"{shown(list(walls))}")
        bounds = (x_min, x_max, 0.0, 1.0) if axis == 0 else (0.0, 1.0, x_min, x_max)
        rows = wall_halfplanes(bounds, axis)
    edge = np.zeros((0, 3))
    if start_edge is not None:
        (start,) = checked_array("start_edge", [start_edge], (1,))
        edge = start_edge_halfplane((start, start, start, start), 1 - axis)
    # The placeholder forest's own start edge (its bounds) is not the caller's.
    return dataclasses.replace(trees, walls=rows, start_edge=edge)


class Planner:
    """Algorithm 1's ReplanFunnels over a loaded library.

    The planner settings default to the ``flight:`` section stored in the
    library (what ``funnelkit fly`` uses); each keyword overrides one, with the
    config's meaning: ``horizon`` (funnels planned), ``preview`` (levels that
    only rank plans), ``objective`` (``progress`` or ``margin``),
    ``look_ahead`` (``outlet``, ``prefer-outlet`` or ``nominal``),
    ``collision_check`` (``prune`` or ``qp``), ``margin_cap``.
    """

    def __init__(
        self,
        library: Library,
        *,
        horizon: int | None = None,
        preview: int | None = None,
        objective: str | None = None,
        look_ahead: str | None = None,
        collision_check: str | None = None,
        margin_cap: float | None = None,
    ):
        if not isinstance(library, Library):
            raise ArgumentError(
                "library", f"expected a Library (funnelkit.load(path)), found {shown(library)}"
            )
        given = dict(horizon=horizon, preview=preview, objective=objective,
                     look_ahead=look_ahead, collision_check=collision_check,
                     margin_cap=margin_cap)
        self.library = library
        self.settings = _planner_settings(library, {k: v for k, v in given.items()
                                                    if v is not None})
        self._lateral = 1 - library.model.progress_axis  # the axis the walls bound (2-D)
        self.dimension = library.geometry.dimension
        self.checker, self._planner = _funnel_planner(library, self.settings)

    def replan(self, state, obstacles, walls=None, start_edge=None) -> Plan | None:
        """The preferred acceptable sequence of funnels from world state ``state``
        around ``obstacles``, ``walls`` and ``start_edge`` (see
        :func:`known_obstacles`; with a forest's side bounds and lower progress
        bound, the plan ``funnelkit fly`` makes there), or ``None`` when no
        sequence is acceptable (the state is in no funnel's inlet, or every
        sequence meets an obstacle)."""
        x = self.library.checked_state(state)
        result = self._planner.replan(x, self._known(obstacles, walls, start_edge))
        plan = result.plan
        if plan is None:
            return None
        funnels, start = [], 0.0
        for k, step in enumerate(plan.steps):
            funnels.append(PlannedFunnel(self.library, step.funnel, step.placement, start, k == 0))
            start += funnels[-1].duration
        return Plan(tuple(funnels), plan.guaranteed, plan.depth, plan.progress, plan.margin,
                    result.seconds)

    def is_clear(self, funnel: PlannedFunnel, obstacles, walls=None, t: float = 0.0,
                 start_edge=None) -> bool:
        """Is ``funnel``, exactly where it is placed, clear of ``obstacles``,
        ``walls`` and ``start_edge`` from the sample interval holding time ``t``
        on (the part still to fly)?  Certified: ``True`` holds between samples too."""
        if not isinstance(funnel, PlannedFunnel) or funnel.library is not self.library:
            raise ArgumentError(
                "funnel", "expected a PlannedFunnel of this planner's library (from replan or "
                f"Library.place), found {shown(funnel)}"
            )
        tau = funnel.funnel.t[0] + _checked_time(t, funnel.duration)
        times = funnel.funnel.t
        interval = int(np.clip(np.searchsorted(times, tau, side="right") - 1, 0, len(times) - 2))
        step = PlanStep(funnel.index, funnel.placement)
        return self._planner.check_plan([step], self._known(obstacles, walls, start_edge),
                                        interval)[0]

    def _known(self, obstacles, walls, start_edge):
        """The obstacles as this library's checker reads them: 2-D polygons with
        side walls and a start edge (:func:`known_obstacles`), or 3-D polytopes in
        a box (:func:`known_obstacles_3d`)."""
        if self.dimension == 2:
            return known_obstacles(obstacles, walls, self._lateral, start_edge)
        if start_edge is not None:
            raise ArgumentError("start_edge", "in 3-D the start edge is the walls' progress "
                                "minimum: pass walls=(xmin, xmax, ymin, ymax, zmin, zmax)")
        return known_obstacles_3d(obstacles, walls, self.library.model.progress_axis)


def _funnel_planner(library: Library, s: FlightSettings):
    """The collision checker and the funnel planner ``funnelkit fly`` makes with
    settings ``s``."""
    checker = library.geometry.checker(s.collision_check)
    planner = FunnelPlanner(library.geometry, checker, s.horizon, s.objective,
                            s.margin_cap, s.look_ahead, s.preview, s.preview_chain,
                            shift=s.shift)
    return checker, planner


@dataclass(frozen=True)
class Decision:
    """What Algorithm 1 decided at one control step (:class:`Supervisor`).

    ``status``: ``guaranteed`` (a certified next funnel waits wherever the
    first one ends), ``nominal_look_ahead`` (the later funnels are clear at
    their nominal poses only), ``first_funnel_only`` (the first funnel is
    certified, nothing after it) or ``no_safe_plan`` (stop: no funnel may be
    flown on).  ``action``: what the supervisor did, one of
    :data:`~funnelkit.online.supervisor.ACTIONS` (``keep``, ``replan`` for new
    obstacles, ``truncate``, ``improve``, ``next_plan`` and ``fallback`` at a
    funnel's end, ``start``, ``stop``).  ``funnels``: the plan flown from now
    (empty after ``no_safe_plan``); its first funnel, certified, was entered at
    ``entered_at`` (s, on the caller's clock).  ``replan_seconds``: the wall time
    of each replan made at this step.
    """

    status: str
    action: str
    funnels: tuple[PlannedFunnel, ...]
    entered_at: float
    replan_seconds: tuple[float, ...]

    @property
    def first(self) -> PlannedFunnel | None:
        """The funnel to fly now (None after ``no_safe_plan``)."""
        return self.funnels[0] if self.funnels else None

    def funnel_time(self, t: float) -> float:
        """The first funnel's own time at time ``t``: ``t - entered_at`` (s)."""
        return float(t) - self.entered_at


class Supervisor:
    """Algorithm 1 as ``funnelkit fly`` runs it: the same supervisor object
    (:mod:`funnelkit.online.supervisor`) over the same planner, with a status.

    Call :meth:`start` once, then :meth:`update` at every control step with the
    state, the time and every obstacle known so far, and fly
    ``decision.first`` at its own time ``decision.funnel_time(t)``.  Fed the
    states and the sensed obstacles of a flight, it makes the flight's
    decisions.  Keywords: those of :class:`Planner`, and ``improve_every_s``
    (how often to look for a better plan; the stored ``flight:`` value by
    default).
    """

    def __init__(self, library: Library, *, improve_every_s: float | None = None, **options):
        if not isinstance(library, Library):
            raise ArgumentError(
                "library", f"expected a Library (funnelkit.load(path)), found {shown(library)}"
            )
        unknown = sorted(set(options) - set(PLANNER_OPTIONS))
        if unknown:
            raise ArgumentError(unknown[0], f"expected one of {shown(list(PLANNER_OPTIONS))}")
        given = {k: v for k, v in options.items() if v is not None}
        if improve_every_s is not None:
            given["improve_every_s"] = improve_every_s
        self.library = library
        self.settings = _planner_settings(library, given)
        self._lateral = 1 - library.model.progress_axis
        self.checker, planner = _funnel_planner(library, self.settings)
        self._online = OnlineSupervisor.for_settings(planner, library.geometry, self.settings,
                                                     guarantees=True)
        self._known = None  # (fingerprint, obstacle set) of the last obstacles given
        self._last = None  # (steps, funnels) of the last decision
        self._t = None

    def start(self, state, obstacles, walls=None, start_edge=None, t: float = 0.0) -> Decision:
        """The first plan from ``state`` at time ``t`` (see :meth:`Planner.replan`
        for ``obstacles``, ``walls`` and ``start_edge``)."""
        x = self.library.checked_state(state)
        self._t = None
        t = self._checked_clock(t)
        trees, _ = self._obstacles(obstacles, walls, start_edge)
        return self._answer(self._online.start(x, trees, t))

    def update(self, state, t: float, obstacles, walls=None, start_edge=None) -> Decision:
        """The decision at time ``t`` (s, not before the last call's) from
        ``state``, with every obstacle known now."""
        if self._t is None or not self._online.steps:
            raise ArgumentError("update", "expected a Supervisor started (start) with a safe "
                                "plan; found none: call start first, or stop")
        x = self.library.checked_state(state)
        t = self._checked_clock(t)
        trees, changed = self._obstacles(obstacles, walls, start_edge)
        return self._answer(self._online.update(x, t, trees, changed))

    def _checked_clock(self, t) -> float:
        try:
            value = float(t)
        except (TypeError, ValueError):
            value = float("nan")
        earliest = -np.inf if self._t is None else self._t
        if not (np.isfinite(value) and value >= earliest):
            raise ArgumentError("t", f"expected a finite time (s) not before {earliest:g}, "
                                f"found {shown(t)}")
        self._t = value
        return value

    def _obstacles(self, obstacles, walls, start_edge):
        """The obstacle set for the checker, rebuilt (and validated) only when
        what is given changed; and whether it changed."""
        fingerprint = _fingerprint(obstacles, walls, start_edge)
        if fingerprint is not None and self._known is not None and self._known[0] == fingerprint:
            return self._known[1], False
        trees = known_obstacles(obstacles, walls, self._lateral, start_edge)
        self._known = (fingerprint, trees)
        return trees, True

    def _answer(self, decision) -> Decision:
        steps = decision.steps
        if self._last is not None and self._last[0] == steps:
            funnels = self._last[1]
        else:
            funnels, start = [], 0.0
            for k, step in enumerate(steps):
                funnels.append(PlannedFunnel(self.library, step.funnel, step.placement, start,
                                             k == 0))
                start += funnels[-1].duration
            funnels = tuple(funnels)
            self._last = (steps, funnels)
        return Decision(decision.status, decision.action, funnels, decision.t_start,
                        tuple(r.seconds for r in decision.replans))


def _fingerprint(obstacles, walls, start_edge):
    """What the obstacles, walls and start edge given are, exactly (None if they
    cannot be read: :func:`known_obstacles` then says why)."""
    try:
        polygons = tuple(obstacles)
        arrays = [np.asarray(p, dtype=float) for p in (*polygons, walls, start_edge)
                  if p is not None]
    except (TypeError, ValueError):
        return None
    return (tuple(a.shape for a in arrays), tuple(a.tobytes() for a in arrays),
            walls is None, start_edge is None)


def _planner_settings(library: Library, given: dict) -> FlightSettings:
    """The library's stored flight settings with the keywords ``given`` replacing
    some; a bad keyword is an ArgumentError naming it."""
    stored = settings_from_config_text(library.data.config_yaml)[1]
    try:
        return parse_flight_settings({**dataclasses.asdict(stored), **given})
    except ConfigError as exc:
        name = exc.key.split(".", 1)[-1]
        if name in given:
            raise ArgumentError(name, exc.problem) from None
        raise


__all__ = [
    "Decision",
    "Library",
    "Plan",
    "PlannedFunnel",
    "Planner",
    "Supervisor",
    "build",
    "known_obstacles",
    "known_obstacles_3d",
    "load",
]
