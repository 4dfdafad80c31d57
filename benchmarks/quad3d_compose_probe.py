"""Build single quad3d funnels from a config and say how far each is from
composing: the scale by which the common inlet's projection (over the placed
coordinates) would have to grow to hold the funnel's outlet projection
(<= 1 composes under condition (4)), with the chord term and build figures.
Asserts nothing.

    python benchmarks/quad3d_compose_probe.py configs/quad3d.yaml [name ...]

``PROBE_SAVE=folder`` pickles each funnel there.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from funnelkit.config.build import make_model, parse_config  # noqa: E402
from funnelkit.offline.build import FunnelJob, build_one  # noqa: E402
from funnelkit.offline.composability import inlet_projection, outlet_projection  # noqa: E402


def turned_outlet(funnel, model):
    """The funnel with its outlet turned about z back to the inlet's heading (the
    placement a turn needs, written on another branch), and the kept coordinates
    then (the heading is placed too); the funnel itself when it ends at yaw 0."""
    import dataclasses

    h = model.heading_index
    delta = float(funnel.x0[-1][h] - funnel.x0[0][h])
    if abs(delta) < 1e-12:
        return funnel, None
    c, s = np.cos(delta), np.sin(delta)
    R = np.eye(model.n_states)  # deviation of the turned state = R xbar
    for i, j in ((0, 1),) + tuple(v[:2] for v in model.position_vectors):
        R[np.ix_((i, j), (i, j))] = [[c, s], [-s, c]]
    R_inv = np.linalg.inv(R)
    S = funnel.S.copy()
    S[-1] = R_inv.T @ funnel.S[-1] @ R_inv
    x0 = funnel.x0.copy()
    x0[-1] = funnel.x0[0] + R @ (funnel.x0[-1] - funnel.x0[0])
    x0[-1][h] = funnel.x0[0][h]
    heading = np.zeros(model.n_states, bool)
    heading[h] = True
    return dataclasses.replace(funnel, S=S, x0=x0), heading


def projection_scale(funnel, model, placement) -> float:
    """Smallest s with the outlet's projection inside s times the inlet's (for a
    turn, after turning the outlet back to the inlet's heading)."""
    funnel, heading = turned_outlet(funnel, model)
    keep = ~model.shifted_coordinates(placement)
    if heading is not None:
        keep &= ~heading
    A_out, _ = outlet_projection(funnel, keep)
    A_in, _ = inlet_projection(funnel, keep)
    L = np.linalg.cholesky(np.linalg.inv(A_out))
    return float(np.sqrt(np.max(np.linalg.eigvalsh(L.T @ A_in @ L))))


def main(argv) -> None:
    path, names = argv[0], argv[1:]
    save = os.environ.get("PROBE_SAVE")
    text = Path(path).read_text()
    config = parse_config(text)
    model = make_model(config)
    specs = config.trajectories.library
    for index, spec in enumerate(specs):
        if names and spec.name not in names:
            continue
        start, cpu = time.perf_counter(), time.process_time()
        try:
            funnel = build_one(FunnelJob(text, index)).funnel
        except Exception as exc:  # a probe: report and go on
            print(f"{spec.name}: REFUSED after {time.perf_counter() - start:.0f} s: {exc}")
            continue
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        if save:
            import pickle
            Path(save).mkdir(exist_ok=True)
            (Path(save) / f"{spec.name}.pkl").write_bytes(pickle.dumps(funnel))
        scale = projection_scale(funnel, model, config.placement)
        inlet, outlet = funnel.half_widths(0), funnel.half_widths(len(funnel.t) - 1)
        print(f"{spec.name}: {wall:.0f} s wall {cpu:.0f} s cpu, {len(funnel.t) - 1} intervals, "
              f"verified {funnel.verified}, outlet/inlet projection scale {scale:.3f}, "
              f"max roll {np.max(np.abs(funnel.x0[:, 3])):.3f}, "
              f"remainder max {np.max(funnel.diagnostics['remainder']):.3g}")
        print("   outlet/inlet half-widths: " + " ".join(
            f"{n}={o / i:.2f}" for n, o, i in zip(model.state_names, outlet, inlet)))


if __name__ == "__main__":
    main(sys.argv[1:])
