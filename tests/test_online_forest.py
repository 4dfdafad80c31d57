"""Forests: generation, the JSON schema, polygon validation, sensing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.config.flight import (
    FlightSettings,
    ForestSettings,
    parse_flight_settings,
    parse_forest_settings,
    settings_from_config_text,
)
from funnelkit.core.errors import ConfigError, LibraryFormatError
from funnelkit.models import Plane2D, UncertaintyBounds
from funnelkit.online.world.forest import Forest, generate_forest
from funnelkit.online.world.forestio import forest_to_dict, load_forest, save_forest
from funnelkit.online.world.geometry import (
    PolygonError,
    distance_to_polygon,
    halfplanes,
    validate_polygon,
)
from funnelkit.online.world.sensing import Sensor, sees_along

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


def write_json(path, data):
    path.write_text(json.dumps(data))
    return path


def forest_dict(trees=(SQUARE,), **over):
    data = {
        "format": "funnelkit.forest",
        "format_version": 1,
        "goal_y": 50.0,
        "bounds": [-10.0, 10.0, 0.0, 50.0],
        "obstacles": [{"vertices": v} for v in trees],
    }
    data.update(over)
    return data


def test_same_seed_same_forest_and_different_seeds_differ():
    s = ForestSettings()
    a, b, c = generate_forest(s, 7), generate_forest(s, 7), generate_forest(s, 8)
    assert len(a) == len(b) and all(np.array_equal(p, q) for p, q in zip(a.obstacles, b.obstacles))
    assert len(a) != len(c) or not all(
        np.array_equal(p, q) for p, q in zip(a.obstacles, c.obstacles)
    )


def test_generated_trees_respect_the_settings():
    s = ForestSettings(
        density_per_m2=0.02, tree_radius_m=(0.4, 1.1), vertices=(5, 6), clear_zone_m=15.0
    )
    forest = generate_forest(s, 3)
    for v in forest.obstacles:
        validate_polygon(v)  # convex, counter-clockwise
        assert 5 <= len(v) <= 6
        assert v[:, 1].min() >= s.clear_zone_m - 1e-9
        centre = v.mean(axis=0)
        assert np.all(np.linalg.norm(v - centre, axis=1) <= 2 * 1.1 + 1e-9)
    assert forest.bounds == (-15.0, 15.0, 0.0, 100.0) and forest.goal_y == 100.0


def test_tree_count_is_poisson_with_the_configured_density():
    s = ForestSettings(density_per_m2=0.01)
    area = s.corridor_width_m * (s.length_m - s.clear_zone_m)
    counts = np.array([len(generate_forest(s, seed)) for seed in range(200)])
    mean = s.density_per_m2 * area
    # Poisson: mean = variance = 26.4; 200 draws put the sample mean within 4 sigma.
    assert abs(counts.mean() - mean) < 4 * math.sqrt(mean / len(counts))
    assert 0.5 * mean < counts.var() < 1.6 * mean


def test_json_round_trip_keeps_the_exact_schema(tmp_path):
    forest = generate_forest(ForestSettings(), 42)
    path = tmp_path / "f.json"
    save_forest(forest, path)
    data = json.loads(path.read_text())
    assert set(data) == {"format", "format_version", "goal_y", "bounds", "obstacles"}
    assert data["format"] == "funnelkit.forest" and data["format_version"] == 1
    assert all(set(o) == {"vertices"} for o in data["obstacles"])
    again = load_forest(path)
    assert again.goal_y == forest.goal_y and again.bounds == forest.bounds
    assert all(np.allclose(p, q) for p, q in zip(again.obstacles, forest.obstacles))
    assert forest_to_dict(again) == data


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(format="something.else"), "not a funnelkit forest"),
        (dict(format_version=2), "format_version 2"),
        (dict(goal_y="far"), "goal_y"),
        (dict(bounds=[0, 1, 2]), "bounds"),
        (dict(obstacles=[{"vertices": [[0, 0], [1, 0], [0.2, 0.2], [0, 1]]}]), "not convex"),
        (dict(obstacles=[{"vertices": SQUARE[::-1]}]), "clockwise"),
        (dict(obstacles=[{"vertices": [[0, 0], [1, 0]]}]), "at least 3"),
        (dict(obstacles=[{"vertices": [[0, 0], [1, "a"], [0, 1]]}]), "pairs of numbers"),
        (dict(obstacles=[{"corners": SQUARE}]), "vertices"),
        (dict(obstacles=[{"vertices": [[0, 0], [1, 0], [1, 1], [1, 1], [0, 1]]}]), "repeated"),
    ],
)
def test_bad_forests_are_refused_with_one_line(tmp_path, change, message):
    path = write_json(tmp_path / "bad.json", forest_dict(**change))
    with pytest.raises(LibraryFormatError) as info:
        load_forest(path)
    text = str(info.value)
    assert message in text and "\n" not in text and str(path) in text


def test_nan_malformed_missing_and_non_object_files(tmp_path):
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(forest_dict()).replace("50.0", "NaN", 1))
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "funnelkit.forest", ')
    missing = forest_dict()
    del missing["goal_y"]
    cases = {
        nan: "not a number",
        broken: "malformed JSON",
        write_json(tmp_path / "m.json", missing): "missing key",
        write_json(tmp_path / "list.json", [1, 2]): "JSON object",
        tmp_path / "absent.json": "no such forest file",
    }
    for path, message in cases.items():
        with pytest.raises(LibraryFormatError, match=message):
            load_forest(path)


def test_a_pentagram_winding_twice_is_not_convex():
    star = [[math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5)] for k in range(5)]
    with pytest.raises(PolygonError, match="not convex"):
        validate_polygon(star)


@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=20))
@settings(max_examples=60, deadline=None)
def test_polygon_distance_matches_dense_boundary_sampling(points):
    square = np.array(SQUARE) * 2.0 - 1.0
    p = np.array(points)
    d = distance_to_polygon(square, p)
    boundary = np.concatenate([np.linspace(square[k], square[(k + 1) % 4], 400) for k in range(4)])
    brute = np.min(np.linalg.norm(p[:, None] - boundary[None], axis=2), axis=1)
    inside = np.all(np.abs(p) <= 1.0, axis=1)
    assert np.allclose(np.where(inside, 0.0, brute), d, atol=5e-3)
    A, b = halfplanes(square)
    assert np.allclose(np.linalg.norm(A, axis=1), 1.0)


def test_sensor_sees_only_the_half_disc_ahead_and_remembers():
    tree = lambda x, y: np.array(SQUARE) * 0.5 + [x, y]  # noqa: E731
    forest = Forest(
        100.0, (-50, 50, 0, 100), (tree(0, 10), tree(0, -5), tree(0, 40), tree(19.8, 0))
    )
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])  # heading +y
    plane = Plane2D(UncertaintyBounds(10.0, 9.5, 10.5, -0.3, 0.3, "disc"))
    sensor = Sensor(forest, 20.0, plane)
    assert sorted(sensor.update(x)) == [0, 3]  # ahead within 20 m; behind and far are not
    assert sensor.update(x).size == 0  # already known
    assert sorted(sensor.update(np.array([0.0, 25.0, math.pi / 2, 0.0]))) == [2]
    assert sorted(sensor.indices) == [0, 2, 3]
    # psi = 0 flies -x: ahead is x <= 0 (the boundary line counts).
    minus_x = np.array([-1.0, 0.0])
    np.testing.assert_allclose(plane.sensor_direction([0.0, 0.0, 0.0, 0.0]), minus_x, atol=1e-15)
    assert sees_along(tree(0.5, 10), np.zeros(2), minus_x, 20.0) is False
    assert sees_along(tree(0.0, 10), np.zeros(2), minus_x, 20.0) is True
    assert sees_along(tree(-15.0, 0), np.zeros(2), minus_x, 20.0) is True


def test_settings_defaults_and_one_line_errors():
    forest, flight = settings_from_config_text("")
    assert forest == ForestSettings() and flight == FlightSettings()
    forest, flight = settings_from_config_text(
        "forest: {density_per_m2: 0.02}\nflight: {horizon: 1}"
    )
    assert forest.density_per_m2 == 0.02 and flight.horizon == 1
    for section, data, key in [
        (parse_forest_settings, {"density": 1}, "forest.density"),
        (parse_forest_settings, {"tree_radius_m": [2, 1]}, "forest.tree_radius_m"),
        (parse_forest_settings, {"vertices": 2}, "forest.vertices"),
        (parse_flight_settings, {"objective": "fast"}, "flight.objective"),
        (parse_flight_settings, {"control_rate_hz": -1}, "flight.control_rate_hz"),
        (parse_flight_settings, {"sim_step_s": 0.5}, "flight.sim_step_s"),
    ]:
        with pytest.raises(ConfigError) as info:
            section(data)
        assert info.value.key == key and "\n" not in str(info.value)
