"""Is a refactor bit for bit?  Compare two library files, or two run folders.

Libraries: every dataset and attribute of the two HDF5 files, exactly (floats
by their bytes), except the wall-clock timings (``seconds*`` attributes and
``solve_time_s`` datasets), which are counted and left out.  Run folders
(``funnelkit fly --out``): ``flight.csv`` byte for byte and ``metrics.json`` key
by key, except ``plan_time_ms``.

    python benchmarks/check_bits_unchanged.py OLD.h5 NEW.h5
    python benchmarks/check_bits_unchanged.py OLD_RUN/ NEW_RUN/

Build OLD with the old code from a folder outside this tree (``python -m``
puts the current folder first on the path, ahead of ``PYTHONPATH``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py
import numpy as np

WALL_CLOCK_DATASETS = ("solve_time_s",)
WALL_CLOCK_METRICS = ("plan_time_ms",)


def _same_values(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "fc":
        return a.tobytes() == b.tobytes()
    return bool(np.array_equal(a, b))


def _wall_clock(name: str, attribute: str | None) -> bool:
    if attribute is not None:
        return attribute.startswith("seconds")
    return name.rsplit("/", 1)[-1] in WALL_CLOCK_DATASETS


def compare_libraries(old_path, new_path) -> tuple[int, int, list[str]]:
    """``(datasets compared, wall-clock entries left out, differences)``."""
    differences, left_out, count = [], 0, 0
    with h5py.File(old_path) as old, h5py.File(new_path) as new:

        def compare(name, a, b):
            nonlocal left_out, count
            for key in sorted(set(a.attrs) | set(b.attrs)):
                if key not in a.attrs or key not in b.attrs:
                    differences.append(f"{name or '/'}: attribute {key} only in one file")
                elif not _same_values(a.attrs[key], b.attrs[key]):
                    if _wall_clock(name, key):
                        left_out += 1
                    else:
                        differences.append(f"{name or '/'}: attribute {key} differs")
            if isinstance(a, h5py.Dataset):
                count += 1
                if not _same_values(a[()], b[()]):
                    if _wall_clock(name, None):
                        left_out += 1
                    else:
                        differences.append(f"{name}: dataset differs")

        def visit(name, a):
            b = new.get(name)
            if b is None:
                differences.append(f"{name}: only in {old_path}")
            else:
                compare(name, a, b)

        compare("", old, new)
        old.visititems(visit)
        new.visititems(lambda name, _: differences.append(f"{name}: only in {new_path}")
                       if old.get(name) is None else None)
    return count, left_out, differences


def compare_runs(old_dir, new_dir) -> list[str]:
    old_dir, new_dir = Path(old_dir), Path(new_dir)
    differences = []
    if (old_dir / "flight.csv").read_bytes() != (new_dir / "flight.csv").read_bytes():
        differences.append("flight.csv differs")
    old = json.loads((old_dir / "metrics.json").read_text())
    new = json.loads((new_dir / "metrics.json").read_text())
    for key in sorted(set(old) | set(new)):
        if key not in WALL_CLOCK_METRICS and old.get(key) != new.get(key):
            differences.append(f"metrics.json: {key} differs")
    return differences


def main(argv) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    old, new = argv
    if Path(old).is_dir():
        differences = compare_runs(old, new)
        print(f"{old} vs {new}: {len(differences)} differences")
    else:
        count, left_out, differences = compare_libraries(old, new)
        print(f"{count} datasets and every attribute compared; {left_out} wall-clock timings "
              f"left out; {len(differences)} differences")
    for line in differences:
        print(f"  {line}")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
