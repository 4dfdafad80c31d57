"""Algorithm 1's supervisor: which funnel to fly now, and when to replan.

``funnelkit fly`` (:class:`~funnelkit.online.simulation.simulate.Flight`) and
the Python API (:class:`funnelkit.api.Supervisor`) both run this object, so a
program that feeds it the states and the known obstacles a flight saw gets the
flight's own decisions.  It owns no plant, sensor or clock: the caller passes
the state ``x``, the time ``t`` (s) and the known obstacles at every control
step and flies the first funnel of :attr:`Decision.steps`.

Each control step (:meth:`Supervisor.update`):

1. *new obstacles*: if the known obstacles changed and make the plan collide
   (checked from the sample interval being flown on), replan.  If nothing is
   acceptable, keep flying the current funnel if its remaining part is clear,
   else stop with ``no_safe_plan``.
2. *a better plan*: otherwise, while the plan is short of the best this
   planner can return (guaranteed, full depth), look again every
   ``improve_every_s`` and switch only to a better plan.
3. *end of a funnel*: replan from the actual state; if nothing is acceptable,
   fall back to the plan's next funnel, placed for the actual state, passing
   the inlet test and checked exactly there; else ``no_safe_plan``.

A funnel that was not checked at the placement it is flown at is never
entered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.online.planning.planner import PlanStep

#: A funnel ends when its internal time is this close to its duration (s).
TIME_TOL = 1e-9
#: What a decision says about the plan being flown.
#: ``guaranteed``: a certified next funnel waits wherever the current one ends;
#: ``nominal_look_ahead``: later funnels are clear at their nominal poses only;
#: ``first_funnel_only``: the funnel flown is certified, nothing after it is;
#: ``no_safe_plan``: no funnel may be flown on (the robot must stop).
STATUSES = ("guaranteed", "nominal_look_ahead", "first_funnel_only", "no_safe_plan")
#: What a decision did: ``start`` (the first plan), ``keep`` (fly on),
#: ``replan`` (new obstacles met the plan, a new plan), ``truncate`` (new
#: obstacles, no plan, the current funnel's rest is clear), ``improve`` (a
#: better plan), ``next_plan`` (a new plan at a funnel's end), ``fallback``
#: (the plan's next funnel, re-checked at the actual pose), ``stop``.
ACTIONS = ("start", "keep", "replan", "truncate", "improve", "next_plan", "fallback", "stop")


@dataclass(frozen=True)
class Replan:
    """One call of the planner: was its plan guaranteed, and its wall time (s)."""

    found: bool
    guaranteed: bool
    seconds: float


@dataclass(frozen=True)
class Decision:
    """The supervisor's answer at one control step: the plan to fly (``steps``,
    its first funnel entered at ``t_start``), its ``status`` (STATUSES), the
    ``action`` taken (ACTIONS), the planner calls it made (``replans``) and the
    funnels entered at this step (``entered``, each to be flown from now)."""

    status: str
    action: str
    steps: tuple[PlanStep, ...]
    t_start: float
    replans: tuple[Replan, ...] = ()
    entered: tuple[PlanStep, ...] = ()

    @property
    def first(self) -> PlanStep | None:
        """The funnel to fly now (None after ``no_safe_plan``)."""
        return self.steps[0] if self.steps else None


def _quality(plan) -> tuple[bool, int]:
    """How far a plan reaches: guaranteed next funnel, and its clear depth."""
    return (bool(plan.guaranteed), int(plan.depth))


def current_interval(times: np.ndarray, tau: float) -> int:
    """The sample interval of a funnel with sample ``times`` holding its time ``tau``."""
    last = len(times) - 2
    return int(np.clip(np.searchsorted(times, tau, side="right") - 1, 0, last))


class Supervisor:
    """Algorithm 1 around a planner (see the module docstring).

    ``planner``: a :class:`~funnelkit.online.planning.planner.FunnelPlanner` or
    :class:`~funnelkit.online.planning.nominal.NominalPlanner` (``replan(x,
    obstacles)`` and ``check_plan(steps, obstacles, interval)``);
    ``geometry``: the library's ``FunnelGeometry`` (inlet test and placement of
    a fallback); ``improve_every_s``: how often to look for a better plan (0:
    never); ``best``: the best quality the planner can return, ``(guaranteed,
    depth)``.
    """

    def __init__(self, planner, geometry, improve_every_s: float, best: tuple[bool, int]):
        self.planner = planner
        self.geometry = geometry
        self.funnels = geometry.library.funnels
        self.improve_every_s = float(improve_every_s)
        self.best = (bool(best[0]), int(best[1]))
        self.steps: list[PlanStep] = []
        self.t_start = 0.0
        self.quality = (False, 0)
        self.last_try = 0.0
        self._replans: list[Replan] = []
        self._entered: list[PlanStep] = []

    @classmethod
    def for_settings(cls, planner, geometry, settings, guarantees: bool) -> Supervisor:
        """The supervisor ``fly`` runs with ``settings`` (a FlightSettings);
        ``guarantees``: the planner is the funnel planner (the nominal one never
        returns a guaranteed plan)."""
        can_guarantee = guarantees and settings.look_ahead != "nominal" and settings.horizon > 1
        best = (can_guarantee, settings.horizon + settings.preview)
        return cls(planner, geometry, settings.improve_every_s, best)

    # -- the answers ---------------------------------------------------------------
    def _status(self) -> str:
        if not self.steps:
            return "no_safe_plan"
        if self.quality[0]:
            return "guaranteed"
        return "nominal_look_ahead" if len(self.steps) > 1 else "first_funnel_only"

    def _decision(self, action: str) -> Decision:
        if action == "stop":
            self.steps = []
        decision = Decision(self._status(), action, tuple(self.steps), self.t_start,
                            tuple(self._replans), tuple(self._entered))
        self._replans, self._entered = [], []
        return decision

    def _replan(self, x, obstacles, t: float):
        result = self.planner.replan(x, obstacles)
        plan = result.plan
        self._replans.append(Replan(plan is not None, bool(plan is not None and plan.guaranteed),
                                    float(result.seconds)))
        self.last_try = t
        return plan

    def _switch(self, steps, t: float, quality: tuple[bool, int]) -> None:
        self.steps, self.t_start, self.quality = list(steps), t, quality
        self._entered.append(self.steps[0])

    # -- Algorithm 1 ---------------------------------------------------------------
    def start(self, x, obstacles, t: float = 0.0) -> Decision:
        """The first plan from state ``x`` (its first funnel entered at ``t``)."""
        self.steps, self.last_try = [], t
        plan = self._replan(x, obstacles, t)
        if plan is None:
            return self._decision("stop")
        self._switch(plan.steps, t, _quality(plan))
        return self._decision("start")

    def update(self, x, t: float, obstacles, changed: bool) -> Decision:
        """One control step at state ``x``, time ``t``: ``obstacles`` are the
        known obstacles, ``changed`` whether they changed since the last step."""
        if not self.steps:
            raise RuntimeError("Supervisor.update before a successful start")
        funnel = self.funnels[self.steps[0].funnel]
        action = self._react_to_new_obstacles(x, t, obstacles, changed, funnel)
        if action == "stop":
            return self._decision(action)
        if action is None:
            action = self._try_a_better_plan(x, t, obstacles, funnel)
        if t - self.t_start >= funnel.duration - TIME_TOL:
            action = self._at_funnel_end(x, t, obstacles)
        return self._decision(action or "keep")

    def _react_to_new_obstacles(self, x, t, obstacles, changed: bool, funnel) -> str | None:
        """Replan if the changed obstacles make the plan collide; keep the current
        funnel if nothing is acceptable but its rest is clear."""
        if not changed:
            return None
        interval = current_interval(funnel.t, t - self.t_start)
        clear = self.planner.check_plan(self.steps, obstacles, interval)
        if all(clear):
            return None
        plan = self._replan(x, obstacles, t)
        if plan is not None:
            self._switch(plan.steps, t, _quality(plan))
            return "replan"
        if clear[0]:
            self.steps, self.quality = self.steps[:1], (False, 1)
            return "truncate"
        return "stop"

    def _try_a_better_plan(self, x, t, obstacles, funnel) -> str | None:
        """The plan is short of the best: look again every ``improve_every_s``, and
        switch only to a better plan."""
        if not (
            self.improve_every_s > 0
            and self.quality < self.best
            and t - self.last_try >= self.improve_every_s - TIME_TOL
            and t - self.t_start < funnel.duration - TIME_TOL
        ):
            return None
        plan = self._replan(x, obstacles, t)
        if plan is not None and _quality(plan) > self.quality:
            self._switch(plan.steps, t, _quality(plan))
            return "improve"
        return None

    def _at_funnel_end(self, x, t, obstacles) -> str:
        """Replan from the actual state; else the plan's next funnel, checked where
        it is placed; else stop."""
        plan = self._replan(x, obstacles, t)
        if plan is not None:
            self._switch(plan.steps, t, _quality(plan))
            return "next_plan"
        nxt = (self._fallback(x, self.steps[1], self.steps[0], obstacles)
               if len(self.steps) > 1 else None)
        if nxt is None:
            return "stop"
        self._switch([nxt], t, (False, 1))
        return "fallback"

    def _fallback(self, x, step: PlanStep, previous: PlanStep, obstacles) -> PlanStep | None:
        """The planned next funnel, placed for the actual state and checked exactly
        (``shift-xyz-yaw``: turned by ``previous``'s nominal end yaw, the placement
        the composability relation certifies)."""
        g = self.geometry
        if g.yaw:
            if g.inlet_after(previous.placement, previous.funnel, step.funnel, x) > 1.0:
                return None
            exact = PlanStep(step.funnel, g.place_after(previous.placement, previous.funnel,
                                                        step.funnel, x))
        elif not g.admits(x)[step.funnel]:
            return None
        else:
            exact = PlanStep(step.funnel, g.place(step.funnel, x))
        if not self.planner.check_plan([exact], obstacles)[0]:
            return None
        return exact
