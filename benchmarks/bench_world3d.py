"""Timings of the 3-D world: forest generation, sensing, and the swept-shadow
collision check with its QPs, on a synthetic funnel flown at 2 m/s (until the
quad3d library exists).  Prints figures; asserts nothing (STYLE 12)."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np

from funnelkit.core import Ellipsoid, HPolytope, RigidMotion
from funnelkit.core.osqp_adapter import OsqpSweptSolver
from funnelkit.online.planning.swept_shadow import SweptShadowChecker, SweptShadows
from funnelkit.online.world.forest3d import Forest3DSettings, generate_forest3d
from funnelkit.online.world.sensing3d import Sensor3D

SPEED = 2.0  # m/s along +x
BODY_RADIUS = 0.25  # m, the quad3d body


def synthetic_funnel(rng, samples=21, duration=1.0, climb=0.0, n=12):
    t = np.linspace(0.0, duration, samples)
    x0 = np.zeros((samples, n))
    x0[:, 0] = SPEED * t
    x0[:, 2] = climb * t
    S, rho = [], 0.05 * 4.0 ** (t / duration)
    for _ in t:
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        S.append(Q @ np.diag(rng.uniform(2.0, 6.0, n)) @ Q.T)
    return x0, np.array(S), rho


def main():
    rng = np.random.default_rng(0)
    settings = Forest3DSettings(density_per_m2=0.15, length_m=60.0)
    generate_forest3d(settings, 0)  # imports and first calls out of the figure
    start = time.perf_counter()
    forest = generate_forest3d(settings, 1)
    print(f"forest3d: {len(forest)} obstacles on {settings.length_m:g} x {settings.width_m:g} m, "
          f"generated in {time.perf_counter() - start:.2f} s")

    model = SimpleNamespace(position=(0, 1, 2), sensor_direction=lambda x: np.array([1.0, 0, 0]))
    sensor = Sensor3D(forest, 10.0, math.radians(45), model)
    start = time.perf_counter()
    steps = 0
    for x in np.arange(0.0, settings.length_m, 0.2):
        sensor.update(np.array([x, 0, 0, 0, 0, 0]))
        steps += 1
    print(f"sensor (10 m, 45 deg): {1e3 * (time.perf_counter() - start) / steps:.2f} ms per update "
          f"over {steps} updates, {len(sensor.indices)} obstacles seen")

    funnels = [SweptShadows.from_arrays(*synthetic_funnel(rng, climb=c), (0, 1, 2), BODY_RADIUS)
               for c in (-1.0, 0.0, 1.0)]
    checker = SweptShadowChecker()
    placements = 300
    start = time.perf_counter()
    clear = 0
    for _ in range(placements):
        f = funnels[rng.integers(len(funnels))]
        motion = RigidMotion(rng.uniform([5, -5, -1.5], [55, 5, 1.5]), rng.uniform(-0.5, 0.5), 2)
        near = forest.within(motion.translation, 4.0)
        verdict = checker.check(f, motion, [forest.obstacles[i] for i in near], forest.walls)
        clear += verdict.clear
    elapsed = time.perf_counter() - start
    s = checker.stats
    print(f"swept-shadow check ({len(funnels[0])} sections, body {BODY_RADIUS} m): "
          f"{1e3 * elapsed / placements:.2f} ms per placement; {s.pairs / placements:.1f} "
          f"obstacles, {s.candidates / placements:.1f} candidate sections and "
          f"{s.qps / placements:.2f} QPs per placement; {clear}/{placements} clear")

    solver = OsqpSweptSolver()
    cases = []
    for _ in range(500):
        poly = HPolytope.from_vertices(rng.uniform(-1, 1, 3) + rng.normal(size=(10, 3)) * 0.5)
        W = np.diag(rng.uniform(0.1, 1.0, 3))
        cases.append((W, rng.uniform(-3, 3, 3), rng.normal(size=3), poly))
    from funnelkit.core.ellipsoid import touch_value
    from funnelkit.core.swept_qp import build_swept_qp, certified_value, whitening

    for W, c, delta, poly in cases:  # one OSQP set-up per face count, out of the figure
        solver._solver(len(poly.A), 3)
    start = time.perf_counter()
    for W, c, delta, poly in cases:
        G, dw = whitening(W, delta)
        beta = poly.b - poly.A @ c
        qp = build_swept_qp(G, dw, poly.A, beta)
        y, _, _ = solver.solve(qp)
        certified_value(qp, y, poly.A, beta, W, delta)
    per = (time.perf_counter() - start) / len(cases)
    faces = np.mean([len(p.A) for *_, p in cases])
    print(f"swept QP (d = 3, {faces:.1f} faces, OSQP + certificate): {1e6 * per:.0f} us each")
    start = time.perf_counter()
    for W, c, _, poly in cases:
        Ellipsoid.from_shape_inverse(c, W).minimum_uniform_scaling_to_touch(poly, solver)
    per = (time.perf_counter() - start) / len(cases)
    print(f"minimum_uniform_scaling_to_touch (prunes, then QP when needed): {1e6 * per:.0f} us")
    start = time.perf_counter()
    for W, c, delta, poly in cases:
        touch_value(W, c, delta, poly, solver)
    per = (time.perf_counter() - start) / len(cases)
    print(f"touch_value swept to the exact value: {1e6 * per:.0f} us")


if __name__ == "__main__":
    main()
