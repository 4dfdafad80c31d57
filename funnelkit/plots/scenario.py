"""Scenario figures (the paper's Figures 4 and 5): one panel per flight of a
scenario, all through the same forest, marked trees outlined in red, the
forest's walls hatched, the funnels flown shaded (x-y shadow) and the true
path drawn."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from funnelkit.plots.common import WALL_BAND_M, WALL_COLOR, draw_walls, save_figure
from funnelkit.plots.flight import funnel_shadows

DPI = 130
TREE_COLOR = "0.3"
MARK_COLOR = "tab:red"
FUNNEL_COLOR = "tab:blue"
FUNNEL_ALPHA = 0.12
PATH_COLOR = "black"
#: Narrowest figure (inches): room for the title and legend.
MIN_WIDTH_IN = 7.5
#: Margin (m) around a path that leaves the corridor.
WINDOW_PAD_M = 1.0
OUTCOME_COLORS = {"goal": "tab:green", "collision": "tab:red", "left_forest": "tab:brown",
                  "no_safe_plan": "tab:orange", "timeout": "tab:purple", "error": "magenta"}


def _panel(ax, library, forest, log, marked, title, window):
    others = [v for i, v in enumerate(forest.obstacles) if i not in marked]
    if others:
        ax.add_collection(PolyCollection(others, facecolors=TREE_COLOR, edgecolors="black",
                                         linewidths=0.5))
    if marked:
        ax.add_collection(PolyCollection([forest.obstacles[i] for i in marked],
                                         facecolors=TREE_COLOR, edgecolors=MARK_COLOR,
                                         linewidths=2.0, hatch="xx"))
    shadows = funnel_shadows(library, log.flown)
    if shadows:
        ax.add_collection(PolyCollection(shadows, facecolors=FUNNEL_COLOR, edgecolors="none",
                                         alpha=FUNNEL_ALPHA))
    path = [row[1:3] for row in log.rows]
    if path:
        xs, ys = zip(*path)
        ax.plot(xs, ys, color=PATH_COLOR, linewidth=1.0)
        ax.plot(xs[-1], ys[-1], marker="o", color=OUTCOME_COLORS.get(log.outcome, "k"))
    ax.plot(0.0, 0.0, marker="^", color="black")
    ax.axhline(forest.goal_y, color="tab:green", linestyle="--", linewidth=1.0)
    xmin, xmax, ymin, ymax = window
    draw_walls(ax, forest, (ymin, ymax))
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_title(title, fontsize=8)


def plot_scenario(path, library, flown, titles: dict, window=None, suptitle: str = "") -> Path:
    """Draw every flight of a :class:`funnelkit.online.experiment.scenario.FlownScenario` side
    by side; ``titles`` maps a flight label to its panel title."""
    scenario = flown.scenario
    forest = scenario.forest
    labels = [f.label for f in scenario.flights]
    if window is None:  # the corridor and its walls, widened to every path flown
        xmin, xmax, ymin, ymax = forest.bounds
        xmin, xmax = xmin - WALL_BAND_M, xmax + WALL_BAND_M
        for log in flown.logs.values():
            xs = [row[1] for row in log.rows]
            if xs:
                xmin, xmax = min(xmin, min(xs) - WINDOW_PAD_M), max(xmax, max(xs) + WINDOW_PAD_M)
        window = (xmin, xmax, min(ymin, -2.0), max(ymax, forest.goal_y) + 2.0)
    width = (window[1] - window[0]) / (window[3] - window[2])
    inches = max(MIN_WIDTH_IN, max(2.2, 5.2 * width) * len(labels) + 0.6)
    fig = Figure(figsize=(inches, 5.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(labels), squeeze=False, sharey=True)[0]
    marked = set(scenario.marked)
    for ax, label in zip(axes, labels):
        _panel(ax, library, forest, flown.logs[label], marked, titles.get(label, label), window)
    axes[0].set_ylabel("y (m)")
    handles = [
        Patch(facecolor=TREE_COLOR, edgecolor="black", label="tree"),
        Patch(facecolor=FUNNEL_COLOR, alpha=0.4, label="funnels flown (x-y shadow)"),
        Line2D([], [], color=PATH_COLOR, label="true path"),
        Patch(facecolor="none", edgecolor=WALL_COLOR, hatch="///", label="wall"),
    ]
    if marked:
        handles.insert(1, Patch(facecolor=TREE_COLOR, edgecolor=MARK_COLOR, hatch="xx",
                                label="marked tree"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return save_figure(fig, path)
