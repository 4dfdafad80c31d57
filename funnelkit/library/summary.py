"""The library summary table (build and inspect print the same rows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funnelkit.library.types import FunnelLibrary


@dataclass(frozen=True)
class FunnelRow:
    name: str
    duration_s: float
    rho0: float
    rhoT: float
    outlet_x_m: float  # the outlet's half-width on the first position coordinate
    outlet_y_m: float  # on the second
    outlet_heading_rad: float  # on the model's first angular coordinate (psi, theta)
    verified: bool
    successors: int
    seconds: float
    #: Per input: the largest |u| the controller may demand inside the funnel, and the limits.
    max_input: tuple[float, ...]
    input_min: tuple[float, ...]
    input_max: tuple[float, ...]
    #: Per input: the range ``(lo, hi)`` of ``u0 - K xbar`` over the funnel.
    input_range: tuple = ()


def _angle_index(library: FunnelLibrary) -> int:
    angular = np.flatnonzero(library.funnels[0].angular) if library.funnels else []
    return int(angular[0]) if len(angular) else 2


def summary_rows(library: FunnelLibrary) -> list[FunnelRow]:
    rows = []
    angle = _angle_index(library)
    for i, f in enumerate(library.funnels):
        hw = f.half_widths(len(f.t) - 1)
        lo, hi = f.input_range()  # max_input_demand is max(-lo, hi)
        rows.append(
            FunnelRow(
                name=f.name,
                duration_s=f.duration,
                rho0=float(f.rho[0]),
                rhoT=float(f.rho[-1]),
                outlet_x_m=float(hw[0]),
                outlet_y_m=float(hw[1]),
                outlet_heading_rad=float(hw[angle]),
                verified=f.verified,
                successors=len(library.successors(i)),
                seconds=float(f.diagnostics.get("seconds", np.nan)),
                max_input=tuple(float(v) for v in np.maximum(-lo, hi)),
                input_range=tuple(zip(map(float, lo), map(float, hi))),
                input_min=library.input_min,
                input_max=library.input_max,
            )
        )
    return rows


def summary_headers(library: FunnelLibrary) -> tuple[str, ...]:
    """The table's headers, with the model's coordinate names."""
    names = library.state_names
    symmetric = all(lo == -hi for lo, hi in zip(library.input_min, library.input_max))
    return (
        *HEADERS[:4],
        f"outlet {names[0]} [m]",
        f"outlet {names[1]} [m]",
        f"outlet {names[_angle_index(library)]} [rad]",
        *HEADERS[7:10],
        "max |u|" if symmetric else "u range",
        "u limit",
    )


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
        ", ".join(f"{v:.3g}" for v in row.max_input)
        if all(lo == -hi for lo, hi in zip(row.input_min, row.input_max)) or not row.input_range
        else ", ".join(f"[{lo:.3g}, {hi:.3g}]" for lo, hi in row.input_range),
        format_limits(row.input_min, row.input_max),
    )
