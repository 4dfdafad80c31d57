"""The planes a picture shows a model's position space in, asked of the model
(STYLE 14): the one position plane of a 2-D model (the plane's x-y, the planar
quadrotor's x-z); for a 3-D model the top view (the two horizontal axes, seen
from above) and the side view (the progress axis against the vertical axis)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class View:
    """One plane of the position space: ``axes``, indices into the model's position
    (0 for its first position coordinate); ``coords``, the same as state indices;
    ``labels``, the two axis labels ("x (m)")."""

    name: str
    axes: tuple[int, int]
    coords: tuple[int, int]
    labels: tuple[str, str]

    @property
    def short(self) -> str:
        """``x-y``: the plane's axis names."""
        return "-".join(label.split(" ")[0] for label in self.labels)


def _label(text: str) -> str:
    return text.replace("[m]", "(m)")


def position_views(model) -> tuple[View, ...]:
    """The views of ``model``'s position space: one in 2-D, top and side in 3-D."""
    position, labels = tuple(model.position), tuple(model.position_labels)

    def view(name: str, a: int, b: int) -> View:
        return View(name, (a, b), (position[a], position[b]), (_label(labels[a]),
                                                               _label(labels[b])))

    if len(position) == 2:
        return (view("", 0, 1),)
    vertical = model.vertical_axis
    if vertical is None:
        raise ValueError(f"the {model.name} model is 3-D but declares no vertical axis")
    horizontal = [a for a in range(len(position)) if a != vertical]
    return (view("top view", *horizontal), view("side view", model.progress_axis, vertical))
