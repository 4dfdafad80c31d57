"""The capacity figure (sec. 6.4): a library's capacity against tree density,
beside both planners' online goal rates on the same forests, each with its
Wilson 95% interval."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from funnelkit.plots.common import save_figure

DPI = 130
#: What is drawn: a label, a line style and how a DensityCapacity row gives its Rate.
SERIES = (
    ("capacity (a chain exists, forest known)", "-", lambda row: row.capacity),
    ("funnel planner: goal", "--", lambda row: row.goal.get("funnel")),
    ("baseline (nominal): goal", ":", lambda row: row.goal.get("nominal")),
)


def plot_capacity(rows, path, title: str = "") -> Path:
    """Capacity and the goal rates against density, with Wilson 95% error bars
    (the series slightly apart on the density axis so that the bars do not hide
    each other)."""
    fig = Figure(figsize=(6.0, 4.2), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    rows = sorted(rows, key=lambda r: r.density)
    density = np.array([r.density for r in rows])
    step = float(np.min(np.diff(density))) if len(density) > 1 else 0.01
    for k, (label, style, rate_of) in enumerate(SERIES):
        rates = [rate_of(r) for r in rows]
        have = [i for i, rate in enumerate(rates) if rate is not None and rate.n]
        if not have:
            continue
        value = np.array([rates[i].value for i in have])
        err = np.array([[rates[i].value - rates[i].lo, rates[i].hi - rates[i].value]
                        for i in have]).T
        n = sorted({rates[i].n for i in have})
        ax.errorbar(density[have] + (k - 1) * 0.06 * step, value, yerr=err, fmt=style,
                    marker="o", markersize=4, capsize=3, color=f"C{k}",
                    label=f"{label} (n = {'/'.join(map(str, n))})")
    ax.set_xlabel("tree density (trees / m$^2$)")
    ax.set_ylabel("rate (Wilson 95% interval)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path)
