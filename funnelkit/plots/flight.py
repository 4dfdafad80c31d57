"""A flight like the paper's Figure 4: the trees (the ones the sensor saw
filled), the forest's walls, the funnels flown projected onto x-y (the part
actually flown), and the true path."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from funnelkit.library.types import FunnelLibrary
from funnelkit.plots.common import WALL_BAND_M, WALL_COLOR, draw_walls, save_figure
from funnelkit.plots.flight_style import (
    DPI,
    FUNNEL_ALPHA,
    FUNNEL_COLOR,
    KNOWN_COLOR,
    OUTCOME_COLORS,
    PATH_COLOR,
    UNKNOWN_COLOR,
)
from funnelkit.plots.library import sample_outline


def funnel_shadows(library: FunnelLibrary, flown) -> list[np.ndarray]:
    """World x-y outlines of every flown funnel at the samples it was flown through.

    ``flown``: ``(funnel index, placement, t_start, t_end)`` per funnel entered.
    """
    outlines = []
    for index, placement, t_start, t_end in flown:
        funnel = library.funnels[index]
        stop = funnel.duration if t_end is None else t_end - t_start
        for k in np.flatnonzero(funnel.t - funnel.t[0] <= stop + 1e-9):
            own = sample_outline(funnel, k, (0, 1), 48)
            outlines.append(placement.to_world(own))
    return outlines


def plot_flight(path, library: FunnelLibrary, forest, log, title: str = "") -> None:
    """Draw a flight (a :class:`funnelkit.online.simulation.simulate.FlightLog`) to ``path`` (PNG).

    The picture is the position plane of the library's model (the plane's x-y,
    the quadrotor's x-z), with the progress axis up for the plane and to the
    right for the quadrotor."""
    if getattr(forest, "dimension", 2) == 3:
        from funnelkit.plots.flight3d import plot_flight3d

        return plot_flight3d(path, library, forest, log, title)
    from funnelkit.models import MODELS

    model = MODELS[library.model]
    tall = forest.progress_axis == 1
    fig = Figure(figsize=(6.4, 9.0) if tall else (11.0, 4.6), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    known = np.zeros(len(forest), dtype=bool)
    known[np.asarray(log.known, dtype=int)] = True
    rows = np.array([r[1:3] for r in log.rows], dtype=float).reshape(-1, 2)
    box, y_range = _view(forest, rows)
    if len(forest):
        _draw_trees(ax, forest, known, box)
    shadows = funnel_shadows(library, log.flown)
    if shadows:
        ax.add_collection(
            PolyCollection(shadows, facecolors=FUNNEL_COLOR, edgecolors="none", alpha=FUNNEL_ALPHA)
        )
    if len(rows):
        ax.plot(rows[:, 0], rows[:, 1], color=PATH_COLOR, linewidth=1.2)
        ax.plot(rows[-1, 0], rows[-1, 1], marker="o", color=OUTCOME_COLORS.get(log.outcome, "k"))
    goal = dict(color="tab:green", linestyle="--", linewidth=1.0)
    ax.axhline(forest.goal, **goal) if tall else ax.axvline(forest.goal, **goal)
    draw_walls(ax, forest, y_range)
    ax.plot(0.0, 0.0, marker="^" if tall else ">", color="black")
    ax.set_xlim(*box[0])
    ax.set_ylim(*box[1])
    ax.set_aspect("equal")
    x_label, y_label = model.position_labels
    ax.set_xlabel(x_label.replace("[m]", "(m)"))
    ax.set_ylabel(y_label.replace("[m]", "(m)"))
    ax.set_title(title or f"{log.planner} planner, wind {log.wind}: {log.outcome}", fontsize=10)
    _draw_legend(fig, tall)
    if tall:
        fig.subplots_adjust(left=0.1, right=0.66, top=0.95, bottom=0.06)
    else:
        fig.subplots_adjust(left=0.07, right=0.98, top=0.92, bottom=0.3)
    save_figure(fig, path)


def _view(forest, rows: np.ndarray):
    """``(box, progress range)``: the picture's x and y ranges (the walls and a band
    beyond, widened to show all of the path ``rows``), and the progress axis's."""
    along, across = forest.progress_axis, forest.lateral_axis
    lo, hi = forest.lateral_bounds()
    lo, hi = lo - WALL_BAND_M, hi + WALL_BAND_M
    if len(rows):
        lo, hi = min(lo, rows[:, across].min() - 2.0), max(hi, rows[:, across].max() + 2.0)
    start, end = forest.progress_bounds()
    y_range = (min(start, -2.0), max(end, forest.goal) + 2.0)
    box = [None, None]
    box[across], box[along] = (lo, hi), y_range
    return box, y_range


def _draw_trees(ax, forest, known: np.ndarray, box) -> None:
    """The trees in view (a forest file may hold many more): the sensed ones filled."""
    c, r = forest.centers, forest.radii
    shown = ((c[:, 0] + r >= box[0][0]) & (c[:, 0] - r <= box[0][1])
             & (c[:, 1] + r >= box[1][0]) & (c[:, 1] - r <= box[1][1]))
    ax.add_collection(
        PolyCollection(
            [forest.obstacles[i] for i in np.flatnonzero(shown & ~known)],
            facecolors="none",
            edgecolors=UNKNOWN_COLOR,
            linewidths=0.8,
        )
    )
    ax.add_collection(
        PolyCollection(
            [forest.obstacles[i] for i in np.flatnonzero(shown & known)],
            facecolors=KNOWN_COLOR,
            edgecolors="black",
            linewidths=0.6,
        )
    )


def _draw_legend(fig, tall: bool) -> None:
    fig.legend(
        handles=[
            Patch(facecolor=KNOWN_COLOR, edgecolor="black", label="sensed tree"),
            Patch(facecolor="none", edgecolor=UNKNOWN_COLOR, label="unsensed tree"),
            Patch(facecolor=FUNNEL_COLOR, alpha=0.4, label="funnels flown (position shadow)"),
            Line2D([], [], color=PATH_COLOR, label="true path"),
            Line2D([], [], color="tab:green", linestyle="--", label="goal line"),
            Patch(facecolor="none", edgecolor=WALL_COLOR, hatch="///", label="wall"),
        ],
        loc="center right" if tall else "lower center",
        ncol=1 if tall else 3,
        fontsize=8,
        framealpha=0.9,
    )
