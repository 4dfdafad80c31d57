"""The Python API with a 3-D library (model quad3d): the README's 3-D example runs
as written and keeps the body ball clear of what it was given (judged by an
independent distance), and the 3-D obstacles and walls mean what the README says.

The library is the shipped ``quad3d`` (it will be rebuilt with more funnels), so
nothing here names its funnels or counts them.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import funnelkit

ROOT = Path(__file__).resolve().parents[1]
#: Slack (m) on the independent body-ball clearance (the RK4 path is logged at
#: its steps; the certificate holds between them too).
CLEARANCE_TOL = 1e-9


def readme_example_3d() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("### In 3-D: the 12-state quadrotor\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the README's 3-D section has no python block"
    return blocks[0]


def box(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


@pytest.fixture(scope="module")
def library():
    return funnelkit.load("quad3d")


@pytest.fixture(scope="module")
def planner(library):
    return funnelkit.Planner(library, horizon=1, look_ahead="nominal")


def start_state():
    x = np.zeros(12)
    x[6] = 2.0
    return x


def test_the_readme_3d_example_runs_and_keeps_the_body_clear(tmp_path):
    check = """
import sys as _sys
_P = np.array(path)
_r = library.model.body_radius
for _lo, _hi in ((o.min(axis=0), o.max(axis=0)) for o in obstacles):
    _gap = np.linalg.norm(np.maximum(np.maximum(_lo - _P, _P - _hi), 0.0), axis=1)
    print("BOX", float(_gap.min() - _r))
_w = np.array(walls)
print("FLOOR", float((_P[:, 2] - _w[4]).min() - _r))
print("CEILING", float((_w[5] - _P[:, 2]).min() - _r))
print("SIDES", float(np.minimum(_P[:, 1] - _w[2], _w[3] - _P[:, 1]).min() - _r))
print("BAD", sorted(m for m in _sys.modules if m.split(".")[0] in ("casadi", "cvxpy", "clarabel")
                    or m.startswith("funnelkit.offline")))
"""
    result = subprocess.run([sys.executable, "-c", readme_example_3d() + check], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    flown = [line for line in out.splitlines() if line.startswith("flew ")]
    assert len(flown) == 3, out
    assert all(float(line.rsplit("V/rho = ", 1)[1]) <= 1.0 for line in flown), out
    gaps = [float(v) for v in re.findall(r"(?:BOX|FLOOR|CEILING|SIDES) (-?[\d.e+-]+)", out)]
    assert len(gaps) == 2 + 3 and min(gaps) > -CLEARANCE_TOL, out
    assert "BAD []" in out, out


def test_a_box_on_the_path_is_not_clear_and_a_far_one_is(library, planner):
    x = start_state()
    placed = library.place(0, x)
    end = placed.nominal_state(placed.duration)[:3]
    middle = placed.nominal_state(0.5 * placed.duration)[:3]
    on_path = box(middle - 0.1, middle + 0.1)
    far = box(end + [0.0, 20.0, 0.0], end + [1.0, 21.0, 1.0])
    assert not planner.is_clear(placed, [on_path])
    assert planner.is_clear(placed, [far])
    assert planner.is_clear(placed, [])


def test_the_floor_counts_with_the_body_radius(library, planner):
    x = start_state()
    placed = library.place(0, x)
    r = library.model.body_radius
    path = np.array([placed.nominal_state(t)[:3] for t in np.linspace(0, placed.duration, 50)])
    lo, hi = path.min(axis=0), path.max(axis=0)
    roomy = (lo[0] - 2.0, hi[0] + 10.0, lo[1] - 5.0, hi[1] + 5.0, lo[2] - 3.0, hi[2] + 3.0)
    assert planner.is_clear(placed, [], roomy)
    low_floor = roomy[:4] + (lo[2] - 0.5 * r, roomy[5])  # the floor inside the body ball
    assert not planner.is_clear(placed, [], low_floor)
    low_ceiling = roomy[:5] + (hi[2] + 0.5 * r,)
    assert not planner.is_clear(placed, [], low_ceiling)


def test_a_plan_in_3d_starts_where_the_state_is(library, planner):
    x = start_state()
    plan = planner.replan(x, [], (-2.0, 40.0, -6.0, 6.0, -3.0, 3.0))
    assert plan is not None and plan.first.certified
    assert plan.first.contains(x, 0.0)
    u = plan.first.control(x, 0.0)
    assert np.all(u >= library.input_min) and np.all(u <= library.input_max)


def test_3d_arguments_are_refused_in_one_line(planner):
    x = start_state()
    square = np.array([[5.0, -1.0], [6.0, -1.0], [6.0, 1.0], [5.0, 1.0]])
    for obstacles, walls, edge in (([square], None, None), ("boxes", None, None),
                                   ([], (0.0, 1.0), None), ([], (1.0, 0.0, -1, 1, -1, 1), None),
                                   ([], None, 0.0)):
        with pytest.raises(funnelkit.FunnelkitError) as caught:
            planner.replan(x, obstacles, walls, edge)
        assert "\n" not in str(caught.value)
