"""The Python API (funnelkit.api): the README's example runs as written, and its
answers agree with computations made here from the stored arrays."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import funnelkit

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "libraries" / "plane2d.h5"
SMALL = ROOT / "configs" / "small.yaml"
START = np.array([0.0, 0.0, math.pi / 2, 0.0])
#: Agreement of the API with the independent computations below (relative).
AGREE_TOL = 1e-9
#: States this close to the funnel's boundary (in V/rho) are not asked about.
BOUNDARY_GAP = 1e-6
#: Dense sampling of a funnel: times per second, and points per section boundary.
TIMES_PER_S, ANGLES = 2000, 128


def square(cx, cy, half=1.0):
    return np.array([[cx - half, cy - half], [cx + half, cy - half],
                     [cx + half, cy + half], [cx - half, cy + half]])


OBSTACLES = [square(0.0, 8.0), square(4.0, 14.0)]
WALLS = (-15.0, 15.0)


@pytest.fixture(scope="module")
def library():
    return funnelkit.load(LIBRARY)


@pytest.fixture(scope="module")
def planner(library):
    return funnelkit.Planner(library)


# -- independent computations, from the stored arrays and the placement's definition --

def rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def to_own(placed, x):
    """``p_own = R(turn) (p - position) + start``, ``psi_own = psi - turn`` (see placement)."""
    p = placed.placement
    own = np.array(x, dtype=float)
    own[:2] = rot(p.turn) @ (own[:2] - p.position) + p.start
    own[2] -= p.turn
    return own


def to_world(placed, own):
    p = placed.placement
    x = np.array(own, dtype=float)
    x[..., :2] = (x[..., :2] - p.start) @ rot(-p.turn).T + p.position
    x[..., 2] += p.turn
    return x


def at(funnel, name, t):
    """Field ``name`` at time(s) ``t``, each entry interpolated by np.interp."""
    data = getattr(funnel, name)
    flat = data.reshape(len(funnel.t), -1)
    values = np.stack([np.interp(t, funnel.t, flat[:, k]) for k in range(flat.shape[1])], axis=-1)
    return values.reshape(np.shape(t) + data.shape[1:])


def deviation(funnel, own, t):
    xbar = own - at(funnel, "x0", t)
    xbar[2] = (xbar[2] + math.pi) % (2.0 * math.pi) - math.pi
    return xbar


# -- the README -----------------------------------------------------------------------

def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Use it from your own code\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the README section has no python block"
    return blocks[0]


def test_the_readme_example_runs_and_loads_no_offline_code(tmp_path):
    script = readme_example() + """
import sys as _sys
try:
    funnelkit.build(str(__import__("pathlib").Path("no-such-config.yaml")), "out.h5")
except funnelkit.FunnelkitError as _exc:
    print("BUILD", type(_exc).__name__)
print("BAD", sorted(m for m in _sys.modules if m.split(".")[0] in ("casadi", "cvxpy", "clarabel")
                    or m.startswith("funnelkit.offline")))
"""
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120)  # from anywhere: the library by name
    assert result.returncode == 0, result.stderr
    assert "guaranteed" in result.stdout and result.stdout.count("flew ") == 3, result.stdout
    assert "BUILD ConfigError" in result.stdout, result.stdout
    assert "BAD []" in result.stdout, result.stdout


def test_the_package_exports_the_api():
    for name in funnelkit.__all__:
        assert getattr(funnelkit, name) is not None
    assert funnelkit.Planner is funnelkit.api.Planner
    assert issubclass(funnelkit.ArgumentError, funnelkit.FunnelkitError)


# -- contains and control -------------------------------------------------------------

def placed_funnels(library, rng, count=12):
    """Funnels of the library placed at random poses (and heading rates)."""
    out = []
    for _ in range(count):
        name = library.names[int(rng.integers(len(library)))]
        pose = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-4, 4),
                         rng.uniform(-0.2, 0.2)])
        out.append(library.place(name, pose))
    return out


def section_point(S, rho, scale, rng):
    """A random deviation with ``xbar' S xbar = scale^2 rho``."""
    z = rng.standard_normal(len(S))
    return scale * math.sqrt(rho) * np.linalg.solve(np.linalg.cholesky(S).T, z / np.linalg.norm(z))


def test_contains_agrees_with_v_below_rho(library):
    rng = np.random.default_rng(7)
    asked = inside = 0
    for placed in placed_funnels(library, rng):
        f = placed.funnel
        for _ in range(40):
            t = rng.uniform(0.0, f.duration) if rng.random() < 0.8 else float(rng.choice(f.t))
            S, rho = at(f, "S", t), float(at(f, "rho", t))
            scale = rng.uniform(0.2, 1.8)
            x = to_world(placed, at(f, "x0", t) + section_point(S, rho, scale, rng))
            xbar = deviation(f, to_own(placed, x), t)
            value = float(xbar @ S @ xbar)
            assert value / rho == pytest.approx(scale**2, rel=AGREE_TOL)
            assert placed.ratio(x, t) == pytest.approx(value / rho, rel=AGREE_TOL)
            # The package's own Funnel.value, at the state moved by Placement.to_own.
            own_value = f.value(placed.placement.to_own(x), t)
            assert own_value == pytest.approx(value, rel=AGREE_TOL)
            if abs(scale**2 - 1.0) > BOUNDARY_GAP:
                asked += 1
                inside += scale < 1.0
                assert placed.contains(x, t) == (value <= rho)
                assert placed.contains(x, t) == (own_value <= f.interpolate("rho", t))
    assert 0.2 * asked < inside < 0.8 * asked  # both answers were asked for


def test_control_is_the_feedback_law_then_clipped(library):
    rng = np.random.default_rng(3)
    lo, hi = np.array(library.data.input_min), np.array(library.data.input_max)
    inside = 0
    for placed in placed_funnels(library, rng, count=6):
        f = placed.funnel
        for i in range(0, len(f.t), 7):
            own = f.x0[i] + section_point(f.S[i], f.rho[i], rng.uniform(0.2, 1.5), rng)
            x = to_world(placed, own)
            xbar = own - f.x0[i]
            expected = f.u0[i] - f.K[i] @ xbar
            np.testing.assert_allclose(placed.control(x, f.t[i], clip=False), expected,
                                       rtol=AGREE_TOL, atol=AGREE_TOL)
            np.testing.assert_allclose(placed.control(x, f.t[i]), np.clip(expected, lo, hi),
                                       rtol=AGREE_TOL, atol=AGREE_TOL)
            if placed.contains(x, f.t[i]):  # the library keeps demands inside within limits
                inside += 1
                assert np.all((lo <= expected) & (expected <= hi))
        # Between samples: the arrays interpolated.
        t = 0.5 * (f.t[3] + f.t[4])
        own = at(f, "x0", t) + np.array([0.1, -0.2, 0.05, 0.1])
        expected = at(f, "u0", t) - at(f, "K", t) @ deviation(f, own, t)
        np.testing.assert_allclose(placed.control(to_world(placed, own), t, clip=False),
                                   expected, rtol=AGREE_TOL, atol=AGREE_TOL)
        # Far outside the funnel the demand exceeds the limits and the plant's input is clipped.
        far = to_world(placed, f.x0[0] + np.array([0.0, 0.0, 0.0, 50.0]))
        demand = placed.control(far, 0.0, clip=False)
        assert np.any((demand < lo) | (demand > hi))
        np.testing.assert_array_equal(placed.control(far, 0.0), np.clip(demand, lo, hi))
    assert inside > 10


def test_nominal_state_is_the_placed_trajectory(library):
    placed = library.place("left30", [3.0, -2.0, 2.0, 0.0])
    f = placed.funnel
    np.testing.assert_allclose(placed.nominal_state(0.0)[:3], [3.0, -2.0, 2.0], atol=1e-12)
    for i in (5, 40, len(f.t) - 1):
        np.testing.assert_allclose(placed.nominal_state(f.t[i]), to_world(placed, f.x0[i]),
                                   atol=1e-9)
        assert placed.ratio(placed.nominal_state(f.t[i]), f.t[i]) == pytest.approx(0.0, abs=1e-12)


# -- replanning -----------------------------------------------------------------------

def dense_hits(placed, obstacles) -> int:
    """Sampled points where the placed funnel meets an obstacle: the boundaries
    and centres of its position sections at many times inside an obstacle, or
    an obstacle's vertex inside a section."""
    f = placed.funnel
    angles = np.linspace(0.0, 2.0 * np.pi, ANGLES, endpoint=False)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    times = np.linspace(0.0, f.duration, int(TIMES_PER_S * f.duration) + 1)
    W = at(f, "rho", times)[:, None, None] * np.linalg.inv(at(f, "S", times))[:, :2, :2]
    centre = at(f, "x0", times)[:, :2]  # own frame
    boundary = centre[:, None] + np.einsum("ak,tjk->taj", circle, np.linalg.cholesky(W))
    own = np.concatenate([centre[:, None], boundary], axis=1).reshape(-1, 2)
    world = to_world(placed, np.hstack([own, np.zeros((len(own), 2))]))[:, :2]
    hits = 0
    for poly in obstacles:
        edges = np.roll(poly, -1, axis=0) - poly
        normal = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # outward (counter-clockwise)
        offset = np.einsum("pkd,kd->pk", world[:, None, :] - poly[None], normal)
        hits += int(np.sum(np.all(offset <= 0.0, axis=1)))
        vertex = np.array([to_own(placed, np.r_[v, 0.0, 0.0])[:2] for v in poly])
        rel = vertex[None] - centre[:, None]  # (T, k, 2)
        hits += int(np.sum(np.einsum("tvi,tij,tvj->tv", rel, np.linalg.inv(W), rel) <= 1.0))
    return hits


def test_the_first_funnel_misses_the_obstacles(library, planner):
    rng = np.random.default_rng(11)
    cases = [OBSTACLES] + [
        [square(rng.uniform(-6, 6), rng.uniform(5, 20), rng.uniform(0.5, 1.5)) for _ in range(4)]
        for _ in range(3)
    ]
    for obstacles in cases:
        plan = planner.replan(START, obstacles, WALLS)
        assert plan is not None
        first = plan.first
        assert first.certified and not any(f.certified for f in plan.funnels[1:])
        assert first.contains(START, 0.0)
        assert planner.is_clear(first, obstacles, WALLS)
        assert dense_hits(first, obstacles) == 0
        np.testing.assert_allclose(
            [f.start_time for f in plan.funnels],
            np.cumsum([0.0] + [f.duration for f in plan.funnels[:-1]]),
        )
    # The straight funnel, through the first square, is not clear, and sampling agrees.
    straight = library.place("straight", START)
    assert not planner.is_clear(straight, OBSTACLES)
    assert dense_hits(straight, OBSTACLES) > 0
    assert planner.replan(START, OBSTACLES, WALLS).first.name != "straight"


def test_the_plan_does_not_depend_on_obstacle_order(planner):
    obstacles = OBSTACLES + [square(-5.0, 12.0, 0.8)]
    a = planner.replan(START, obstacles, WALLS)
    b = planner.replan(START, obstacles[::-1], WALLS)
    assert a.names == b.names
    assert [f.placement for f in a.funnels] == [f.placement for f in b.funnels]


def test_replan_is_none_when_a_wall_of_obstacles_blocks_everything(planner):
    row = [square(x, 6.0) for x in np.arange(-31.0, 32.0, 2.0)]
    assert planner.replan(START, [], None) is not None
    assert planner.replan(START, row, None) is None
    # The side walls alone, closer than any funnel's width, block everything too.
    assert planner.replan(START, [], (-0.05, 0.05)) is None
    # A state in no funnel's inlet (heading rate far off) has no plan either.
    assert planner.replan(START + np.array([0.0, 0.0, 0.0, 3.0]), [], None) is None


def test_planner_settings_come_from_the_library_and_keywords(library):
    stored = funnelkit.Planner(library).settings
    assert (stored.horizon, stored.preview) == (2, 1)
    one = funnelkit.Planner(library, horizon=1, preview=0, look_ahead="nominal")
    plan = one.replan(START, OBSTACLES, WALLS)
    assert len(plan.funnels) == 1 and not plan.guaranteed
    assert one.settings.objective == stored.objective


# -- errors ---------------------------------------------------------------------------

def one_line(excinfo, *words):
    message = str(excinfo.value)
    assert "\n" not in message and isinstance(excinfo.value, funnelkit.FunnelkitError)
    for word in words:
        assert word in message, message


def test_bad_arguments_are_one_line_errors(library, planner, tmp_path):
    placed = library.place(0, START)
    cases = [
        (lambda: funnelkit.load(tmp_path / "missing.h5"), funnelkit.LibraryFormatError,
         "no such file"),
        (lambda: planner.replan(START, [OBSTACLES[0], OBSTACLES[1][::-1]]), funnelkit.PolygonError,
         "obstacles[1]", "counter-clockwise"),
        (lambda: planner.replan(START, 5), funnelkit.ArgumentError, "obstacles"),
        (lambda: planner.replan(START[:3], OBSTACLES), funnelkit.ArrayValidationError, "state"),
        (lambda: planner.replan(START, OBSTACLES, (5.0, -5.0)), funnelkit.ArgumentError,
         "walls"),
        (lambda: placed.contains(START, placed.duration + 0.1), funnelkit.ArgumentError,
         "'t'"),
        (lambda: placed.control(START, float("nan")), funnelkit.ArgumentError, "'t'"),
        (lambda: placed.contains([0.0, 0.0, float("nan"), 0.0], 0.0),
         funnelkit.ArrayValidationError, "finite"),
        (lambda: library.place("sideways", START), funnelkit.ArgumentError, "funnel"),
        (lambda: library.place(len(library), START), funnelkit.ArgumentError, "funnel"),
        (lambda: funnelkit.Planner(library, horizon=9), funnelkit.ArgumentError, "horizon"),
        (lambda: funnelkit.Planner(library, look_ahead="up"), funnelkit.ArgumentError,
         "look_ahead"),
        (lambda: funnelkit.Planner(library.data), funnelkit.ArgumentError, "library"),
        (lambda: planner.is_clear("straight", OBSTACLES), funnelkit.ArgumentError, "funnel"),
        (lambda: funnelkit.build(SMALL, tmp_path / "x.h5", jobs=0), funnelkit.ArgumentError,
         "jobs"),
        (lambda: funnelkit.build(tmp_path / "none.yaml", tmp_path / "x.h5"),
         funnelkit.FunnelkitError),
        (lambda: funnelkit.build(SMALL, tmp_path), funnelkit.OutputError, "folder"),
    ]
    for call, kind, *words in cases:
        with pytest.raises(kind) as excinfo:
            call()
        one_line(excinfo, *words)
    assert not (tmp_path / "x.h5").exists()


# -- build: the wrapper around the offline stage (the stage itself is stubbed) ---------

def test_build_writes_what_the_stage_built_and_refuses_unverified(library, tmp_path,
                                                                  monkeypatch):
    import funnelkit.offline.build as stage

    built = {"library": library.data}
    monkeypatch.setattr(stage, "build_library", lambda cfg, **kw: (built["library"], {}))
    out = tmp_path / "lib.h5"
    again = funnelkit.build(SMALL, out)
    assert out.exists() and again.names == library.names and again.path == out
    for a, b in zip(again.data.funnels, library.data.funnels):
        np.testing.assert_array_equal(a.rho, b.rho)

    funnels = list(library.data.funnels)
    funnels[1] = dataclasses.replace(funnels[1], verified=False)
    built["library"] = dataclasses.replace(library.data, funnels=tuple(funnels))
    refused = tmp_path / "refused.h5"
    with pytest.raises(funnelkit.UnverifiedFunnelError) as excinfo:
        funnelkit.build(SMALL, refused)
    one_line(excinfo, funnels[1].name, "allow_unverified")
    assert not refused.exists()
    written = funnelkit.build(SMALL, refused, allow_unverified=True)
    assert not written.data.funnels[1].verified and written.data.funnels[0].verified


def test_the_cli_builds_through_the_same_function(library, tmp_path, monkeypatch, capsys):
    """``funnelkit build`` refuses an unverified library like the API (exit 3, one
    line naming the funnel and the flag, nothing written, the table still shown)
    and writes it with --allow-unverified, warning."""
    from hostile_helpers import run_cli

    import funnelkit.offline.build as stage
    from funnelkit.core.errors import EXIT_NUMERICAL

    funnels = list(library.data.funnels)
    funnels[1] = dataclasses.replace(funnels[1], verified=False)
    unverified = dataclasses.replace(library.data, funnels=tuple(funnels))
    timings = {"funnels_wall": 1.0, "composability": 0.5}
    monkeypatch.setattr(stage, "build_library", lambda cfg, **kw: (unverified, timings))
    out = tmp_path / "lib.h5"
    code, stdout, stderr = run_cli(capsys, "build", SMALL, "-o", out)
    assert code == EXIT_NUMERICAL and not out.exists()
    assert stderr.count("\n") == 1 and stderr.startswith("error: build: ")
    assert funnels[1].name in stderr and "--allow-unverified" in stderr
    assert funnels[0].name in stdout  # the summary table, printed before the refusal
    code, stdout, stderr = run_cli(capsys, "build", SMALL, "-o", out, "--allow-unverified")
    assert code == 0 and out.exists() and f"wrote {out}" in stdout
    assert f"warning: unverified funnel(s): {funnels[1].name}" in stderr
    assert not funnelkit.load(out).data.funnels[1].verified


# -- the start edge: the API plans as fly does -------------------------------------


def test_replan_with_walls_and_start_edge_plans_as_fly_does(library, planner):
    """``fly`` checks against ``TreeSet.of(forest)``: the forest's trees, its side
    walls and its start edge.  ``replan(walls=, start_edge=)`` with the forest's
    bounds must choose the same funnels at the same placements; without a
    start edge nothing is refused for reaching behind it (the placeholder
    forest's own bounds do not leak in)."""
    from funnelkit.online.planning.collision import TreeSet
    from funnelkit.online.world.forest import Forest

    forest = Forest(goal_y=60.0, bounds=(*WALLS, 0.0, 60.0), obstacles=tuple(OBSTACLES))
    trees = TreeSet.of(forest)
    assert len(trees.start_edge) == 1
    fly_planner = planner._planner
    edge_mattered = False
    for x in (START, [2.0, 0.5, 0.0, 0.0], [-3.0, 0.2, math.pi, 0.0],
              [1.0, 0.0, math.pi / 2 - 0.3, 0.0], [0.0, 3.0, math.pi / 2, 0.0],
              [0.0, -1.0, math.pi / 2, 0.0]):
        x = np.array(x, dtype=float)
        expected = fly_planner.replan(x, trees).plan
        plan = planner.replan(x, OBSTACLES, walls=WALLS, start_edge=0.0)
        if expected is None:
            assert plan is None
        else:
            assert [f.index for f in plan.funnels] == [s.funnel for s in expected.steps]
            for f, s in zip(plan.funnels, expected.steps):
                assert f.placement == s.placement
            assert plan.guaranteed == expected.guaranteed and plan.depth == expected.depth
            assert planner.is_clear(plan.first, OBSTACLES, walls=WALLS, start_edge=0.0)
        free = planner.replan(x, OBSTACLES, walls=WALLS)
        edge_mattered |= (free is None) != (plan is None) or (
            plan is not None and [f.index for f in free.funnels] != [f.index for f in plan.funnels]
        )
    assert edge_mattered  # behind the edge: fly refuses every plan, the API did not
    assert not len(funnelkit.api.known_obstacles(OBSTACLES, WALLS).start_edge)
    with pytest.raises(funnelkit.FunnelkitError, match="start_edge"):
        planner.replan(START, OBSTACLES, walls=WALLS, start_edge=float("nan"))
