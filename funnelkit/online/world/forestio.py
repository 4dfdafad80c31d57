"""Reading and writing forests as JSON (format ``funnelkit.forest`` v1).

    {"format": "funnelkit.forest", "format_version": 1, "goal_y": float,
     "bounds": [xmin, xmax, ymin, ymax], "obstacles": [{"vertices": [[x, y], ...]}, ...],
     "progress_axis": "y"}

``progress_axis`` (optional, ``"y"`` by default; ``"x"`` for the quadrotor,
whose positions are ``x, z``) is the axis along which flights progress;
``goal_y`` is the goal line's coordinate on it.  ``bounds`` is a closed box:
its bounds on the other axis are walls (for ``"y"``: ``x = xmin`` and
``x = xmax``; every planner keeps the robot strictly between them, and a
flight that crosses one ends ``left_forest``), and so is its start edge, the
lower bound on the progress axis (``y = ymin``: a flight that goes behind it
ends ``left_forest``); the goal line ends the flight before the far bound.  A
flight starts at the origin, so a forest is refused unless the origin lies
between the walls and on or ahead of the start edge, and ``goal_y > 0`` (a
goal behind the start would end every flight at t = 0).  Each polygon must be
convex and counter-clockwise;
others are refused with a one-line LibraryFormatError (nothing is silently
reordered).  Sizes are bounded (:mod:`funnelkit.core.limits`: bytes, trees,
vertices, coordinates), and keys outside the schema are refused, except
``"scenario"`` (:mod:`funnelkit.online.experiment.scenario`).

Format version 2 is the 3-D forest (:class:`~funnelkit.online.world.forest3d.Forest3D`):

    {"format": "funnelkit.forest", "format_version": 2, "dimension": 3,
     "goal": float, "bounds": [xmin, xmax, ymin, ymax, zmin, zmax],
     "obstacles": [{"vertices": [[x, y, z], ...]}, ...], "progress_axis": "x"}

``z`` is up; ``progress_axis`` is ``"x"`` (the default) or ``"y"``; the goal
region is ``p[progress_axis] >= goal``.  Each obstacle is the convex hull of its
vertices (at least 4, not all in one plane).  The start, the origin, must lie
strictly inside the walls (:mod:`forest3d`: the floor, the ceiling, the sides and
the start edge), and the goal ahead of it.  2-D forests stay version 1, read and
written exactly as before.  A reader asks for the dimension its model flies in
(``dimension=2`` by default, ``3``, or ``None`` for either): a forest of the
other dimension is refused with one line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from funnelkit.core.arrays import ArrayValidationError
from funnelkit.core.errors import LibraryFormatError, shown
from funnelkit.core.limits import (
    MAX_COORDINATE_M,
    MAX_FOREST_BYTES,
    MAX_FOREST_VERTICES,
    MAX_TREES,
    MAX_VERTICES,
)
from funnelkit.library.io import atomic_writer
from funnelkit.online.world.forest import Forest
from funnelkit.online.world.forest3d import Forest3D, ObstacleError
from funnelkit.online.world.geometry import PolygonError

FORMAT = "funnelkit.forest"
FORMAT_VERSION = 1
#: The 3-D forest's version, and its keys.
FORMAT_VERSION_3D = 2
KEYS_3D = ("format", "format_version", "dimension", "goal", "bounds", "obstacles",
           "progress_axis")
KEYS = ("format", "format_version", "goal_y", "bounds", "obstacles", "progress_axis")
AXES = ("x", "y")
#: Keys that other readers of the same file own (a scenario's flights).
OTHER_KEYS = ("scenario",)


def _reject_constant(name):
    raise ValueError(f"{name} is not a number")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_coordinate(value) -> bool:
    return _is_number(value) and math.isfinite(value) and abs(value) <= MAX_COORDINATE_M


_NUMBER_TYPES = (int, float)  # exact types: JSON's true and false are not numbers here


def _vertex_problem(vertices) -> str | None:
    """``"type"`` unless a list of ``[x, y]`` number pairs, ``"range"`` if a coordinate is
    not finite or beyond MAX_COORDINATE_M, else None (one tight loop: forests are big)."""
    if type(vertices) is not list:
        return "type"
    big = MAX_COORDINATE_M
    for p in vertices:
        if type(p) is not list or len(p) != 2:
            return "type"
        x, y = p
        if type(x) not in _NUMBER_TYPES or type(y) not in _NUMBER_TYPES:
            return "type"
        if not (-big <= x <= big and -big <= y <= big):  # NaN and inf fail too
            return "range"
    return None


def forest_from_dict(data, where: str = "<forest>", source: str | None = None,
                     dimension: int | None = 2):
    """The forest of a file's JSON data: a :class:`Forest` (version 1, 2-D) or a
    :class:`Forest3D` (version 2); ``dimension`` (2, 3 or None for either) is the
    one the reader's model flies in, and a forest of the other is refused."""

    def fail(problem):
        return LibraryFormatError(where, problem)

    if not isinstance(data, dict):
        raise fail("expected a JSON object")
    if data.get("format") != FORMAT:
        raise fail(f'not a funnelkit forest ("format" is not "{FORMAT}")')
    version = data.get("format_version")
    if type(version) is int and version == FORMAT_VERSION_3D:
        if dimension not in (None, 3):
            raise fail(f'a 3-D forest (format_version 2, "dimension": 3); this model flies '
                       f"in {dimension}-D: give it a 2-D forest (format_version 1)")
        return _forest3d_from_dict(data, fail, where if source is None else source)
    if type(version) is not int or version != FORMAT_VERSION:
        raise fail(f"format_version {shown(version)} is not supported (expected "
                   f"{FORMAT_VERSION}, or {FORMAT_VERSION_3D} for a 3-D forest)")
    if dimension not in (None, 2):
        raise fail(f"a 2-D forest (format_version 1); this model flies in {dimension}-D: "
                   f'give it a 3-D forest (format_version 2, "dimension": 3)')
    return _forest2d_from_dict(data, fail, where if source is None else source)


def _forest2d_from_dict(data: dict, fail, source: str) -> Forest:
    for key in ("goal_y", "bounds", "obstacles"):
        if key not in data:
            raise fail(f'missing key "{key}"')
    unknown = sorted(set(data) - set(KEYS) - set(OTHER_KEYS))
    if unknown:
        raise fail(f"key {shown(unknown[0])}: not part of the forest schema")
    goal_y = data["goal_y"]
    if not _is_coordinate(goal_y):
        raise fail(f'"goal_y": expected a finite number of metres (|y| <= {MAX_COORDINATE_M:g}), '
                   f"found {shown(goal_y)}")
    if goal_y <= 0.0:
        raise fail(f'"goal_y": expected a goal ahead of the start (y = 0), found {goal_y:g}')
    bounds = data["bounds"]
    if not isinstance(bounds, list) or len(bounds) != 4 or not all(map(_is_coordinate, bounds)):
        raise fail(f'"bounds": expected [xmin, xmax, ymin, ymax] in metres, found '
                   f"{shown(bounds)}")
    axis_name = data.get("progress_axis", "y")
    if axis_name not in AXES:
        raise fail(f'"progress_axis": expected "x" or "y", found {shown(axis_name)}')
    progress_axis = AXES.index(axis_name)
    lateral = 1 - progress_axis
    lo, hi, name = bounds[2 * lateral], bounds[2 * lateral + 1], AXES[lateral]
    if not lo < 0.0 < hi:
        raise fail(f'"bounds": expected {name}min < 0 < {name}max (the start, {name} = 0, between '
                   f"the walls), found {name}min {lo:g}, {name}max {hi:g}")
    start_edge, name = bounds[2 * progress_axis], AXES[progress_axis]
    if start_edge > 0.0:
        raise fail(f'"bounds": expected {name}min <= 0 (the start edge, a wall, at or behind the '
                   f"start, {name} = 0), found {name}min {start_edge:g}")
    polygons = _tree_polygons(data["obstacles"], fail)
    try:
        return Forest(
            goal_y=goal_y,
            bounds=bounds,
            obstacles=polygons,
            source=source,
            progress_axis=progress_axis,
        )
    except (PolygonError, ArrayValidationError) as exc:
        raise fail(str(exc)) from None


def _tree_polygons(obstacles, fail) -> list:
    """The trees' vertex lists of a version-1 forest, checked (types, range, limits)."""
    if not isinstance(obstacles, list):
        raise fail('"obstacles": expected a list')
    if len(obstacles) > MAX_TREES:
        raise fail(f'"obstacles": {len(obstacles):,} trees; the limit is {MAX_TREES:,}')
    polygons, largest = [], 0
    for i, item in enumerate(obstacles):
        if not isinstance(item, dict) or "vertices" not in item:
            raise fail(f'obstacles[{i}]: expected an object with "vertices"')
        if len(item) != 1:
            other = sorted(k for k in item if k != "vertices")[0]
            raise fail(f"obstacles[{i}]: key {shown(other)} is not part of a tree")
        vertices = item["vertices"]
        problem = _vertex_problem(vertices)
        if problem == "type":
            raise fail(f'obstacles[{i}]: "vertices" must be a list of [x, y] pairs of numbers')
        if problem == "range":
            raise fail(f"obstacles[{i}]: expected finite vertices within {MAX_COORDINATE_M:g} m "
                       "of the origin")
        if len(vertices) > MAX_VERTICES:
            raise fail(f"obstacles[{i}]: {len(vertices)} vertices; the limit is {MAX_VERTICES} "
                       "per tree")
        largest = max(largest, len(vertices))
        polygons.append(vertices)
    if len(polygons) * largest > MAX_FOREST_VERTICES:
        raise fail(f"{len(polygons):,} trees of up to {largest} vertices exceed the limit of "
                   f"{MAX_FOREST_VERTICES:,} vertices per forest")
    return polygons


def _vertex3_problem(vertices) -> str | None:
    """:func:`_vertex_problem` for ``[x, y, z]`` triples."""
    if type(vertices) is not list:
        return "type"
    big = MAX_COORDINATE_M
    for p in vertices:
        if type(p) is not list or len(p) != 3:
            return "type"
        for value in p:
            if type(value) not in _NUMBER_TYPES:
                return "type"
            if not -big <= value <= big:
                return "range"
    return None


def _forest3d_from_dict(data: dict, fail, source: str) -> Forest3D:
    for key in ("dimension", "goal", "bounds", "obstacles"):
        if key not in data:
            raise fail(f'format_version 2 (a 3-D forest): missing key "{key}"')
    unknown = sorted(set(data) - set(KEYS_3D) - set(OTHER_KEYS))
    if unknown:
        raise fail(f"key {shown(unknown[0])}: not part of the 3-D forest schema")
    if type(data["dimension"]) is not int or data["dimension"] != 3:
        raise fail(f'"dimension": expected 3 (format_version 2 is the 3-D forest), found '
                   f"{shown(data['dimension'])}")
    goal = data["goal"]
    if not _is_coordinate(goal):
        raise fail(f'"goal": expected a finite number of metres (|goal| <= '
                   f"{MAX_COORDINATE_M:g}), found {shown(goal)}")
    if goal <= 0.0:
        raise fail(f'"goal": expected a goal ahead of the start (0), found {goal:g}')
    axis_name = data.get("progress_axis", "x")
    if axis_name not in AXES:
        raise fail(f'"progress_axis": expected "x" or "y", found {shown(axis_name)}')
    progress = AXES.index(axis_name)
    bounds = data["bounds"]
    if not isinstance(bounds, list) or len(bounds) != 6 or not all(map(_is_coordinate, bounds)):
        raise fail(f'"bounds": expected [xmin, xmax, ymin, ymax, zmin, zmax] in metres, found '
                   f"{shown(bounds)}")
    for axis, name in enumerate("xyz"):
        lo, hi = bounds[2 * axis], bounds[2 * axis + 1]
        if axis == progress and not lo < 0.0 < goal <= hi:
            raise fail(f'"bounds": expected {name}min < 0 < goal <= {name}max (the start edge '
                       f"{name} = {name}min, a wall, behind the start), found {name}min {lo:g}, "
                       f"goal {goal:g}, {name}max {hi:g}")
        if axis != progress and not lo < 0.0 < hi:
            raise fail(f'"bounds": expected {name}min < 0 < {name}max (the start, {name} = 0, '
                       f"between the walls), found {name}min {lo:g}, {name}max {hi:g}")
    obstacles = data["obstacles"]
    if not isinstance(obstacles, list):
        raise fail('"obstacles": expected a list')
    if len(obstacles) > MAX_TREES:
        raise fail(f'"obstacles": {len(obstacles):,} obstacles; the limit is {MAX_TREES:,}')
    total = 0
    for i, item in enumerate(obstacles):
        if not isinstance(item, dict) or "vertices" not in item:
            raise fail(f'obstacles[{i}]: expected an object with "vertices"')
        if len(item) != 1:
            other = sorted(k for k in item if k != "vertices")[0]
            raise fail(f"obstacles[{i}]: key {shown(other)} is not part of an obstacle")
        problem = _vertex3_problem(item["vertices"])
        if problem == "type":
            raise fail(f'obstacles[{i}]: "vertices" must be a list of [x, y, z] triples of '
                       "numbers")
        if problem == "range":
            raise fail(f"obstacles[{i}]: expected finite vertices within {MAX_COORDINATE_M:g} m "
                       "of the origin")
        if len(item["vertices"]) > MAX_VERTICES:
            raise fail(f"obstacles[{i}]: {len(item['vertices'])} vertices; the limit is "
                       f"{MAX_VERTICES} per obstacle")
        total += len(item["vertices"])
    if total > MAX_FOREST_VERTICES:
        raise fail(f"{len(obstacles):,} obstacles of {total:,} vertices exceed the limit of "
                   f"{MAX_FOREST_VERTICES:,} vertices per forest")
    try:
        return Forest3D(goal=goal, bounds=bounds,
                        obstacles=[item["vertices"] for item in obstacles],
                        source=source, progress_axis=progress)
    except (ObstacleError, ArrayValidationError) as exc:
        raise fail(str(exc)) from None


def forest_to_dict(forest) -> dict:
    if isinstance(forest, Forest3D):
        out = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION_3D,
            "dimension": 3,
            "goal": forest.goal,
            "bounds": list(forest.bounds),
            "obstacles": [{"vertices": p.vertices.tolist()} for p in forest.obstacles],
        }
        if forest.progress_axis != 0:
            out["progress_axis"] = AXES[forest.progress_axis]
        return out
    out = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "goal_y": forest.goal_y,
        "bounds": list(forest.bounds),
        "obstacles": [{"vertices": v.tolist()} for v in forest.obstacles],
    }
    if forest.progress_axis != 1:  # files of the plane stay as they were
        out["progress_axis"] = AXES[forest.progress_axis]
    return out


def read_forest_json(path, what: str = "forest"):
    """The JSON data of a forest (or, ``what="scenario"``, scenario) file, bounded in
    size; problems are one-line LibraryFormatErrors."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_FOREST_BYTES + 1)
    except FileNotFoundError:
        raise LibraryFormatError(path, f"no such {what} file") from None
    except IsADirectoryError:
        raise LibraryFormatError(path, f"is a folder, not a {what} file") from None
    except OSError as exc:
        raise LibraryFormatError(path, f"cannot read {what} file ({exc.strerror})") from None
    if len(raw) > MAX_FOREST_BYTES:
        raise LibraryFormatError(path, f"larger than the limit of {MAX_FOREST_BYTES:,} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise LibraryFormatError(path, f"cannot read {what} file (not UTF-8 text)") from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        problem = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
        where = f" at line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise LibraryFormatError(path, f"malformed JSON ({problem}{where})") from None
    except RecursionError:
        raise LibraryFormatError(path, "malformed JSON (nested too deeply)") from None


def load_forest(path, dimension: int | None = 2):
    """The forest of a file, of the ``dimension`` its model flies in (2 by default:
    a 3-D forest given to a 2-D model is refused with one line; None: either)."""
    path = Path(path)
    return forest_from_dict(read_forest_json(path), str(path), source=path.name,
                            dimension=dimension)


def save_forest(forest, path) -> None:
    text = json.dumps(forest_to_dict(forest), indent=1)

    def write(tmp):
        Path(tmp).write_text(text + "\n")

    atomic_writer(path, write)
