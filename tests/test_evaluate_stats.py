"""Wilson intervals against closed forms and published values, and the
per-combination summary of flight rows."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from funnelkit.online.experiment.stats import Z95, summarize, wilson_interval

#: Agreement with closed forms (pure rounding).
CLOSED_FORM_TOL = 1e-12
#: Published values are given to 4 decimals.
PUBLISHED_TOL = 5e-5


def test_z95_is_the_normal_quantile():
    from scipy.stats import norm

    assert Z95 == pytest.approx(norm.ppf(0.975), abs=1e-15)


@pytest.mark.parametrize("n", [1, 5, 20, 50, 1000])
def test_no_and_all_successes_have_closed_forms(n):
    z2 = Z95**2
    lo, hi = wilson_interval(0, n)
    assert lo == 0.0 and hi == pytest.approx(z2 / (n + z2), abs=CLOSED_FORM_TOL)
    lo, hi = wilson_interval(n, n)
    assert hi == 1.0 and lo == pytest.approx(n / (n + z2), abs=CLOSED_FORM_TOL)


@pytest.mark.parametrize("count, n, lo, hi", [
    # Newcombe (1998), Statistics in Medicine 17:857-872, Table I, method 3.
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_matches_published_values(count, n, lo, hi):
    got = wilson_interval(count, n)
    assert got == pytest.approx((lo, hi), abs=PUBLISHED_TOL)


@given(n=st.integers(1, 5000), data=st.data())
def test_endpoints_are_roots_of_the_score_test(n, data):
    """Both ends solve ``(k/n - p)^2 = z^2 p (1 - p) / n`` (residual check)."""
    count = data.draw(st.integers(0, n))
    phat = count / n
    lo, hi = wilson_interval(count, n)
    assert 0.0 <= lo <= phat <= hi <= 1.0
    for p in (lo, hi):
        residual = (phat - p) ** 2 - Z95**2 * p * (1.0 - p) / n
        assert abs(residual) <= 1e-12


def test_bad_counts_are_refused_and_no_data_is_uninformative():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def row(outcome, planner="funnel", density=0.01, distance=10.0, exits=0, replan=(1.0,)):
    return {"library": "lib", "density": density, "wind": "random", "planner": planner,
            "outcome": outcome, "distance_m": distance, "funnel_exits": exits,
            "replan_ms": list(replan)}


def test_summary_counts_rates_distance_and_pooled_latency():
    rows = [row("goal", distance=100.0, replan=(1.0, 2.0)), row("goal", distance=80.0),
            row("collision", distance=30.0, exits=3, replan=(4.0,)), row("no_safe_plan"),
            row("goal", planner="nominal")]
    funnel, nominal = summarize(rows)
    assert (funnel.planner, funnel.flights, nominal.flights) == ("funnel", 4, 1)
    goal = funnel.rates["goal"]
    assert (goal.count, goal.n) == (2, 4)
    assert (goal.lo, goal.hi) == wilson_interval(2, 4)
    assert funnel.rates["collision"].count == funnel.rates["no_safe_plan"].count == 1
    assert funnel.left_funnel.count == 1
    assert funnel.distance_mean_m == pytest.approx(55.0)
    assert funnel.latency_ms["max"] == 4.0 and funnel.latency_ms["p50"] == 1.0
    record = funnel.as_record()
    assert record["goal_rate"] == 0.5 and record["goal_lo95"] == goal.lo
    assert math.isclose(record["plan_ms_max"], 4.0)


def test_leaving_the_forest_is_rated_like_a_collision():
    rows = [row("left_forest"), row("left_forest"), row("collision"), row("goal"), row("goal")]
    (summary,) = summarize(rows)
    left = summary.rates["left_forest"]
    assert (left.count, left.n) == (2, 5) and (left.lo, left.hi) == wilson_interval(2, 5)
    assert summary.rates["collision"].count == 1 and summary.rates["goal"].count == 2
    record = summary.as_record()
    assert record["left_forest"] == 2 and record["left_forest_rate"] == 0.4
    assert (record["left_forest_lo95"], record["left_forest_hi95"]) == wilson_interval(2, 5)
    assert list(record).index("left_forest") < list(record).index("no_safe_plan")
