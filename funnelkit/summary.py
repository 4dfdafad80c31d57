"""The library summary table (build and inspect print the same rows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.library import FunnelLibrary


@dataclass(frozen=True)
class FunnelRow:
    name: str
    duration_s: float
    rho0: float
    rhoT: float
    outlet_x_m: float
    outlet_y_m: float
    outlet_heading_rad: float
    verified: bool
    successors: int
    seconds: float
    #: Per input: the largest |u| the controller may demand inside the funnel, and the limits.
    max_input: tuple[float, ...]
    input_min: tuple[float, ...]
    input_max: tuple[float, ...]


def summary_rows(library: FunnelLibrary) -> list[FunnelRow]:
    rows = []
    for i, f in enumerate(library.funnels):
        hw = f.half_widths(len(f.t) - 1)
        rows.append(
            FunnelRow(
                name=f.name,
                duration_s=f.duration,
                rho0=float(f.rho[0]),
                rhoT=float(f.rho[-1]),
                outlet_x_m=float(hw[0]),
                outlet_y_m=float(hw[1]),
                outlet_heading_rad=float(hw[2]),
                verified=f.verified,
                successors=len(library.successors(i)),
                seconds=float(f.diagnostics.get("seconds", np.nan)),
                max_input=tuple(float(v) for v in f.max_input_demand()),
                input_min=library.input_min,
                input_max=library.input_max,
            )
        )
    return rows


HEADERS = (
    "funnel",
    "T [s]",
    "rho(0)",
    "rho(T)",
    "outlet x [m]",
    "outlet y [m]",
    "outlet psi [rad]",
    "verified",
    "successors",
    "seconds",
    "max |u|",
    "u limit",
)


def format_limits(lower, upper) -> str:
    """Input limits, one per input: ``±b`` when symmetric, else ``[lo, hi]``."""
    return ", ".join(
        f"±{hi:.4g}" if lo == -hi else f"[{lo:.4g}, {hi:.4g}]" for lo, hi in zip(lower, upper)
    )


def format_row(row: FunnelRow) -> tuple[str, ...]:
    return (
        row.name,
        f"{row.duration_s:.3f}",
        f"{row.rho0:.4g}",
        f"{row.rhoT:.4g}",
        f"{row.outlet_x_m:.3f}",
        f"{row.outlet_y_m:.3f}",
        f"{row.outlet_heading_rad:.3f}",
        "yes" if row.verified else "NO",
        str(row.successors),
        f"{row.seconds:.1f}",
        ", ".join(f"{v:.3g}" for v in row.max_input),
        format_limits(row.input_min, row.input_max),
    )
