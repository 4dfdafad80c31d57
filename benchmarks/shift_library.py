"""Write a copy of a funnel library whose stored flight settings turn shifted
funnels on (``flight: {shift: true}``; the stored config is re-hashed, nothing
else changes), so that ``funnelkit evaluate`` can fly the same library with and
without shifting on the same forests.

    python benchmarks/shift_library.py libraries/plane2d.h5 /tmp/plane2d_shift.h5
"""

from __future__ import annotations

import hashlib
import shutil
import sys

import h5py
import yaml


def write_shift_copy(source: str, target: str) -> None:
    shutil.copyfile(source, target)
    with h5py.File(target, "r+") as f:
        config = yaml.safe_load(f.attrs["config_yaml"]) or {}
        config.setdefault("flight", {})["shift"] = True
        text = yaml.safe_dump(config, sort_keys=False)
        f.attrs["config_yaml"] = text
        # The copy's stored config changed (its flight section only; the funnels,
        # certificates and composability are the source's): re-hash it.
        f.attrs["config_sha256"] = hashlib.sha256(text.encode()).hexdigest()


if __name__ == "__main__":
    write_shift_copy(sys.argv[1], sys.argv[2])
