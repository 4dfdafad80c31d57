"""The flight: Algorithm 1 closed around the true nonlinear plant.

The plant (the model's true dynamics) is integrated with fixed-step RK4 at ``sim_step_s``; the
controller ``u = u0 - K (x - x0)`` of the funnel being flown is evaluated at
the control rate, clipped to the library's input limits (the plant saturates;
``saturated_steps`` counts the control steps where it did) and held in
between (zero-order hold).  The funnels are certified for *continuous*
feedback, so the flight counts the control steps at which the true state is
outside the funnel it flies in (``funnel_exits``) and, separately, the fine
steps (``funnel_exits_fine``): the hold's effect is measured, not assumed
away.

The forest is a closed box (:mod:`~funnelkit.online.world.forest`): a plant
step that ends on or beyond a lateral wall (the plane's sides, the quadrotor's
floor and ceiling), or behind the start edge, ends the flight with
``left_forest`` (a failure like ``collision``); one that reaches the goal line
ends it with ``goal``.  The planners know the walls and the start edge from the
start.

Each control step: sense, then let Algorithm 1's supervisor
(:mod:`funnelkit.online.supervisor`, the same object the Python API runs)
decide what to fly: keep the plan, replan for new trees, look for a better
plan, take the next plan or fall back at a funnel's end, or stop with
``no_safe_plan``.  A funnel that was not checked at the placement it is flown
at is never entered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from funnelkit.config.flight import FlightSettings
from funnelkit.core.integrate import rk4_step
from funnelkit.library.types import FunnelLibrary
from funnelkit.online.planning.collision import PlacedFunnel, TreeSet
from funnelkit.online.planning.funnels import FunnelGeometry
from funnelkit.online.planning.nominal import NominalPlanner
from funnelkit.online.planning.planner import FunnelPlanner, PlanStep
from funnelkit.online.planning.swept_checker import ObstacleSet
from funnelkit.online.planning.tracking import PlacedTrack
from funnelkit.online.simulation.contact import BodyContact
from funnelkit.online.simulation.wind import Wind
from funnelkit.online.supervisor import TIME_TOL, Decision, Supervisor
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.geometry import distance_to_polygon
from funnelkit.online.world.sensing import Sensor
from funnelkit.online.world.sensing3d import Sensor3D
from funnelkit.online.world.workspace import Workspace, check_forest_for_model, forest_dimension

OUTCOMES = ("goal", "collision", "left_forest", "no_safe_plan", "timeout")
PLANNERS = ("funnel", "nominal")
#: The plane's start (its library's funnels start here, at the origin heading +y);
#: a flight starts at :func:`start_state`, which is this for the plane.
START_STATE = (0.0, 0.0, math.pi / 2, 0.0)


def start_state(library: FunnelLibrary) -> np.ndarray:
    """Where a flight starts: the library's first funnel's start, moved to the origin."""
    from funnelkit.models import MODELS

    x = np.array(library.funnels[0].x0[0], dtype=float)
    x[list(MODELS[library.model].position)] = 0.0
    return x


def csv_columns(model) -> tuple[str, ...]:
    """The columns of ``flight.csv`` (and of :attr:`FlightLog.rows`) for a model."""
    names = model.state_names
    heading = () if model.heading_index is None else (f"placement_{names[model.heading_index]}",)
    return (
        "t", *names, *model.input_names, *model.uncertainty.names, *model.disturbance_names,
        "funnel", *(f"placement_{names[i]}" for i in model.position), *heading,
        "funnel_time", "V_over_rho", *(f"{u}_demand" for u in model.input_names),
    )


#: ``V/rho`` above 1 + this counts as outside the funnel.
EXIT_TOL = 1e-9


@dataclass
class FlightLog:
    """Everything a flight produces; filled as it goes, so a crash keeps the record."""

    planner: str
    wind: str
    seed: int
    objective: str
    outcome: str = "running"
    time: float = 0.0
    distance: float = 0.0
    min_clearance: float = math.inf  # to the trees (m)
    min_wall_clearance: float = math.inf  # to the side walls (m; <= 0: left the forest)
    funnel_exits: int = 0
    funnel_exits_fine: int = 0
    max_ratio: float = 0.0
    saturated_steps: int = 0  # control steps at which the demanded input was clipped
    max_abs_input: list = field(default_factory=list)  # per input, the largest |u| demanded
    replans: int = 0
    replan_ms: list = field(default_factory=list)
    funnels_flown: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    flown: list = field(default_factory=list)  # (funnel index, placement, t_start, t_end)
    known: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    fallbacks: int = 0
    improvements: int = 0  # switches to a better plan found by looking again (improve_every_s)
    plans_guaranteed: int = 0  # replans whose plan had a guaranteed next funnel
    warnings: list = field(default_factory=list)
    qps: int = 0
    uncertified: int = 0  # funnels entered that meet a known tree (the nominal planner's gambles)
    columns: tuple = ()  # the names of the entries of each of ``rows`` (csv_columns)


@dataclass
class _Course:
    """What the steps of a flight's loop share: the supervisor's latest decision
    (the plan being flown, its first funnel entered at ``decision.t_start``) and
    the plant's state ``x`` at time ``t`` (s)."""

    decision: Decision
    x: np.ndarray
    t: float = 0.0

    @property
    def tau(self) -> float:
        """The time inside the funnel being flown (s)."""
        return self.t - self.decision.t_start


class Flight:
    """One flight of a library through a forest (see the module docstring)."""

    def __init__(
        self,
        library: FunnelLibrary,
        forest: Forest,
        settings: FlightSettings,
        planner: str = "funnel",
        wind: str = "zero",
        seed: int = 0,
        objective: str | None = None,
        geometry: FunnelGeometry | None = None,
    ):
        """``geometry``: the library's :class:`FunnelGeometry`, when the caller
        flies it more than once (derived here otherwise)."""
        if planner not in PLANNERS:
            raise ValueError(f"unknown planner {planner!r}")
        self.planner_name = planner
        self.library = library
        self.forest = forest
        self.settings = settings
        self.geometry = geometry or FunnelGeometry(library)
        self.model = self.geometry.model
        self.sections = self.geometry.sections
        self.dimension = self.geometry.dimension
        if forest_dimension(forest) != self.dimension:
            check_forest_for_model(forest, self.model)  # one line: the dimensions differ
        self.workspace = Workspace.of(self.model, forest) if self.dimension == 3 else None
        self.contact = BodyContact(self.geometry.body_radius)
        self.checker = self.geometry.checker(settings.collision_check)
        sizes = (np.unique(forest.edge_mask.sum(axis=1)) if len(forest) and self.dimension == 2
                 else [])
        self.checker.prepare(sizes, settings.margin_cap)
        objective = objective or settings.objective
        if planner == "funnel":
            self.planner = FunnelPlanner(
                self.geometry,
                self.checker,
                settings.horizon,
                objective,
                settings.margin_cap,
                settings.look_ahead,
                settings.preview,
                settings.preview_chain,
                shift=settings.shift,
            )
        else:
            self.planner = NominalPlanner(
                self.geometry,
                settings.horizon,
                settings.nominal_clearance_cap_m,
                settings.preview,
                settings.preview_chain,
            )
        self.wind = Wind(
            wind, self.model, seed, settings.wind_correlation_s, settings.wind_bias
        )
        if self.dimension == 2:
            self.sensor = Sensor(forest, settings.sensor_range_m, self.model)
        else:
            self.sensor = Sensor3D(forest, settings.sensor_range_m,
                                   math.radians(settings.sensor_half_angle_deg), self.model)
        self.supervisor = Supervisor.for_settings(self.planner, self.geometry, settings,
                                                  planner == "funnel")
        #: ``on_decision(x, t, known, decision)``, called with each decision of the
        #: supervisor, the state and time it was made at and the obstacles known
        #: then (a replay of the flight through the API listens here).
        self.on_decision = None
        self._known = None
        self.log = FlightLog(planner, wind, seed, objective)
        self.log.columns = csv_columns(self.model)
        self.log.max_abs_input = [0.0] * self.model.n_inputs
        self._current = None
        reach = float(self.sections.reach[: self.sections.count].max())
        if settings.sensor_range_m < reach:
            self.log.warnings.append(
                f"sensor range {settings.sensor_range_m:g} m is shorter than the longest "
                f"funnel reaches ({reach:.1f} m): a tree may meet a funnel before it is sensed"
            )

    # -- planning -------------------------------------------------------------
    def _trees(self):
        """The known obstacles (rebuilt after the sensor found new ones)."""
        if self._known is None:
            if self.dimension == 2:
                self._known = TreeSet.of(self.forest, self.sensor.indices)
            else:
                self._known = ObstacleSet.of(self.forest, self.sensor.indices)
        return self._known

    def _take(self, decision: Decision) -> str | None:
        """Log the supervisor's decision and enter the funnels it entered;
        ``no_safe_plan`` if it stopped."""
        log = self.log
        for replan in decision.replans:
            log.replans += 1
            log.plans_guaranteed += replan.guaranteed
            log.replan_ms.append(1e3 * replan.seconds)
        log.improvements += decision.action == "improve"
        log.fallbacks += decision.action == "fallback"
        for step in decision.entered:
            self._enter(step, decision.t_start)
        return "no_safe_plan" if decision.action == "stop" else None

    # -- the loop ---------------------------------------------------------------
    def run(self) -> FlightLog:
        """Fly until an outcome: each control step, sense and let the supervisor
        keep the plan fit to fly, then fly one control step."""
        log = self.log
        x = start_state(self.library)
        self.sensor.update(x)
        decision = self.supervisor.start(x, self._trees(), 0.0)
        if self.on_decision is not None:
            self.on_decision(x, 0.0, self.sensor.indices, decision)
        if self._take(decision):
            log.outcome = "no_safe_plan"
            return log
        course = _Course(decision, x=x)
        nearby = self._tree_filter()
        while True:
            outcome = self._supervise(course) or self._fly_control_step(course, nearby)
            if outcome:
                log.outcome = outcome
                break
        self._leave(course.t)
        log.known = self.sensor.indices
        log.qps = self.checker.stats.qps
        return log

    def _supervise(self, course: _Course) -> str | None:
        """Sense, and ask the supervisor what to fly from here."""
        changed = bool(self.sensor.update(course.x).size)
        if changed:
            self._known = None
        course.decision = self.supervisor.update(course.x, course.t, self._trees(), changed)
        if self.on_decision is not None:
            self.on_decision(course.x, course.t, self.sensor.indices, course.decision)
        return self._take(course.decision)

    def _fly_control_step(self, course: _Course, nearby) -> str | None:
        """One control step of the plan's first funnel: the controller's input,
        clipped and held while the plant is integrated; the outcome if it ends."""
        s, log = self.settings, self.log
        step = course.decision.first
        funnel = self.library.funnels[step.funnel]
        track = self._track(step)
        x, t, tau = course.x, course.t, course.tau
        ratio, demand, _, _ = track.evaluate(x, tau)
        u = self._saturate(demand)
        log.max_ratio = max(log.max_ratio, ratio)
        log.funnel_exits += ratio > 1.0 + EXIT_TOL
        h = min(1.0 / s.control_rate_hz, funnel.duration - tau)
        n = max(1, math.ceil(h / s.sim_step_s - 1e-9))
        theta = self.wind.theta(t, x, (track, tau))
        self._record(t, x, u, demand, theta, step, tau, ratio)
        # Trees that can set the clearance (or be hit) during this control step.
        close = nearby(self.geometry.positions(x),
                       log.min_clearance + 1.5 * h * self.model.speed_bound(x), x)
        outcome = self._integrate(course, track, tau, tuple(float(v) for v in u), h, n, close)
        log.time = course.t
        return outcome

    def _integrate(self, course: _Course, track, tau, u_hold: tuple, h, n, close):
        """``n`` plant steps of ``h / n`` with the input held; stops at an outcome."""
        log = self.log
        x, t = course.x, course.t
        outcome = None
        for k in range(n):
            theta = self.wind.theta(t, x, (track, tau + k * h / n))
            x_new = self._rk4(x, u_hold, theta, h / n)
            log.distance += float(np.linalg.norm(self.geometry.positions(x_new)
                                                 - self.geometry.positions(x)))
            x = x_new
            t += h / n
            fine = track.evaluate(x, tau + (k + 1) * h / n)[0]
            log.max_ratio = max(log.max_ratio, fine)
            log.funnel_exits_fine += fine > 1.0 + EXIT_TOL
            outcome = self._judge(x, t, close)
            if outcome:
                break
        course.x, course.t = x, t
        return outcome

    # -- plant and bookkeeping ---------------------------------------------------
    def _saturate(self, demand: np.ndarray) -> np.ndarray:
        """The input the plant gets for the controller's ``demand``; logs the clipping."""
        model, log = self.model, self.log
        log.saturated_steps += bool(
            np.any((demand < model.input_min) | (demand > model.input_max))
        )
        log.max_abs_input = [max(a, abs(float(d))) for a, d in zip(log.max_abs_input, demand)]
        return model.saturate(demand)

    def _rk4(self, x, u: tuple, theta, h: float) -> np.ndarray:
        """One RK4 step of the true plant (eq. 9), input ``u`` (already saturated)
        and disturbance held."""
        f = self.model.dynamics
        x = [float(v) for v in x]
        return np.array(rk4_step(lambda y, _stage: f(y, u, theta, ops=math), x, h))

    def _tree_filter(self):
        """``nearby(position, radius)``: the trees whose bounding disc is within
        ``radius``, from the forest's grid, so the cost grows with the trees near the
        plane.  An infinite radius (no clearance measured yet) is cut to the nearest
        tree's bound plus twice a control step's travel: a tree farther than that
        can neither be the nearest during the step nor be hit."""
        grid = self.forest.grid
        rate = self.settings.control_rate_hz
        if self.dimension == 3:
            forest = self.forest

            def nearby3(position, radius, x):
                if not len(forest):
                    return np.zeros(0, dtype=int)
                if not math.isfinite(radius):
                    far = np.linalg.norm(forest.centers - position, axis=1) + forest.radii
                    radius = float(far.min()) + 2.0 * 1.5 * self.model.speed_bound(x) / rate
                return forest.within(position, radius + self.geometry.body_radius)

            return nearby3

        def nearby(position, radius, x):
            if not math.isfinite(radius):
                speed = self.model.speed_bound(x)
                radius = grid.nearest_bound(position) + 2.0 * 1.5 * speed / rate
            return grid.within(position, radius)

        return nearby

    def _judge(self, x, t, close):
        if self.dimension == 3:
            return self._judge_ball(x, t, close)
        log = self.log
        position = self.geometry.positions(x)
        for i in close:
            d = float(distance_to_polygon(self.forest.obstacles[i], position))
            log.min_clearance = min(log.min_clearance, d)
            if d <= 0.0:
                return "collision"
        forest = self.forest
        lo, hi = forest.lateral_bounds()  # Forest.wall_distance, at plant-step speed
        across = float(position[forest.lateral_axis])
        wall = min(across - lo, hi - across)
        log.min_wall_clearance = min(log.min_wall_clearance, wall)
        if wall <= 0.0:
            return "left_forest"
        # The flight starts on the start edge: behind it, not on it, is outside.
        if position[forest.progress_axis] < forest.progress_bounds()[0]:
            return "left_forest"
        if position[forest.progress_axis] >= forest.goal:
            return "goal"
        if t >= self.settings.max_time_s - TIME_TOL:
            return "timeout"
        return None

    def _judge_ball(self, x, t, close):
        """The body ball against the obstacles near it and the workspace's walls
        (floor, ceiling, sides and start edge): touching any is a collision."""
        log, ws = self.log, self.workspace
        position = ws.positions(x)
        for i in close:
            gap = self.contact.clearance(self.forest.obstacles[i], position)
            log.min_clearance = min(log.min_clearance, gap)
            if gap <= 0.0:
                return "collision"
        wall = float(ws.wall_distance(position)) - ws.body_radius
        log.min_wall_clearance = min(log.min_wall_clearance, wall)
        if wall <= 0.0:
            return "collision"
        if ws.reached_goal(position):
            return "goal"
        if t >= self.settings.max_time_s - TIME_TOL:
            return "timeout"
        return None

    def _track(self, step: PlanStep) -> PlacedTrack:
        if self._current is None or self._current[0] is not step:
            self._current = (step, self.geometry.track(step.funnel, step.placement))
        return self._current[1]

    def _enter(self, step: PlanStep, t: float):
        self._leave(t)
        self.log.funnels_flown.append(self.library.funnels[step.funnel].name)
        self.log.flown.append([step.funnel, step.placement, t, None])
        if isinstance(self.planner, NominalPlanner):
            # What ignoring uncertainty costs: is the funnel about to be flown
            # (exactly where it is flown) certified clear of the known trees and walls?
            placed = PlacedFunnel(step.funnel, step.placement)
            self.log.uncertified += not self.checker.check([placed], self._trees())[0].clear

    def _leave(self, t: float):
        if self.log.flown and self.log.flown[-1][3] is None:
            self.log.flown[-1][3] = t

    def _record(self, t, x, u, demand, theta, step, tau, ratio):
        # The funnel's start pose in the world: the placement's position, and the
        # start's heading turned by the placement.
        p = step.placement
        heading = self.model.heading_index
        turned = () if heading is None else (self.sections.start[step.funnel][heading] + p.turn,)
        pose = (*p.position, *turned)
        self.log.rows.append(
            (
                t,
                *map(float, x),
                *map(float, u),
                *map(float, theta),
                self.library.funnels[step.funnel].name,
                *map(float, pose),
                tau,
                ratio,
                *map(float, demand),
            )
        )
