"""Outside ``models/`` and the workspace, no code reads a position as the leading
states (issue 17, item 1): positions come from what the model declares
(``model.position``, ``Workspace.positions``, ``FunnelGeometry.positions``) and
the horizontal axes from the vertical one (``core.rigid.horizontal_axes``).

The source is read with :mod:`ast`: every subscript with a slice ``:2`` or
``:3`` (also ``0:2``, in any position of the index, as in ``[..., :2]`` or
``[:2, :2]``) is a finding, unless it is on the allow-list below, each entry
with the reason it is not a position.  Entries are keyed by file name (not
path, so that moving a module into a package keeps them) and the source line.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "funnelkit"
#: Where positions may be read as state indices: the models declare them, the
#: workspace reads them once for everyone else.
EXEMPT = ("models/", "online/world/workspace.py")
#: Slice ends that would read a 2-D or a 3-D position as the leading coordinates.
POSITION_DIMENSIONS = (2, 3)

#: shift.py is planar: ``flight.shift`` is refused for a 3-D library.
PLANAR_SHIFT = "shift.py is planar only (no 3-D shift): "

#: (file name, source line) -> why this slice is not a position.
ALLOWED = {
    ("quadratic.py", "l_in, l_out, mu = multipliers[:3]"):
        "the three S-procedure multipliers of a certificate, not coordinates",
    ("sections.py", "out_G[i, :, :3] = g @ Q"):
        "reduce_whitening: the (at most) three coordinates of the QR basis of QP (7)",
    ("sections.py", "out_d[i, :3] = Q.T @ v"):
        "reduce_whitening: the same three basis coordinates, for d",
    ("placement.py", "R[:2, :2] = rotation(angle)"):
        "the turn block of Placement (the turned axes, the plane's or the horizontal "
        "ones of a z-up workspace); Placement carries no vertical axis to ask, and the "
        "yaw-placement work replaces it by core.RigidMotion",
    ("placement.py", "R[:2, :2] = rotation(self.sense * self.turn)"):
        "as above: Placement.vector_to_world's turn block",
    ("placement.py", "R[:2, :2] = rotation(-self.sense * self.turn)"):
        "as above: Placement.vector_to_own's turn block",
    ("placement.py", "R[:2, :2] = rotation(sense * turn)"):
        "as above: motion_of's turn block (the RigidMotion it makes carries the axis)",
    ("shift.py", 'return eq[:, :3], -eq[:, 3]'):
        PLANAR_SHIFT + "the planar shift's half-planes (a, b, c) in (dx, dy, turn)",
    ("shift.py", 'return cls(o, o + sections.delta[row][valid][:, :2], sections.W[row][valid],'):
        PLANAR_SHIFT + "the 2-D sections' planar chord",
    ("shift.py", 'return (corners, trees.pack[..., 5:7] @ R.T, trees.pack[..., 0:2] @ R.T,'):
        PLANAR_SHIFT + "the 2-D tree pack's planar centres",
    ("shift.py", 'pick = np.argmin(need - dirs @ v[:2], axis=1)  # the largest slack at v'):
        PLANAR_SHIFT + "the planar shift's translation part",
    ("shift.py", 't = rotation(-placement.turn) @ v[:2]  # own frame -> world'):
        PLANAR_SHIFT + "the planar shift's translation part",
    ("shift.py", 'nodes["end"][sel, :2] = motion(nodes["end"][sel, :2])'):
        PLANAR_SHIFT + "the planar poses (x, y) of the shifted successors",
}


def _is_position_slice(node: ast.AST) -> bool:
    if not isinstance(node, ast.Slice) or node.step is not None:
        return False
    starts_at_zero = node.lower is None or (
        isinstance(node.lower, ast.Constant) and node.lower.value == 0)
    return (starts_at_zero and isinstance(node.upper, ast.Constant)
            and node.upper.value in POSITION_DIMENSIONS)


def position_slices(source: str) -> list[tuple[int, str]]:
    """``(line, source line)`` of every subscript of ``source`` with a position slice."""
    lines = source.splitlines()
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Subscript):
            continue
        index = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        if any(_is_position_slice(part) for part in index):
            found.append((node.lineno, lines[node.lineno - 1].strip()))
    return sorted(set(found))


def package_findings() -> list[tuple[str, int, str]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if any(rel.startswith(prefix) for prefix in EXEMPT):
            continue
        out += [(rel, line, text) for line, text in position_slices(path.read_text())]
    return out


def test_the_scanner_finds_every_spelling_of_a_position_slice():
    source = "\n".join([
        "a = x[:2]", "b = x[:, :2]", "c = x[..., :2]", "d = S[:2, :2]", "e = x[0:2]",
        "f = x[:3]", "x[:2] = p",
        "g = x[:n]", "h = x[1:3]", "i = x[2]", "j = x[:, 2]", "k = x[::2]", "m = x[:4]",
    ])
    assert [line for line, _ in position_slices(source)] == [1, 2, 3, 4, 5, 6, 7]


def test_no_position_slices_outside_the_models_and_the_workspace():
    findings = [f"funnelkit/{rel}:{line}: {text}" for rel, line, text in package_findings()
                if (Path(rel).name, text) not in ALLOWED]
    assert not findings, (
        "positions read as the leading states; ask the model or the workspace for its "
        "position coordinates instead (or, if this is not a position, add the line to "
        "ALLOWED with the reason):\n" + "\n".join(findings))


def test_every_allowed_line_is_still_there():
    """A stale entry would silently allow a new slice on a line that says the same."""
    present = {(Path(rel).name, text) for rel, _, text in package_findings()}
    assert not set(ALLOWED) - present, sorted(set(ALLOWED) - present)
