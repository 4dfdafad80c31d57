"""The paper's Figure 3: (a) the trajectory library, (b) its funnels projected
onto the x-y plane.

Funnels are 4-D ellipsoids; the plot shows their true shadow on (x, y), the
projection, which is larger than the slice through the nominal heading.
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

DPI = 130
FILL_ALPHA = 0.25
OUTLINE_ALPHA = 0.5
UNVERIFIED_COLOR = "red"
UNVERIFIED_HATCH = "////"
ELLIPSE_POINTS = 64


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


def _draw_path(ax, funnel, color: str, linewidth: float) -> None:
    """The nominal x-y path, its name at the end."""
    ax.plot(funnel.x0[:, 0], funnel.x0[:, 1], color=color, linewidth=linewidth)
    ax.annotate(funnel.name, funnel.x0[-1, :2], xytext=(3, 3), textcoords="offset points",
                fontsize=8, color=color)


def _draw_trajectories(ax, library: FunnelLibrary) -> None:
    for k, funnel in enumerate(library.funnels):
        color = f"C{k % 10}"
        _draw_path(ax, funnel, color, linewidth=1.5)
    starts = np.array([funnel.x0[0, :2] for funnel in library.funnels]).reshape(-1, 2)
    ax.plot(starts[:, 0], starts[:, 1], "ko", markersize=5, label="start")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("(a) Trajectory library")


def _draw_funnels(ax, library: FunnelLibrary, names: Sequence[str]) -> None:
    any_unverified = False
    for k, funnel in enumerate(library.funnels):
        if funnel.name not in names:
            continue
        outlines = funnel_outlines(funnel)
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
        _draw_path(ax, funnel, color, linewidth=1.0)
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
    ax.set_title("(b) Funnels projected onto the position plane")


def plot_library(
    library: FunnelLibrary,
    path: str | Path,
    trajectories_only: bool = False,
    *,
    names: Sequence[str] | None = None,
) -> Path:
    """Draw Figure 3 of the paper to the PNG file ``path`` and return its path.

    Panel (a) holds the nominal x-y paths (m) with their starts and names;
    panel (b), unless ``trajectories_only``, the funnels in ``names`` (all by
    default) projected onto x-y, unverified ones hatched red.  Raises
    :class:`~funnelkit.core.errors.OutputError` if ``path`` cannot be written.
    """
    path = Path(path)
    panels = 1 if trajectories_only else 2
    fig = Figure(figsize=(6.0 * panels, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    _draw_trajectories(axes[0], library)
    if not trajectories_only:
        chosen = library.names if names is None else list(names)
        unknown = sorted(set(chosen) - set(library.names))
        if unknown:
            raise ConfigError(
                "names", f"unknown funnels {unknown}; the library has {library.names}"
            )
        _draw_funnels(axes[1], library, chosen)
    from funnelkit.models import MODELS

    labels = MODELS[library.model].position_labels
    x_label, y_label = (label.replace("[m]", "(m)") for label in labels)
    for ax in axes:
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.3, alpha=0.5)
    return save_figure(fig, path, dpi=DPI, format="png")
