"""Check a ``shift-xyz-yaw`` library's composability relation with turns.

For every ordered pair ``(i, j)``: the closed form (condition (4) with ``j``
turned by ``i``'s nominal end yaw, :func:`composable_turned`) must give the
stored ``/composable`` entry; then an independent check: sampled states on the
boundary of ``i``'s outlet (``i`` placed at a random pose in the world), placed
into ``j`` as the flight places a successor (:meth:`FunnelGeometry.place_after`),
must lie in ``j``'s placed inlet (``V/rho <= 1``, evaluated by the placed track
on the world state) for every allowed pair; for a refused pair, the worst
sample's least ``V/rho`` over translations is reported (a value above 1 is a
witness).  Prints one line per funnel and a verdict; exit 1 on a disagreement.

    python benchmarks/check_turn_composability.py LIBRARY.h5 [--samples 2000]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

#: Slack on ``V/rho <= 1`` for a sampled boundary state (float rounding).
SAMPLE_TOL = 1e-9


def _boundary(funnel, rng, count):
    L = np.linalg.cholesky(funnel.S[-1] / funnel.rho[-1])
    u = rng.normal(size=(count, len(funnel.x0[-1])))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return funnel.x0[-1] + np.linalg.solve(L.T, u.T).T


def check(path: str, samples: int, seed: int = 0) -> int:
    from funnelkit.core.state_motion import StateMotion
    from funnelkit.library.io import read_library
    from funnelkit.models import model_for_library
    from funnelkit.offline.composability import composable_turned
    from funnelkit.online.planning.funnels import FunnelGeometry
    from funnelkit.online.planning.tracking import PlacedTrack

    library = read_library(path)
    if library.placement != "shift-xyz-yaw":
        print(f"{path}: placement {library.placement}, not shift-xyz-yaw")
        return 2
    model = model_for_library(library)
    geometry = FunnelGeometry(library)
    rng = np.random.default_rng(seed)
    funnels, bad = library.funnels, 0
    for i, f_i in enumerate(funnels):
        offset = np.zeros(model.n_states)
        offset[list(model.position)] = rng.normal(size=len(model.position)) * 10.0
        motion = StateMotion.turn(model, float(rng.uniform(-math.pi, math.pi)), offset)
        after = geometry.place(i, motion.apply(f_i.x0[0]))
        world = after.to_world(_boundary(f_i, rng, samples))
        worst_allowed, witnesses = 0.0, []
        for j, f_j in enumerate(funnels):
            closed, _ = composable_turned(f_i, f_j, library.placement, model)
            if closed != bool(library.composable[i, j]):
                print(f"  {f_i.name} -> {f_j.name}: stored {library.composable[i, j]}, "
                      f"closed form {closed}")
                bad += 1
            values = np.array([geometry.inlet_after(after, i, j, x) for x in world])
            if closed:
                placed = [geometry.place_after(after, i, j, x) for x in world[:20]]
                tracked = max(PlacedTrack(f_j, p).evaluate(x, 0.0)[0]
                              for p, x in zip(placed, world[:20]))
                worst = max(float(values.max()), tracked)
                worst_allowed = max(worst_allowed, worst)
                if worst > 1.0 + SAMPLE_TOL:
                    print(f"  {f_i.name} -> {f_j.name}: allowed, but a sample has V/rho "
                          f"{worst:.6g}")
                    bad += 1
            else:
                witnesses.append(f"{f_j.name} {values.max():.3g}")
        print(f"{f_i.name}: {int(library.composable[i].sum())} successors, worst sampled "
              f"V/rho {worst_allowed:.4f}; refused (worst sampled V/rho): "
              f"{', '.join(witnesses) or 'none'}")
    print("OK" if not bad else f"{bad} disagreements")
    return 1 if bad else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("library")
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    sys.exit(check(args.library, args.samples, args.seed))
