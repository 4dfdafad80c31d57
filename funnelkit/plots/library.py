"""The paper's Figure 3: (a) the trajectory library, (b) its funnels projected
onto the position plane (x-y for the plane; in 3-D the top view x-y and the side
view x-z, one row each).

Funnels are ellipsoids in the state space; the plot shows their true shadow on
each plane, the projection, which is larger than the slice through the nominal heading.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull

from funnelkit.core.errors import ConfigError
from funnelkit.library.types import Funnel, FunnelLibrary
from funnelkit.plots.common import save_figure
from funnelkit.plots.views import View, position_views

DPI = 130
FILL_ALPHA = 0.25
OUTLINE_ALPHA = 0.5
UNVERIFIED_COLOR = "red"
UNVERIFIED_HATCH = "////"
ELLIPSE_POINTS = 64
PANEL_LETTERS = "abcdefgh"


def projected_ellipse(
    S: np.ndarray,
    rho: float,
    center: np.ndarray,
    coords: tuple[int, int] = (0, 1),
    n: int = ELLIPSE_POINTS,
) -> np.ndarray:
    """Boundary (n, 2), counter-clockwise, of the projection of ``{x : (x - c)' S (x - c) <= rho}``.

    The shadow of the ellipsoid on the coordinates ``coords`` is the ellipse
    ``{z : z' M^-1 z <= rho}`` with ``M = (S^-1)[coords, coords]``; its
    support function in a direction ``d`` is ``sqrt(rho d' M d)``.  ``center``
    is the full state (n_states,) or already projected (2,); units are those
    of the state (m for x, y).
    """
    S = np.asarray(S, dtype=float)
    index = np.asarray(coords)
    center = np.asarray(center, dtype=float)
    if center.shape != (2,):
        center = center[index]
    return shadow_outline(rho * np.linalg.inv(S)[np.ix_(index, index)], center, n)


def shadow_outline(W: np.ndarray, center: np.ndarray, n: int = ELLIPSE_POINTS) -> np.ndarray:
    """Boundary (n, 2), counter-clockwise, of the ellipse ``{center + z : z' W^-1 z <= 1}``
    (a section's shadow ``W = (rho S^-1)[c, c]``; support ``sqrt(d' W d)`` in direction ``d``)."""
    L = np.linalg.cholesky(0.5 * (W + W.T))
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    return np.asarray(center, dtype=float) + (L @ circle).T


def sample_outline(funnel: Funnel, k: int, coords=(0, 1), n: int = ELLIPSE_POINTS) -> np.ndarray:
    """Own-frame boundary (n, 2) of sample ``k``'s section of ``funnel`` projected
    onto ``coords``: its shadow (:meth:`DerivedFunnel.shadow`) around ``x0_k``."""
    return shadow_outline(funnel.derived.shadow(coords)[k], funnel.x0[k][list(coords)], n)


def funnel_outlines(funnel: Funnel, coords: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Projected boundaries (N, ELLIPSE_POINTS, 2) at every sample of ``funnel``."""
    return np.stack([sample_outline(funnel, k, coords) for k in range(len(funnel.t))])


def _swept_path(outlines: np.ndarray) -> MplPath:
    """One compound path of the hulls of consecutive ellipses.

    Every hull is counter-clockwise, so matplotlib's nonzero fill rule paints
    their union once and a transparent fill stays uniform.
    """
    pieces = [outlines[i : i + 2].reshape(-1, 2) for i in range(max(1, len(outlines) - 1))]
    vertices, codes = [], []
    for points in pieces:
        hull = points[ConvexHull(points).vertices]
        vertices.extend([*hull, hull[0]])
        codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(hull) - 1) + [MplPath.CLOSEPOLY])
    return MplPath(np.array(vertices), codes)


def _draw_path(ax, funnel, color: str, linewidth: float, coords=(0, 1)) -> None:
    """The nominal path in the plane of state indices ``coords``, its name at the end."""
    i, j = coords
    ax.plot(funnel.x0[:, i], funnel.x0[:, j], color=color, linewidth=linewidth)
    ax.annotate(funnel.name, funnel.x0[-1, [i, j]], xytext=(3, 3), textcoords="offset points",
                fontsize=8, color=color)


def _draw_trajectories(ax, library: FunnelLibrary, view: View, title: str) -> None:
    for k, funnel in enumerate(library.funnels):
        color = f"C{k % 10}"
        _draw_path(ax, funnel, color, linewidth=1.5, coords=view.coords)
    starts = np.array([funnel.x0[0, list(view.coords)] for funnel in library.funnels])
    starts = starts.reshape(-1, 2)
    ax.plot(starts[:, 0], starts[:, 1], "ko", markersize=5, label="start")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)


def _draw_funnels(ax, library: FunnelLibrary, names: Sequence[str], view: View,
                  title: str) -> None:
    any_unverified = False
    for k, funnel in enumerate(library.funnels):
        if funnel.name not in names:
            continue
        outlines = funnel_outlines(funnel, view.coords)
        color = f"C{k % 10}" if funnel.verified else UNVERIFIED_COLOR
        if funnel.verified:
            patch = PathPatch(
                _swept_path(outlines), facecolor=color, alpha=FILL_ALPHA, edgecolor="none"
            )
        else:
            any_unverified = True
            patch = PathPatch(
                _swept_path(outlines),
                facecolor="none",
                edgecolor=UNVERIFIED_COLOR,
                hatch=UNVERIFIED_HATCH,
                linewidth=0.0,
            )
        ax.add_patch(patch)
        closed = np.concatenate([outlines, outlines[:, :1]], axis=1)
        ax.add_collection(LineCollection(closed, colors=color, linewidths=0.4, alpha=OUTLINE_ALPHA))
        _draw_path(ax, funnel, color, linewidth=1.0, coords=view.coords)
    handles = [Patch(facecolor="C0", alpha=FILL_ALPHA, label="funnel (position projection)")]
    if any_unverified:
        handles.append(
            Patch(
                facecolor="none",
                edgecolor=UNVERIFIED_COLOR,
                hatch=UNVERIFIED_HATCH,
                label="unverified funnel (no certificate)",
            )
        )
    ax.legend(handles=handles, loc="best", fontsize=8)
    ax.set_title(title)


def _titles(view: View, row: int, panels: int) -> tuple[str, str]:
    """The panel titles of one view: the paper's in 2-D, lettered by row in 3-D."""
    if not view.name:
        return "(a) Trajectory library", "(b) Funnels projected onto the position plane"
    a, b = PANEL_LETTERS[panels * row], PANEL_LETTERS[panels * row + 1]
    where = f"{view.name} ({view.short})"
    return f"({a}) Trajectory library, {where}", f"({b}) Funnels' shadows, {where}"


def draw_library(
    library: FunnelLibrary,
    trajectories_only: bool = False,
    *,
    names: Sequence[str] | None = None,
) -> Figure:
    """The figure :func:`plot_library` writes: one row of panels per view of the
    model's position space (:func:`~funnelkit.plots.views.position_views`)."""
    from funnelkit.models import MODELS

    chosen = library.names if names is None else list(names)
    unknown = sorted(set(chosen) - set(library.names))
    if unknown and not trajectories_only:
        raise ConfigError("names", f"unknown funnels {unknown}; the library has {library.names}")
    views = position_views(MODELS[library.model])
    panels = 1 if trajectories_only else 2
    width, height = (6.0, 6.0) if len(views) == 1 else (7.0, 4.0)
    fig = Figure(figsize=(width * panels, height * len(views)), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(len(views), panels, squeeze=False)
    for row, (view, axes) in enumerate(zip(views, grid)):
        titles = _titles(view, row, panels)
        _draw_trajectories(axes[0], library, view, titles[0])
        if not trajectories_only:
            _draw_funnels(axes[1], library, chosen, view, titles[1])
        for ax in axes:
            ax.set_xlabel(view.labels[0])
            ax.set_ylabel(view.labels[1])
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, linewidth=0.3, alpha=0.5)
    return fig


def plot_library(
    library: FunnelLibrary,
    path: str | Path,
    trajectories_only: bool = False,
    *,
    names: Sequence[str] | None = None,
) -> Path:
    """Draw Figure 3 of the paper to the PNG file ``path`` and return its path.

    Panel (a) holds the nominal paths (m) with their starts and names; panel
    (b), unless ``trajectories_only``, the funnels in ``names`` (all by
    default) projected onto the same plane, unverified ones hatched red.  A 2-D
    model has one row, its position plane; a 3-D model two, the top view (x-y)
    and the side view (x-z).  Raises :class:`~funnelkit.core.errors.OutputError` if
    ``path`` cannot be written.
    """
    fig = draw_library(library, trajectories_only, names=names)
    return save_figure(fig, Path(path), dpi=DPI, format="png")
