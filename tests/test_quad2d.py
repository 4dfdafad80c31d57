"""The planar quadrotor end to end: the shipped library read by an independent
check (h5py and numpy only), its funnels against the true dynamics, and
flights in +x between a floor and a ceiling."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from funnelkit.config.flight import settings_from_config_text
from funnelkit.library.io import read_library
from funnelkit.models import MODELS, model_for_library
from funnelkit.models.quad2d import Quad2D
from funnelkit.offline.verify import verify_funnel
from funnelkit.online.simulation.simulate import Flight
from funnelkit.online.simulation.wind import Wind
from funnelkit.online.world.forest import generate_forest

LIBRARY = Path(__file__).resolve().parents[1] / "libraries" / "quad2d.h5"

# The library is tracked in git, so a missing file is a broken checkout: no skip.


@pytest.fixture(scope="module")
def library():
    return read_library(LIBRARY)


def test_the_file_reads_without_funnelkit():
    """What an independent check needs is in the file by the issue's names, and
    every funnel keeps the schema's meaning: inputs within the limits wherever
    ``(x - x0)' S (x - x0) <= rho``, with ``u = u0 - K (x - x0)``."""
    with h5py.File(LIBRARY, "r") as h5:
        assert h5.attrs["model"] == "quad2d"
        model = h5["model"].attrs
        assert (model["m"], model["l"], model["J"], model["g"]) == (0.486, 0.25, 0.00383, 9.81)
        assert model["disturbance_radius"] > 0
        lo, hi = np.asarray(model["input_min"]), np.asarray(model["input_max"])
        assert lo.shape == hi.shape == (2,) and np.all(lo == 0.0) and np.all(hi > 0.0)
        names = [n.decode() if isinstance(n, bytes) else n for n in h5["funnel_names"][()]]
        assert len(names) >= 5
        for name in names:
            g = h5["funnels"][name]
            t, x0, u0, K, S, rho = (g[k][()] for k in ("t", "x0", "u0", "K", "S", "rho"))
            assert bool(g.attrs["verified"])
            assert x0.shape[1] == 6 and u0.shape[1] == 2 and K.shape[1:] == (2, 6)
            # Largest and least u0 - K xbar over {xbar' S xbar <= rho}, at every sample
            # and (S, rho, u0 linear) bounded between samples by the larger end.
            spread = np.sqrt(rho[:, None] * np.einsum("irk,ikl,irl->ir", K, np.linalg.inv(S), K))
            reach = np.maximum(spread[:-1], spread[1:])
            low = np.minimum(u0[:-1], u0[1:]) - reach
            high = np.maximum(u0[:-1], u0[1:]) + reach
            assert np.all(low >= lo - 1e-9) and np.all(high <= hi + 1e-9), name
            assert np.all(np.diff(t) > 0) and t[0] == 0.0


def test_every_funnel_is_certified_with_the_remainder(library):
    for funnel in library.funnels:
        assert funnel.verified
        assert funnel.diagnostics["certificate"] == "interval"
        assert bool(funnel.diagnostics["remainder_bound"])
        assert np.all(np.asarray(funnel.diagnostics["remainder"]) > 0.0)


def test_the_model_is_the_issues(library):
    model = model_for_library(library)
    assert isinstance(model, Quad2D) and MODELS["quad2d"] is Quad2D
    x = np.array([0.0, 0.0, 0.3, 3.0, 0.5, 0.1])
    u = np.array([2.0, 2.5])
    f = model.dynamics_array(x, u, np.array([0.1, -0.2]))
    m, l, J, g = 0.486, 0.25, 0.00383, 9.81
    expected = [3.0, 0.5, 0.1, -(4.5) * math.sin(0.3) / m + 0.1,
                4.5 * math.cos(0.3) / m - g - 0.2, l * (2.0 - 2.5) / J]
    np.testing.assert_allclose(f, expected, rtol=1e-13)


@pytest.mark.parametrize("index", [0, -1])
def test_no_simulation_leaves_its_funnel(library, index):
    """Monte Carlo of the true dynamics (worst-case, switching and constant
    disturbances on the disc) from the inlet boundary: no escape."""
    check = verify_funnel(library.funnels[index], model_for_library(library), samples=60,
                          seed=3, dt=2e-3)
    assert check.escapes == 0 and check.max_ratio < 1.0
    assert check.saturated_steps == 0


@pytest.fixture(scope="module")
def settings(library):
    return settings_from_config_text(library.config_yaml)


def test_the_forest_runs_along_x_between_floor_and_ceiling(settings):
    forest_settings, _ = settings
    forest = generate_forest(forest_settings, 42, progress_axis=0)
    assert forest.progress_axis == 0 and forest.lateral_axis == 1
    floor, ceiling = forest.lateral_bounds()
    assert floor == -0.5 * forest_settings.corridor_width_m and ceiling == -floor
    # The walls are z <= floor and z >= ceiling.
    np.testing.assert_allclose(forest.walls, [[0.0, 1.0, floor], [0.0, -1.0, -ceiling]])
    assert forest.goal == forest_settings.length_m
    if len(forest):
        assert np.all(forest.centers[:, 0] >= forest_settings.clear_zone_m)


def test_the_steady_cross_wind_pushes_down_for_a_flight_along_x(library):
    model = model_for_library(library)
    wind = Wind("right", model, seed=1)
    values = np.array([wind.theta(t, None) for t in np.linspace(0.0, 5.0, 200)])
    assert np.all(values[:, 1] < 0.0)  # right of +x is -z
    radius = model.disturbance_radius
    assert np.all(np.hypot(values[:, 0], values[:, 1]) <= radius + 1e-12)


@pytest.mark.parametrize("wind", ["zero", "random", "right", "adversarial"])
def test_a_flight_never_crashes_or_leaves_its_funnels(library, settings, wind):
    forest_settings, flight_settings = settings
    forest = generate_forest(forest_settings, 42, progress_axis=0)
    log = Flight(library, forest, flight_settings, "funnel", wind, seed=7).run()
    assert log.outcome not in ("collision", "left_forest", "error")
    assert log.funnel_exits == 0 and log.funnel_exits_fine == 0
    assert log.min_clearance > 0.0 and log.min_wall_clearance > 0.0
    assert log.saturated_steps == 0
    assert log.columns[:7] == ("t", "x", "z", "theta", "xdot", "zdot", "thetadot")
    if wind == "zero":
        assert log.outcome == "goal"
