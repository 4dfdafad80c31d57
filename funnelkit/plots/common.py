"""What every figure shares: writing it, with the one error for a bad path, and
the forest's walls."""

from __future__ import annotations

from pathlib import Path

from funnelkit.core.errors import OutputError


def save_figure(fig, path, **savefig_options) -> Path:
    """Write ``fig`` to ``path``, atomically (a temporary file, then a rename: a
    failure leaves no partial picture); an unwritable path is an OutputError."""
    from funnelkit.library.io import atomic_writer

    path = Path(path)
    options = {"format": path.suffix[1:].lower() or "png", **savefig_options}
    try:
        atomic_writer(path, lambda tmp: fig.savefig(tmp, **options))
    except ValueError as exc:  # a suffix matplotlib cannot write
        raise OutputError(f"{path}: cannot write ({exc})") from None
    return path


#: The walls of the forest (its side bounds): colour, and the width (m) of the
#: hatched band drawn beyond each.
WALL_COLOR = "0.35"
WALL_BAND_M = 1.5


def draw_walls(ax, forest, y_range) -> None:
    """The forest's walls (:meth:`Forest.lateral_bounds`: the plane's sides
    ``x = x_min, x_max``, the quadrotor's floor and ceiling ``z = z_min, z_max``)
    over ``y_range`` (the range along the progress axis): a line and a hatched
    band outside."""
    lo, hi = forest.lateral_bounds()
    y0, y1 = y_range
    vertical = forest.lateral_axis == 0
    for x, outward in ((lo, -1.0), (hi, 1.0)):
        band = (x, x + outward * WALL_BAND_M)
        if vertical:
            ax.fill_betweenx([y0, y1], *band, facecolor="none", edgecolor=WALL_COLOR,
                             hatch="///", linewidth=0.0, zorder=0)
            ax.plot([x, x], [y0, y1], color=WALL_COLOR, linewidth=1.6, zorder=1)
        else:
            ax.fill_between([y0, y1], *band, facecolor="none", edgecolor=WALL_COLOR,
                            hatch="///", linewidth=0.0, zorder=0)
            ax.plot([y0, y1], [x, x], color=WALL_COLOR, linewidth=1.6, zorder=1)
