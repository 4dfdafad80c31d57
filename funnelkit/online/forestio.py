"""Reading and writing forests as JSON (format ``funnelkit.forest`` v1).

    {"format": "funnelkit.forest", "format_version": 1, "goal_y": float,
     "bounds": [xmin, xmax, ymin, ymax], "obstacles": [{"vertices": [[x, y], ...]}, ...]}

``bounds`` is the corridor: its sides ``x = xmin`` and ``x = xmax`` are walls
(every planner keeps the plane strictly between them, and a flight that
crosses one ends ``left_forest``); ``ymin`` and ``ymax`` only frame the forest.
The plane starts at the origin, so ``xmin < 0 < xmax`` for a forest to be
flown.  Each polygon must be convex and counter-clockwise; others are refused
with a one-line LibraryFormatError (nothing is silently reordered).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from funnelkit.arrays import ArrayValidationError
from funnelkit.errors import LibraryFormatError
from funnelkit.libio import atomic_writer
from funnelkit.online.forest import Forest
from funnelkit.online.geometry import PolygonError

FORMAT = "funnelkit.forest"
FORMAT_VERSION = 1


def _reject_constant(name):
    raise ValueError(f"{name} is not a number")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def forest_from_dict(data, where: str = "<forest>", source: str | None = None) -> Forest:
    def fail(problem):
        return LibraryFormatError(where, problem)

    if not isinstance(data, dict):
        raise fail("expected a JSON object")
    if data.get("format") != FORMAT:
        raise fail(f'not a funnelkit forest ("format" is not "{FORMAT}")')
    version = data.get("format_version")
    if version != FORMAT_VERSION:
        raise fail(f"format_version {version!r} is not supported (expected {FORMAT_VERSION})")
    for key in ("goal_y", "bounds", "obstacles"):
        if key not in data:
            raise fail(f'missing key "{key}"')
    goal_y = data["goal_y"]
    if not _is_number(goal_y) or not math.isfinite(goal_y):
        raise fail(f'"goal_y": expected a finite number, found {goal_y!r}')
    bounds = data["bounds"]
    if (
        not isinstance(bounds, list)
        or len(bounds) != 4
        or not all(_is_number(b) and math.isfinite(b) for b in bounds)
    ):
        raise fail(f'"bounds": expected [xmin, xmax, ymin, ymax], found {bounds!r}')
    obstacles = data["obstacles"]
    if not isinstance(obstacles, list):
        raise fail('"obstacles": expected a list')
    polygons = []
    for i, item in enumerate(obstacles):
        if not isinstance(item, dict) or "vertices" not in item:
            raise fail(f'obstacles[{i}]: expected an object with "vertices"')
        vertices = item["vertices"]
        if not isinstance(vertices, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(_is_number(c) for c in p) for p in vertices
        ):
            raise fail(f'obstacles[{i}]: "vertices" must be a list of [x, y] pairs of numbers')
        polygons.append(vertices)
    try:
        return Forest(
            goal_y=goal_y,
            bounds=bounds,
            obstacles=polygons,
            source=where if source is None else source,
        )
    except (PolygonError, ArrayValidationError) as exc:
        raise fail(str(exc)) from None


def forest_to_dict(forest: Forest) -> dict:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "goal_y": forest.goal_y,
        "bounds": list(forest.bounds),
        "obstacles": [{"vertices": v.tolist()} for v in forest.obstacles],
    }


def load_forest(path) -> Forest:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise LibraryFormatError(path, "no such forest file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryFormatError(path, f"cannot read forest file ({exc})") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:
        problem = exc.msg if isinstance(exc, json.JSONDecodeError) else str(exc)
        where = f" at line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise LibraryFormatError(path, f"malformed JSON ({problem}{where})") from None
    return forest_from_dict(data, str(path), source=path.name)


def save_forest(forest: Forest, path) -> None:
    text = json.dumps(forest_to_dict(forest), indent=1)

    def write(tmp):
        Path(tmp).write_text(text + "\n")

    atomic_writer(path, write)
