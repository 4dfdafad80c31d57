"""Pictures of a batch evaluation: the goal and crash rates against tree
density (with Wilson 95% bands) and the distribution of replanning times."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from funnelkit.online.experiment.stats import SummaryRow, wilson_interval
from funnelkit.plots.common import save_figure

DPI = 130
BAND_ALPHA = 0.18
PLANNER_STYLES = {"funnel": "-", "nominal": "--"}
#: Latency axis: replanning times below this (ms) are drawn at it.
LATENCY_FLOOR_MS = 1e-2


def _save(fig: Figure, path) -> Path:
    return save_figure(fig, path)


#: The rows of the density figure: a label and how a summary row gives its count.
RATE_ROWS = (
    ("goal rate", lambda s: s.rates["goal"].count),
    ("crash rate (collision or left_forest)",
     lambda s: s.rates["collision"].count + s.rates["left_forest"].count),
)


def plot_success_vs_density(summary: list[SummaryRow], path) -> Path:
    """Goal rate (top) and crash rate (collision or wall, bottom) against density,
    one column per wind mode, one line per (library, planner), shaded by its
    Wilson 95% interval."""
    winds = list(dict.fromkeys(s.wind for s in summary))
    panels = max(1, len(winds))
    fig = Figure(figsize=(4.8 * panels, 7.2), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.subplots(len(RATE_ROWS), panels, squeeze=False, sharex=True, sharey="row")
    lines = list(dict.fromkeys((s.library, s.planner) for s in summary))
    colors = {line: f"C{k}" for k, line in enumerate(lines)}
    for row, (what, count_of) in enumerate(RATE_ROWS):
        for ax, wind in zip(grid[row], winds):
            for library, planner in lines:
                group = sorted((s for s in summary if (s.wind, s.library, s.planner)
                                == (wind, library, planner)), key=lambda s: s.density)
                if not group:
                    continue
                density = np.array([s.density for s in group])
                counts = [count_of(s) for s in group]
                rate = np.array([c / s.flights for c, s in zip(counts, group)])
                band = np.array([wilson_interval(c, s.flights) for c, s in zip(counts, group)])
                color = colors[(library, planner)]
                n = sorted({s.flights for s in group})
                label = f"{library}, {planner} (n = {'/'.join(map(str, n))})"
                ax.plot(density, rate, PLANNER_STYLES.get(planner, ":"), marker="o",
                        markersize=3, color=color, label=label)
                ax.fill_between(density, band[:, 0], band[:, 1], color=color,
                                alpha=BAND_ALPHA, linewidth=0)
            if row == 0:
                ax.set_title(f"wind {wind}", fontsize=10)
            if row == len(RATE_ROWS) - 1:
                ax.set_xlabel("tree density (trees / m$^2$)")
            ax.grid(alpha=0.3)
        grid[row, 0].set_ylabel(f"{what}\n(Wilson 95% band)", fontsize=9)
    grid[0, 0].set_ylim(-0.02, 1.02)
    grid[0, 0].legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def plot_latency(rows, path) -> Path:
    """Empirical CDF of every replanning time (ms, log axis), one line per
    (library, planner), pooled over densities and winds."""
    fig = Figure(figsize=(6.0, 4.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    groups: dict[tuple, list] = {}
    for row in rows:
        groups.setdefault((row["library"], row["planner"]), []).extend(row["replan_ms"])
    colors = {line: f"C{k}" for k, line in enumerate(sorted(groups))}
    for (library, planner), values in sorted(groups.items()):
        ms = np.sort(np.maximum(np.asarray(values, dtype=float), LATENCY_FLOOR_MS))
        if not ms.size:
            continue
        p50, p99 = np.percentile(ms, [50, 99])
        cdf = np.arange(1, ms.size + 1) / ms.size
        ax.step(ms, cdf, where="post", color=colors[(library, planner)],
                linestyle=PLANNER_STYLES.get(planner, ":"),
                label=f"{library}, {planner}: p50 {p50:.3g} ms, p99 {p99:.3g} ms ({ms.size})")
    ax.set_xscale("log")
    ax.set_xlabel("replanning time (ms)")
    ax.set_ylabel("fraction of replans")
    ax.set_ylim(0.0, 1.01)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)
