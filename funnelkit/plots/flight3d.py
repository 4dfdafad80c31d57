"""A flight in a 3-D forest: the top view (x-y), the side view (x-z) and a 3-D
view, with the obstacles as polytopes (the sensed ones filled), the forest's
walls (its box), the goal region, the funnels flown (their position shadows,
placed as flown) and the true path.

The views are the model's (:func:`~funnelkit.plots.views.position_views`); a
funnel's position shadow at a sample is the ellipsoid ``{p : (p - c)' M^-1 (p -
c) <= 1}`` with ``M = rho (S^-1)[pos, pos]``, moved to the world by the
placement's rigid motion (``M -> R M R'``), and its outline in a view is that
ellipsoid's projection.  :mod:`funnelkit.plots.animation` draws the same
pieces frame by frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from scipy.spatial import ConvexHull

from funnelkit.library.types import FunnelLibrary
from funnelkit.plots.common import WALL_COLOR, save_figure
from funnelkit.plots.flight_style import (
    DPI,
    FUNNEL_ALPHA,
    FUNNEL_COLOR,
    KNOWN_COLOR,
    OUTCOME_COLORS,
    PATH_COLOR,
    UNKNOWN_COLOR,
)
from funnelkit.plots.views import View, position_views

GOAL_COLOR = "tab:green"
GOAL_ALPHA = 0.08
#: How far (m) the pictures show the goal region past the goal plane when the
#: forest's box ends there.
GOAL_BAND_M = 2.0
BODY_ALPHA = 0.07
#: The 3-D view: elevation and azimuth (degrees), and zoom.
VIEW_3D = (30.0, -65.0)
ZOOM_3D = 1.25
#: Boundary points of a shadow's outline in a view, and of an ellipsoid's mesh.
OUTLINE_POINTS = 36
MESH_POINTS = 10
#: At most this many shadow ellipsoids in the 3-D view (evenly spread over the flight).
MAX_ELLIPSOIDS_3D = 120
#: A sample counts as flown if it is at most this far (s) past the funnel's end.
TIME_TOL = 1e-9


@dataclass(frozen=True)
class Shadow:
    """A funnel's position shadow at one sample, in the world: ``center (d,)``
    and ``M (d, d)``, the ellipsoid ``{p : (p - center)' M^-1 (p - center) <= 1}``;
    ``time``, the flight's time (s) of that sample; ``flown``, its index in
    ``FlightLog.flown``."""

    center: np.ndarray
    M: np.ndarray
    time: float
    flown: int

    def outline(self, axes, n: int = OUTLINE_POINTS, grow: float = 0.0) -> np.ndarray:
        """The boundary ``(n, 2)``, counter-clockwise, of the projection onto position
        ``axes``, grown by a disc of radius ``grow`` (m): the point of the sum that
        is extreme in direction ``d`` is ``c + M d / sqrt(d' M d) + grow d``."""
        index = list(axes)
        angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        return self._boundary(index, np.stack([np.cos(angle), np.sin(angle)], axis=1), grow)

    def mesh(self, n: int = MESH_POINTS, grow: float = 0.0):
        """The surface of the ellipsoid grown by a ball of radius ``grow`` (m), as
        three ``(n, n)`` grids (3-D only)."""
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
        sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
        points = self._boundary([0, 1, 2], sphere.reshape(-1, 3), grow).reshape(n, n, 3)
        return points[..., 0], points[..., 1], points[..., 2]

    def _boundary(self, index, directions: np.ndarray, grow: float) -> np.ndarray:
        """The support points of the shadow on ``index`` grown by ``grow``, one per
        unit direction (rows of ``directions``)."""
        M = _symmetric(self.M[np.ix_(index, index)])
        Md = directions @ M
        scale = np.sqrt(np.maximum(np.einsum("ij,ij->i", Md, directions), 1e-300))
        return self.center[index] + Md / scale[:, None] + grow * directions


def _symmetric(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def flown_shadows(library: FunnelLibrary, flown, position) -> list[Shadow]:
    """The shadows of every flown funnel at the samples it was flown through.

    ``flown``: ``(funnel index, placement, t_start, t_end)`` per funnel entered
    (``FlightLog.flown``; ``t_end`` None for the one flown at the end);
    ``position``: the model's position state indices."""
    index = list(position)
    out = []
    for k, (funnel_index, placement, t_start, t_end) in enumerate(flown):
        funnel = library.funnels[funnel_index]
        stop = funnel.duration if t_end is None else t_end - t_start
        R = np.asarray(placement.to_world_rotation, dtype=float)
        W = funnel.derived.shadow(index)
        for i in np.flatnonzero(funnel.t - funnel.t[0] <= stop + TIME_TOL):
            M = W[i]
            center = placement.to_world(funnel.x0[i][index])
            out.append(Shadow(center, R @ M @ R.T, t_start + funnel.t[i] - funnel.t[0], k))
    return out


def known_mask(forest, known) -> np.ndarray:
    mask = np.zeros(len(forest), dtype=bool)
    mask[np.asarray(known, dtype=int)] = True
    return mask


def positions_of(log, position) -> np.ndarray:
    """The flown positions ``(N, d)`` from the log's rows (``t``, then the state),
    the numbers ``flight.csv`` holds."""
    columns = [1 + i for i in position]
    return np.array([[r[c] for c in columns] for r in log.rows], dtype=float).reshape(
        -1, len(columns))


def polytope_outline(vertices: np.ndarray, axes) -> np.ndarray:
    """The outline of a polytope's shadow on the plane of ``axes``."""
    points = vertices[:, list(axes)]
    return points[ConvexHull(points).vertices]


def _bounds(forest) -> tuple[np.ndarray, np.ndarray]:
    return np.array(forest.bounds[0::2], dtype=float), np.array(forest.bounds[1::2], dtype=float)


def draw_world_2d(ax, forest, known: np.ndarray | None, view: View) -> None:
    """One plane of the world: the obstacles' outlines (sensed filled; ``known``
    None: none drawn), the box's walls and the goal region beyond the goal plane."""
    a, b = view.axes
    for known_one, style in ((False, dict(facecolors="none", edgecolors=UNKNOWN_COLOR)),
                             (True, dict(facecolors=KNOWN_COLOR, edgecolors="black"))):
        if known is None:
            break
        polys = [polytope_outline(forest.obstacles[i].vertices, view.axes)
                 for i in np.flatnonzero(known == known_one)]
        ax.add_collection(PolyCollection(polys, linewidths=0.6, alpha=0.8, **style))
    lo, hi = _bounds(forest)
    p = forest.progress_axis
    for axis, other in ((a, b), (b, a)):  # the walls: every side but the far end
        for value in (lo[axis],) if axis == p else (lo[axis], hi[axis]):
            line = np.array([[value, lo[other]], [value, hi[other]]])
            ax.plot(*(line.T if axis == a else line[:, ::-1].T), color=WALL_COLOR,
                    linewidth=1.6)
    far = max(hi[p], forest.goal + GOAL_BAND_M)
    goal = dict(color=GOAL_COLOR, linestyle="--", linewidth=1.0)
    if a == p:
        ax.axvspan(forest.goal, far, color=GOAL_COLOR, alpha=GOAL_ALPHA, linewidth=0)
        ax.axvline(forest.goal, **goal)
    elif b == p:
        ax.axhspan(forest.goal, far, color=GOAL_COLOR, alpha=GOAL_ALPHA, linewidth=0)
        ax.axhline(forest.goal, **goal)
    margin = 0.5
    ax.set_xlim(lo[a] - margin, (far if a == p else hi[a]) + margin)
    ax.set_ylim(lo[b] - margin, (far if b == p else hi[b]) + margin)
    ax.set_aspect("equal")
    ax.set_xlabel(view.labels[0])
    ax.set_ylabel(view.labels[1])


def draw_world_3d(ax, forest, known: np.ndarray) -> None:
    """The world in 3-D: the obstacles as polytopes (their hull's faces), the
    box's edges and the goal plane."""
    for i, obstacle in enumerate(forest.obstacles):
        v = obstacle.vertices
        faces = [v[s] for s in ConvexHull(v).simplices]
        ax.add_collection3d(Poly3DCollection(
            faces, facecolors=KNOWN_COLOR if known[i] else UNKNOWN_COLOR,
            alpha=0.5 if known[i] else 0.15, edgecolors="none"))
    lo, hi = _bounds(forest)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8)
             if np.count_nonzero(corners[i] != corners[j]) == 1]
    ax.add_collection3d(Line3DCollection([corners[[i, j]] for i, j in edges],
                                         colors=WALL_COLOR, linewidths=0.8))
    p = forest.progress_axis
    others = [k for k in range(3) if k != p]
    plane = np.zeros((4, 3))
    plane[:, p] = forest.goal
    plane[:, others[0]] = [lo[others[0]], hi[others[0]], hi[others[0]], lo[others[0]]]
    plane[:, others[1]] = [lo[others[1]], lo[others[1]], hi[others[1]], hi[others[1]]]
    ax.add_collection3d(Poly3DCollection([plane], facecolors=GOAL_COLOR, alpha=0.15,
                                         edgecolors=GOAL_COLOR))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=ZOOM_3D)
    ax.view_init(elev=VIEW_3D[0], azim=VIEW_3D[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def draw_shadows_2d(ax, shadows, view: View, grow: float = 0.0) -> list:
    """The shadows' outlines on ``view``: grown by the body radius ``grow`` (what the
    collision check holds clear of the obstacles), and as they are."""
    out = []
    for radius, alpha in (((grow, BODY_ALPHA),) if grow > 0 else ()) + ((0.0, FUNNEL_ALPHA),):
        out.append(PolyCollection([s.outline(view.axes, grow=radius) for s in shadows],
                                  facecolors=FUNNEL_COLOR, edgecolors="none", alpha=alpha))
        ax.add_collection(out[-1])
    return out


def draw_shadows_3d(ax, shadows, grow: float = 0.0, limit: int = MAX_ELLIPSOIDS_3D) -> None:
    """The shadows grown by the body radius ``grow`` (at most ``limit``, evenly
    spread over the flight) as light surfaces."""
    pick = np.unique(np.linspace(0, len(shadows) - 1, min(limit, len(shadows))).astype(int))
    for k in pick if len(shadows) else ():
        ax.plot_surface(*shadows[k].mesh(grow=grow), color=FUNNEL_COLOR, alpha=0.2, linewidth=0,
                        shade=False)


def legend_handles(grow: float) -> list:
    body = ([Patch(facecolor=FUNNEL_COLOR, alpha=0.25,
                   label=f"... grown by the body radius ({grow:g} m), checked clear")]
            if grow > 0 else [])
    return [
        Patch(facecolor=KNOWN_COLOR, edgecolor="black", label="sensed obstacle"),
        Patch(facecolor="none", edgecolor=UNKNOWN_COLOR, label="unsensed obstacle"),
        Patch(facecolor=FUNNEL_COLOR, alpha=0.6, label="funnels flown (position shadow)"),
        *body,
        Line2D([], [], color=PATH_COLOR, label="true path"),
        Patch(facecolor=GOAL_COLOR, alpha=0.3, edgecolor=GOAL_COLOR, label="goal region"),
        Line2D([], [], color=WALL_COLOR, linewidth=1.6, label="walls (floor, ceiling, sides)"),
    ]


@dataclass(frozen=True)
class FlightScene:
    """What every picture of one 3-D flight draws: the model's views, the flown
    positions ``rows (N, 3)`` (flight.csv's), the obstacles sensed by the end, the
    flown funnels' shadows and the body radius (m)."""

    views: tuple
    rows: np.ndarray
    times: np.ndarray
    known: np.ndarray
    shadows: list
    body_radius: float

    @classmethod
    def of(cls, library: FunnelLibrary, forest, log) -> FlightScene:
        from funnelkit.models import model_for_library

        model = model_for_library(library)
        times = np.array([r[0] for r in log.rows], dtype=float)
        return cls(position_views(model), positions_of(log, model.position), times,
                   known_mask(forest, log.known),
                   flown_shadows(library, log.flown, model.position),
                   float(getattr(model, "body_radius", 0.0)))


def scene_axes(fig, height_ratios=(1.2, 0.75, 1.6)):
    """The top view, the side view and the 3-D view, stacked."""
    grid = fig.add_gridspec(3, 1, height_ratios=height_ratios)
    return (fig.add_subplot(grid[0]), fig.add_subplot(grid[1]),
            fig.add_subplot(grid[2], projection="3d"))


def draw_flight3d(library: FunnelLibrary, forest, log, title: str = "") -> Figure:
    """The figure :func:`plot_flight3d` writes: the model's views of the flight
    (top and side) above the 3-D view."""
    scene = FlightScene.of(library, forest, log)
    rows = scene.rows
    fig = Figure(figsize=(10.0, 10.0), dpi=DPI)
    FigureCanvasAgg(fig)
    *planes, ax3 = scene_axes(fig)
    for ax, view in zip(planes, scene.views):
        draw_world_2d(ax, forest, scene.known, view)
        draw_shadows_2d(ax, scene.shadows, view, scene.body_radius)
        a, b = view.axes
        if len(rows):
            ax.plot(rows[:, a], rows[:, b], color=PATH_COLOR, linewidth=1.2)
            ax.plot(rows[-1, a], rows[-1, b], marker="o",
                    color=OUTCOME_COLORS.get(log.outcome, "k"))
        ax.set_title(f"{view.name} ({view.short})", fontsize=9)
    draw_world_3d(ax3, forest, scene.known)
    draw_shadows_3d(ax3, scene.shadows, scene.body_radius)
    if len(rows):
        ax3.plot(rows[:, 0], rows[:, 1], rows[:, 2], color=PATH_COLOR, linewidth=1.5)
    ax3.set_title("3-D view", fontsize=9)
    fig.legend(handles=legend_handles(scene.body_radius), loc="lower center", ncol=3,
               fontsize=8, framealpha=0.9)
    fig.suptitle(title or f"{log.planner} planner, wind {log.wind}: {log.outcome}", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.97, top=0.91, bottom=0.09, hspace=0.25)
    return fig


def plot_flight3d(path, library: FunnelLibrary, forest, log, title: str = "") -> None:
    """Draw a 3-D flight (a ``FlightLog``) to ``path`` (PNG): top, side and 3-D views."""
    save_figure(draw_flight3d(library, forest, log, title), path)
