"""A flight in a 3-D forest: the top view (x-y), the side view (x-z) and a 3-D
view, with the obstacles (the sensed ones filled), the funnels flown (their
position shadows' outlines in the two planes) and the true path."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from scipy.spatial import ConvexHull

from funnelkit.library.types import FunnelLibrary
from funnelkit.plots.common import save_figure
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

AXIS_NAMES = "xyz"


def _outline(vertices: np.ndarray, axes) -> np.ndarray:
    """The outline of a polytope's shadow on the plane of ``axes``."""
    points = vertices[:, list(axes)]
    return points[ConvexHull(points).vertices]


def funnel_outlines(library: FunnelLibrary, flown, axes) -> list[np.ndarray]:
    """World outlines, on the plane of position ``axes``, of every flown funnel's
    position shadow at the samples it was flown through."""
    out = []
    for index, placement, t_start, t_end in flown:
        funnel = library.funnels[index]
        stop = funnel.duration if t_end is None else t_end - t_start
        d = placement.dimension
        for k in np.flatnonzero(funnel.t - funnel.t[0] <= stop + 1e-9):
            own = sample_outline(funnel, k, tuple(axes), 36)
            start = np.asarray(placement.start)[list(axes)]
            world = np.asarray(placement.position)[list(axes)]
            out.append(own - start + world if d == 3 else placement.to_world(own))
    return out


def plot_flight3d(path, library: FunnelLibrary, forest, log, title: str = "") -> None:
    """Draw a 3-D flight (a ``FlightLog``) to ``path`` (PNG): top, side and 3-D views."""
    known = np.zeros(len(forest), dtype=bool)
    known[np.asarray(log.known, dtype=int)] = True
    rows = np.array([r[1:4] for r in log.rows], dtype=float).reshape(-1, 3)
    lo, hi = np.array(forest.bounds[0::2]), np.array(forest.bounds[1::2])
    fig = Figure(figsize=(12.0, 8.0), dpi=DPI)
    FigureCanvasAgg(fig)
    for slot, axes in ((1, (0, 1)), (3, (0, 2))):
        ax = fig.add_subplot(2, 2, slot)
        for known_one, style in ((False, dict(facecolors="none", edgecolors=UNKNOWN_COLOR)),
                                 (True, dict(facecolors=KNOWN_COLOR, edgecolors="black"))):
            polys = [_outline(forest.obstacles[i].vertices, axes)
                     for i in np.flatnonzero(known == known_one)]
            ax.add_collection(PolyCollection(polys, linewidths=0.6, alpha=0.8, **style))
        ax.add_collection(PolyCollection(funnel_outlines(library, log.flown, axes),
                                         facecolors=FUNNEL_COLOR, edgecolors="none",
                                         alpha=FUNNEL_ALPHA))
        if len(rows):
            ax.plot(rows[:, axes[0]], rows[:, axes[1]], color=PATH_COLOR, linewidth=1.2)
            ax.plot(rows[-1, axes[0]], rows[-1, axes[1]], marker="o",
                    color=OUTCOME_COLORS.get(log.outcome, "k"))
        ax.axvline(forest.goal, color="tab:green", linestyle="--", linewidth=1.0)
        ax.set_xlim(lo[axes[0]], hi[axes[0]])
        ax.set_ylim(lo[axes[1]], hi[axes[1]])
        ax.set_aspect("equal")
        ax.set_xlabel(f"{AXIS_NAMES[axes[0]]} (m)")
        ax.set_ylabel(f"{AXIS_NAMES[axes[1]]} (m)")
        ax.set_title("top view" if axes == (0, 1) else "side view", fontsize=9)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    for i, obstacle in enumerate(forest.obstacles):
        v = obstacle.vertices
        faces = [v[s] for s in ConvexHull(v).simplices]
        ax3.add_collection3d(Poly3DCollection(
            faces, facecolors=KNOWN_COLOR if known[i] else UNKNOWN_COLOR,
            alpha=0.5 if known[i] else 0.15, edgecolors="none"))
    if len(rows):
        ax3.plot(rows[:, 0], rows[:, 1], rows[:, 2], color=PATH_COLOR, linewidth=1.5)
    ax3.set_xlim(lo[0], hi[0])
    ax3.set_ylim(lo[1], hi[1])
    ax3.set_zlim(lo[2], hi[2])
    ax3.set_box_aspect(tuple(hi - lo))
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    fig.suptitle(title or f"{log.planner} planner, wind {log.wind}: {log.outcome}", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.98, top=0.93, bottom=0.06, wspace=0.1)
    save_figure(fig, path)
