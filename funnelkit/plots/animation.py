"""An animation of one 3-D flight (GIF): the top view (x-y), the side view (x-z)
and the 3-D view of :mod:`funnelkit.plots.flight3d`, frame by frame.

Each frame shows the world (obstacles, walls, goal region), the path flown so
far (the logged positions, the numbers ``flight.csv`` holds), the vehicle's
body ball, and the position shadows of the funnel being flown, grown by the
body radius.  With ``sensing = (range_m, half_angle_rad)`` (the flight's
``sensor_range_m`` and ``sensor_half_angle_deg``), the sensor is replayed from
the logged states, so an obstacle fills in when it was sensed (the replay ends
with the flight's own known set); without it, the obstacles known at the end
are filled throughout.

The GIF is written by matplotlib's ``PillowWriter`` (pillow ships with
matplotlib), at most ``MAX_FRAMES`` frames spread evenly over the flight, so
that it stays small (a few MB at most).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from funnelkit.core.errors import OutputError
from funnelkit.library.types import FunnelLibrary
from funnelkit.plots.flight3d import (
    FUNNEL_COLOR,
    KNOWN_COLOR,
    PATH_COLOR,
    UNKNOWN_COLOR,
    FlightScene,
    draw_world_2d,
    draw_world_3d,
    legend_handles,
    polytope_outline,
    scene_axes,
)

#: At most this many frames, and this many per second of the GIF.
MAX_FRAMES = 100
FPS = 8
#: Pixels per inch of the GIF's frames (the figure is ANIMATION_SIZE inches).
ANIMATION_DPI = 70
ANIMATION_SIZE = (9.0, 9.0)
#: Points on the body ball's outline.
BALL_POINTS = 24


def frame_rows(count: int, frames: int) -> np.ndarray:
    """The number of logged rows shown by each frame: ``frames`` (at most
    ``count``) evenly spread, the last frame showing all ``count`` rows."""
    frames = max(1, min(int(frames), count))
    return np.unique(np.linspace(1, count, frames).round().astype(int))


def replay_sensing(library: FunnelLibrary, forest, log, sensing) -> np.ndarray:
    """``(N, T)`` bool: obstacle ``j`` sensed once row ``i`` has been logged,
    replaying the 3-D sensor of ``sensing = (range_m, half_angle_rad)`` along the
    logged states."""
    from funnelkit.models import model_for_library
    from funnelkit.online.world.sensing3d import Sensor3D

    model = model_for_library(library)
    sensor = Sensor3D(forest, sensing[0], sensing[1], model)
    n = model.n_states
    known = np.zeros((len(log.rows), len(forest)), dtype=bool)
    for i, row in enumerate(log.rows):
        sensor.update(np.array(row[1:1 + n], dtype=float))
        known[i] = sensor.known
    return known


@dataclass
class FlightAnimation:
    """The figure and its moving parts; :meth:`show` draws frame ``k``."""

    figure: Figure
    scene: FlightScene
    rows_shown: np.ndarray
    known_by_row: np.ndarray
    paths: list  # one Line2D per plane view, then the 3-D line
    obstacles: list  # one PolyCollection (every obstacle, in order) per plane view
    shadows: list  # one PolyCollection per plane view
    balls: list  # one Line2D per plane view
    ball_3d: object
    clock: object

    def show(self, k: int) -> None:
        """Draw frame ``k``: the first ``rows_shown[k]`` rows of the flight."""
        scene, count = self.scene, int(self.rows_shown[k])
        rows, t = scene.rows[:count], scene.times[count - 1]
        flying = _flown_at(scene, t)
        current = [s for s in scene.shadows if s.flown == flying]
        known = self.known_by_row[count - 1]
        colors = [KNOWN_COLOR if seen else "none" for seen in known]
        ring = np.linspace(0.0, 2 * math.pi, BALL_POINTS)
        for view, path, polys, shadow, ball in zip(scene.views, self.paths, self.obstacles,
                                                   self.shadows, self.balls):
            a, b = view.axes
            path.set_data(rows[:, a], rows[:, b])
            polys.set_facecolors(colors)
            polys.set_edgecolors(["black" if seen else UNKNOWN_COLOR for seen in known])
            shadow.set_verts([s.outline(view.axes, grow=scene.body_radius) for s in current])
            ball.set_data(rows[-1, a] + scene.body_radius * np.cos(ring),
                          rows[-1, b] + scene.body_radius * np.sin(ring))
        self.paths[-1].set_data_3d(rows[:, 0], rows[:, 1], rows[:, 2])
        self.ball_3d.set_data_3d(rows[-1:, 0], rows[-1:, 1], rows[-1:, 2])
        self.clock.set_text(f"t = {t:.2f} s")


def _flown_at(scene: FlightScene, t: float) -> int:
    """The index (into ``FlightLog.flown``) of the funnel being flown at time ``t``."""
    entered = [(s.time, s.flown) for s in scene.shadows if s.time <= t + 1e-9]
    return max(entered)[1] if entered else -1


def build_animation(library: FunnelLibrary, forest, log, *, frames: int = MAX_FRAMES,
                    sensing=None, title: str = "") -> FlightAnimation:
    """The animation's figure and parts (nothing written); see the module docstring."""
    scene = FlightScene.of(library, forest, log)
    if not len(scene.rows):
        raise OutputError("animation: the flight logged no states")
    if sensing is None:
        known_by_row = np.repeat(scene.known[None], len(scene.rows), axis=0)
    else:
        known_by_row = replay_sensing(library, forest, log, sensing)
    fig = Figure(figsize=ANIMATION_SIZE, dpi=ANIMATION_DPI)
    FigureCanvasAgg(fig)
    *planes, ax3 = scene_axes(fig)
    paths, obstacles, shadows, balls = [], [], [], []
    for ax, view in zip(planes, scene.views):
        draw_world_2d(ax, forest, None, view)
        obstacles.append(ax.add_collection(PolyCollection(  # coloured per frame
            [polytope_outline(o.vertices, view.axes) for o in forest.obstacles],
            linewidths=0.6, alpha=0.8)))
        shadows.append(ax.add_collection(PolyCollection([], facecolors=FUNNEL_COLOR,
                                                        edgecolors="none", alpha=0.35)))
        paths.append(ax.plot([], [], color=PATH_COLOR, linewidth=1.2)[0])
        balls.append(ax.plot([], [], color=FUNNEL_COLOR, linewidth=1.0)[0])
        ax.set_title(f"{view.name} ({view.short})", fontsize=9)
    draw_world_3d(ax3, forest, scene.known)
    paths.append(ax3.plot([], [], [], color=PATH_COLOR, linewidth=1.5)[0])
    ball_3d = ax3.plot([], [], [], marker="o", color=FUNNEL_COLOR, markersize=5)[0]
    fig.legend(handles=legend_handles(scene.body_radius), loc="lower center", ncol=3,
               fontsize=7, framealpha=0.9)
    fig.suptitle(title or f"{log.planner} planner, wind {log.wind}: {log.outcome}", fontsize=10)
    clock = fig.text(0.02, 0.97, "", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.97, top=0.88, bottom=0.1, hspace=0.3)
    return FlightAnimation(fig, scene, frame_rows(len(scene.rows), frames), known_by_row,
                           paths, obstacles, shadows, balls, ball_3d, clock)


def animate_flight(path, library: FunnelLibrary, forest, log, *, frames: int = MAX_FRAMES,
                   fps: int = FPS, sensing=None, title: str = "") -> Path:
    """Write the animation of a 3-D flight (a ``FlightLog``) to the GIF ``path``,
    atomically (an unwritable path is an OutputError); returns its path."""
    from matplotlib.animation import PillowWriter

    from funnelkit.library.io import atomic_writer

    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise OutputError(f"{path}: an animation is a .gif file")
    animation = build_animation(library, forest, log, frames=frames, sensing=sensing,
                                title=title)

    def write(tmp: str) -> None:
        gif = f"{tmp}.gif"  # PillowWriter picks the format by the suffix
        try:
            writer = PillowWriter(fps=fps)
            with writer.saving(animation.figure, gif, dpi=ANIMATION_DPI):
                for k in range(len(animation.rows_shown)):
                    animation.show(k)
                    writer.grab_frame()
            os.replace(gif, tmp)
        finally:
            if os.path.exists(gif):
                os.unlink(gif)

    atomic_writer(path, write)
    return path
