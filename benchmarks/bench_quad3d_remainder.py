"""How tight the quadrotor's per-row Taylor error bound is.  Prints figures;
asserts nothing (the tests assert soundness).

    .venv/bin/python benchmarks/bench_quad3d_remainder.py [--trials 20] [--samples 6000] [--seed 0]

For random expansion points (pitch within +-0.8 rad), controllers ``(u0, K)``
about hover and boxes of deviation half-widths (0.2 m, 0.15 rad, 0.3 m/s,
0.5 rad/s, each scaled by a random factor in [0.5, 1]), the bound of
:meth:`Quad3D.taylor_error_bound` is compared with the largest sampled
``|true - (F_T + B_T (u0 - K xbar))|`` per row over box corners, faces and
interior points.  The ratio bound / sampled is >= 1 (the sampled maximum is
only a lower estimate of the true one, so the bound is at least this tight).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from funnelkit.models.quad3d import Quad3D

ROWS = ("xddot", "yddot", "zddot", "rollddot", "pitchddot", "yawddot")


def sampled(model, x0, u0, K, h, order, rng, count) -> np.ndarray:
    n = count // 3
    corners = rng.choice([-1.0, 1.0], size=(n, 12))
    faces = rng.uniform(-1.0, 1.0, (n, 12))
    faces[np.arange(n), rng.integers(12, size=n)] = rng.choice([-1.0, 1.0], n)
    xbar = np.concatenate([corners, faces, rng.uniform(-1.0, 1.0, (n, 12))]) * h
    taylor = np.stack([p(xbar) for p in model.closed_loop_taylor(x0, u0, K, order)], axis=1)
    true = model.dynamics_array(x0 + xbar, u0 - xbar @ K.T, np.zeros((len(xbar), 3)))
    return np.abs(true - taylor).max(axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--samples", type=int, default=6000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    model = Quad3D()
    print(f"{'order':>5} {'row':>10} {'bound median':>13} {'ratio min':>10} "
          f"{'median':>7} {'max':>7}  seconds/bound")
    for order in (1, 2, 3):
        rng = np.random.default_rng(args.seed)
        ratios, bounds, seconds = [], [], []
        for _ in range(args.trials):
            x0 = np.r_[rng.uniform(-5, 5, 3), rng.uniform(-0.8, 0.8, 2), rng.uniform(-3, 3),
                       rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3)]
            u0 = model.input_reference() + rng.normal(size=4) * 0.3
            K = rng.normal(size=(4, 12)) * 0.3
            h = np.r_[[0.2] * 3, [0.15] * 3, [0.3] * 3, [0.5] * 3] * rng.uniform(0.5, 1.0, 12)
            start = time.perf_counter()
            bound = model.taylor_error_bound(x0, u0, K, h, order)
            seconds.append(time.perf_counter() - start)
            error = sampled(model, x0, u0, K, h, order, rng, args.samples)
            assert np.all(error <= bound)
            ratios.append(bound[6:] / error[6:])
            bounds.append(bound[6:])
        ratios, bounds = np.array(ratios), np.array(bounds)
        for k, row in enumerate(ROWS):
            print(f"{order:>5} {row:>10} {np.median(bounds[:, k]):>13.3g} "
                  f"{ratios[:, k].min():>10.2f} {np.median(ratios[:, k]):>7.2f} "
                  f"{ratios[:, k].max():>7.2f}  {np.median(seconds):.3f}")


if __name__ == "__main__":
    main()
