"""3-D forests: the seeded generator, the grid's range queries, the version-2 file
format (round trip, hostile input, a forest of the wrong dimension)."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from funnelkit.core.errors import LibraryFormatError
from funnelkit.online.world.forest3d import Forest3D, Forest3DSettings, generate_forest3d
from funnelkit.online.world.forestio import (
    forest_from_dict,
    forest_to_dict,
    load_forest,
    save_forest,
)

CUBE = [[x, y, z] for x in (9.0, 11.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)]


def forest3d_dict(**change):
    data = {"format": "funnelkit.forest", "format_version": 2, "dimension": 3, "goal": 30.0,
            "bounds": [-2.0, 30.0, -6.0, 6.0, -3.0, 3.0], "obstacles": [{"vertices": CUBE}]}
    data.update(change)
    return data


@pytest.fixture(scope="module")
def forest():
    return generate_forest3d(Forest3DSettings(density_per_m2=0.15), seed=3)


def test_generation_is_seeded_and_has_trunks_and_obstacles_at_heights(forest):
    again = generate_forest3d(Forest3DSettings(density_per_m2=0.15), seed=3)
    assert len(forest) == len(again) > 20
    for a, b in zip(forest.obstacles, again.obstacles):
        assert np.array_equal(a.vertices, b.vertices)
    floor, ceiling = forest.bounds[4], forest.bounds[5]
    full = (forest.box_lo[:, 2] == floor) & (forest.box_hi[:, 2] == ceiling)
    assert 0 < full.sum() < len(forest)  # trunks, and branches spanning part of the height
    assert np.any(forest.box_lo[:, 2] > floor) and np.any(forest.box_hi[:, 2] < ceiling)
    assert np.all(forest.box_lo[:, 0] >= Forest3DSettings().clear_zone_m - 2.5)
    assert forest.wall_distance(np.zeros(3)) > 0  # the start is inside every wall


def test_density_is_obstacles_per_square_metre_of_floor():
    s = Forest3DSettings(density_per_m2=0.2, length_m=104.0, width_m=50.0)
    counts = [len(generate_forest3d(s, seed)) for seed in range(5)]
    assert abs(np.mean(counts) - 0.2 * 100.0 * 50.0) < 4 * math.sqrt(1000 / 5)


def test_range_queries_match_brute_force(forest):
    rng = np.random.default_rng(0)
    for _ in range(40):
        p = rng.uniform([-2, -6, -3], [40, 6, 3])
        r = rng.uniform(0.5, 8.0)
        want = np.flatnonzero(np.linalg.norm(forest.centers - p, axis=1) - forest.radii <= r)
        assert np.array_equal(forest.within(p, r), want)


def test_walls_are_floor_ceiling_sides_and_the_start_edge(forest):
    inside = np.array([5.0, 0.0, 0.0])
    for k, row in enumerate(forest.walls):
        n, b = row[:3], row[3]
        assert n @ inside > b  # the start is outside every wall's half-space
    assert len(forest.walls) == 5
    assert forest.wall_distance([-2.0, 0.0, 0.0]) == 0.0  # on the start edge
    assert forest.wall_distance([50.0, 0.0, 0.0]) > 0.0  # beyond the goal: no wall


def test_round_trip(tmp_path, forest):
    path = tmp_path / "f3.json"
    save_forest(forest, path)
    back = load_forest(path, dimension=3)
    assert isinstance(back, Forest3D) and back.bounds == forest.bounds and back.goal == forest.goal
    for a, b in zip(forest.obstacles, back.obstacles):
        assert np.array_equal(a.vertices, b.vertices)
    assert forest_to_dict(back) == json.loads(path.read_text())


def test_a_forest_of_the_other_dimension_is_refused_in_one_line(tmp_path, forest):
    path = tmp_path / "f3.json"
    save_forest(forest, path)
    with pytest.raises(LibraryFormatError, match="3-D forest.*flies in 2-D") as info:
        load_forest(path)  # a 2-D model's reader, the default
    assert "\n" not in str(info.value) and info.value.exit_code == 2
    flat = {"format": "funnelkit.forest", "format_version": 1, "goal_y": 30.0,
            "bounds": [-10.0, 10.0, 0.0, 30.0], "obstacles": []}
    with pytest.raises(LibraryFormatError, match="2-D forest.*flies in 3-D"):
        forest_from_dict(flat, "f.json", dimension=3)
    assert isinstance(forest_from_dict(forest3d_dict(), "f.json", dimension=None), Forest3D)


FLAT = [[x, y, 0.0] for x in (0, 1) for y in (0, 1)]
HOSTILE = [
    ("dimension", 2), ("dimension", "3"), ("dimension", True), ("goal", -1.0),
    ("goal", math.inf), ("goal", "far"), ("bounds", [0, 1, 2]),
    ("bounds", [1.0, 30.0, -6, 6, -3, 3]), ("bounds", [-2, 30, -6, 6, 0.5, 3]),
    ("bounds", [-2, 20, -6, 6, -3, 3]), ("bounds", [-2, 30, -6, 6, -3, True]),
    ("progress_axis", "z"), ("obstacles", {}), ("obstacles", [{"vertices": FLAT}]),
    ("obstacles", [{"vertices": CUBE[:3]}]), ("obstacles", [{"vertices": [[0, 0], [1, 1]]}]),
    ("obstacles", [{"vertices": CUBE, "colour": 1}]),
    ("obstacles", [{"vertices": [[0, 0, 1e7]] + CUBE}]),
    ("obstacles", [{"vertices": [[0, 0, math.nan]] + CUBE}]),
    ("obstacles", [{"vertices": CUBE * 9}]), ("extra", 1),
]


@pytest.mark.parametrize("key, value", HOSTILE)
def test_a_hostile_3d_forest_value_is_refused_naming_its_key(key, value):
    with pytest.raises(LibraryFormatError) as info:
        forest_from_dict(forest3d_dict(**{key: value}), "f.json", dimension=3)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    assert key in message or (key == "obstacles" and "obstacles[0]" in message), message


@pytest.mark.parametrize("missing", ["dimension", "goal", "bounds", "obstacles"])
def test_a_missing_3d_key_is_named(missing):
    data = forest3d_dict()
    del data[missing]
    with pytest.raises(LibraryFormatError, match=f'"{missing}"'):
        forest_from_dict(data, "f.json", dimension=3)


JSON = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers()
                    | st.text(max_size=5), lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=10)


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(["dimension", "goal", "bounds", "obstacles", "progress_axis"]),
       value=JSON)
def test_any_json_in_place_of_a_3d_value_loads_or_is_a_one_line_refusal(key, value):
    data = copy.deepcopy(forest3d_dict(**{key: value}))
    try:
        forest_from_dict(data, "f.json", dimension=3)
    except LibraryFormatError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400


def test_fly_refuses_a_3d_forest_for_a_2d_library_in_one_line(tmp_path, capsys):
    from hostile_helpers import assert_refused, run_cli, write_tiny_library

    library = tmp_path / "tiny.h5"
    write_tiny_library(library)
    path = tmp_path / "f3.json"
    path.write_text(json.dumps(forest3d_dict()))
    code, _, err = run_cli(capsys, "fly", "--library", library, "--forest", path,
                           "--out", tmp_path / "run")
    assert_refused(code, err, 2, "3-D forest", "flies in 2-D")
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("change, key", [
    ({"height_m": -1.0}, "height_m"), ({"start_height_m": 7.0}, "start_height_m"),
    ({"density_per_m2": 1e3}, "density_per_m2"), ({"vertices": (3, 65)}, "vertices"),
    ({"trunk_radius_m": (0.5, 0.2)}, "trunk_radius_m"), ({"clear_zone_m": 50.0}, "clear_zone_m"),
])
def test_bad_generator_settings_are_refused_naming_the_key(change, key):
    from funnelkit.core.errors import ConfigError

    with pytest.raises(ConfigError, match=f"forest.{key}"):
        Forest3DSettings(**change)
