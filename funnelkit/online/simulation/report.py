"""A flight's outputs: ``metrics.json`` and ``flight.csv`` (the picture is
:mod:`funnelkit.plots.flight`).  The only module of the online stage that
writes files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from funnelkit.library.io import atomic_writer
from funnelkit.online.simulation.simulate import FlightLog

#: Exit codes of ``funnelkit fly`` per outcome (2 and 3: bad input, numerical failure).
EXIT_CODES = {"goal": 0, "collision": 1, "left_forest": 1, "no_safe_plan": 4, "timeout": 5}


def _finite(value):
    value = float(value)
    return value if math.isfinite(value) else None


def plan_time_summary(replan_ms) -> dict:
    if not len(replan_ms):
        return {"median": None, "p99": None, "max": None}
    ms = np.asarray(replan_ms, dtype=float)
    return {
        "median": float(np.median(ms)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
    }


def flight_metrics(
    log: FlightLog, *, forest: str, library_sha256: str, trees_total: int, extra: dict | None = None
) -> dict:
    """The metrics object: the issue's keys first, then the extras."""
    metrics = {
        "outcome": log.outcome,
        "planner": log.planner,
        "wind": log.wind,
        "seed": log.seed,
        "forest": forest,
        "library_sha256": library_sha256,
        "sim_time_s": float(log.time),
        "distance_m": float(log.distance),
        "min_clearance_m": _finite(log.min_clearance),
        "min_wall_clearance_m": _finite(log.min_wall_clearance),
        "funnel_exits": int(log.funnel_exits),
        "replans": int(log.replans),
        "plan_time_ms": plan_time_summary(log.replan_ms),
        "funnels_flown": list(log.funnels_flown),
        "objective": log.objective,
        "funnel_exits_fine": int(log.funnel_exits_fine),
        "max_V_over_rho": float(log.max_ratio),
        "fallbacks": int(log.fallbacks),
        "plans_guaranteed": int(log.plans_guaranteed),
        "improvements": int(log.improvements),
        "qps": int(log.qps),
        "funnels_flown_not_clear": int(log.uncertified),
        "saturated_steps": int(log.saturated_steps),
        "max_abs_input": [float(v) for v in log.max_abs_input],
        "trees_known": int(len(log.known)),
        "trees_total": int(trees_total),
        "warnings": list(log.warnings),
    }
    metrics.update(extra or {})
    return metrics


def write_metrics(path, metrics: dict) -> None:
    text = json.dumps(metrics, indent=2, allow_nan=False)
    atomic_writer(Path(path), lambda tmp: Path(tmp).write_text(text + "\n"))


def write_flight_csv(path, log: FlightLog) -> None:
    def write(tmp):
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(log.columns)  # simulate.csv_columns(model)
            for row in log.rows:
                writer.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])

    atomic_writer(Path(path), write)
