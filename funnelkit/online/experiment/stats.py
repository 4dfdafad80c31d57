"""Statistics of a batch evaluation: Wilson intervals for outcome rates and the
per-combination summary of ``results.csv`` rows.

A combination is ``(library, density, wind, planner)``; its flights are the N
paired forests.  Rates carry the Wilson score interval (Wilson 1927), which,
unlike the normal approximation, stays inside [0, 1] and is not degenerate at
0 or N successes, the usual case for a good library in a sparse forest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Two-sided 95% standard normal quantile, ``Phi^-1(0.975)``.
Z95 = 1.959963984540054
#: Outcomes whose rates the summary reports with intervals.
RATED_OUTCOMES = ("goal", "collision", "left_forest", "no_safe_plan")
#: Percentiles (of every replanning time of a combination, pooled) in the summary.
LATENCY_PERCENTILES = (50, 90, 99)


@dataclass(frozen=True)
class Rate:
    """``count`` of ``n`` with its Wilson interval ``[lo, hi]``."""

    count: int
    n: int
    lo: float
    hi: float

    @property
    def value(self) -> float:
        return self.count / self.n if self.n else math.nan


def wilson_interval(count: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``count / n``.

    The interval is the set of ``p`` that the score test does not reject,
    ``|count/n - p| <= z sqrt(p (1 - p) / n)``: the two roots of that quadratic.
    ``n = 0`` gives ``(0, 1)`` (nothing is known).
    """
    if n < 0 or not 0 <= count <= n:
        raise ValueError(f"expected 0 <= count <= n, found count={count}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = count / n
    z2 = z * z
    denom = 1.0 + z2 / n
    center = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    # At count = 0 (n) the lower (upper) root is exactly 0 (1); rounding is not.
    lo = 0.0 if count == 0 else max(0.0, center - half)
    hi = 1.0 if count == n else min(1.0, center + half)
    return lo, hi


def rate_of(count: int, n: int) -> Rate:
    lo, hi = wilson_interval(count, n)
    return Rate(count, n, lo, hi)


@dataclass(frozen=True)
class SummaryRow:
    """One combination: outcome rates, distance and replanning latency (ms)."""

    library: str
    density: float
    wind: str
    planner: str
    flights: int
    rates: dict  # outcome -> Rate, for RATED_OUTCOMES
    timeout: int
    error: int
    left_funnel: Rate  # flights with at least one control step outside the funnel
    distance_mean_m: float
    latency_ms: dict  # "p50", "p90", "p99", "max" -> ms over every replan, pooled

    def as_record(self) -> dict:
        """A flat dict for ``summary.csv`` (rates as fractions)."""
        record = {"library": self.library, "density": self.density, "wind": self.wind,
                  "planner": self.planner, "flights": self.flights}
        for name, rate in (*self.rates.items(), ("left_funnel", self.left_funnel)):
            record[f"{name}"] = rate.count
            record[f"{name}_rate"] = rate.value
            record[f"{name}_lo95"] = rate.lo
            record[f"{name}_hi95"] = rate.hi
        record["timeout"] = self.timeout
        record["error"] = self.error
        record["distance_mean_m"] = self.distance_mean_m
        for key, value in self.latency_ms.items():
            record[f"plan_ms_{key}"] = value
        return record


def combination_key(row: dict) -> tuple:
    return (row["library"], float(row["density"]), row["wind"], row["planner"])


def latency_summary(replan_ms: np.ndarray) -> dict:
    if not replan_ms.size:
        return {**{f"p{q}": math.nan for q in LATENCY_PERCENTILES}, "max": math.nan}
    out = {f"p{q}": float(np.percentile(replan_ms, q)) for q in LATENCY_PERCENTILES}
    out["max"] = float(replan_ms.max())
    return out


def summarize(rows, order=None) -> list[SummaryRow]:
    """Group flight rows (dicts with the ``results.csv`` keys) by combination.

    ``order`` sorts the combinations (a key function on ``combination_key``
    tuples); by default they come in sorted order.
    """
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(combination_key(row), []).append(row)
    out = []
    for key in sorted(groups, key=order):
        group = groups[key]
        n = len(group)
        outcomes = [r["outcome"] for r in group]
        replans = [np.asarray(r["replan_ms"], dtype=float) for r in group]
        pooled = np.concatenate(replans) if replans else np.zeros(0)
        out.append(SummaryRow(
            library=key[0], density=key[1], wind=key[2], planner=key[3], flights=n,
            rates={name: rate_of(outcomes.count(name), n) for name in RATED_OUTCOMES},
            timeout=outcomes.count("timeout"),
            error=outcomes.count("error"),
            left_funnel=rate_of(sum(int(r["funnel_exits"]) > 0 for r in group), n),
            distance_mean_m=float(np.mean([float(r["distance_m"]) for r in group])),
            latency_ms=latency_summary(pooled),
        ))
    return out
