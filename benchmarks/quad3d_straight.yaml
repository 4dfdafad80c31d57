# A first certified funnel for Drake's 12-state quadrotor (funnelkit/models/quad3d.py):
# a straight, level flight at 2 m/s along +x, hover-trimmed, certified on every
# interval by the quadratic route (funnel.certificate: quadratic).
# `python benchmarks/bench_certificate_routes.py --quad3d` builds it (this file
# is not in configs/, which ships: `funnelkit build` cannot make it yet): the
# trajectory optimiser does not take 3-D positions yet, so the benchmark writes the
# trim itself, and the inlet is the trim's robust invariant ellipsoid (with a small
# floor in every direction, as the yaw is not reached by d) times 1.5.
#
# Units: metres, seconds, radians.  State [x, y, z, roll, pitch, yaw, xdot, ydot,
# zdot, rolldot, pitchdot, yawdot]; inputs the four rotor commands in [0, 3.8]
# (hover 1.90 each).
model: quad3d

uncertainty:
  # m/s^2, a world-frame ball.  0.1 is certified.  At 0.2 the sweep certifies the
  # first 0.15 s, then the remainder bound runs away as the funnel grows; at the
  # model's default 0.4 the first interval is infeasible: the remainder of the
  # attitude kinematics (roll x pitch torque) reaches about 2 rad/s^2 on the yaw
  # acceleration over the invariant ellipsoid.
  disturbance_radius: 0.1

trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  samples: 21
  R: 1.0
  input_min: [0.0, 0.0, 0.0, 0.0]
  input_max: [3.8, 3.8, 3.8, 3.8]
  input_margin: 0.2
  duration_bounds: [2.0, 3.0]   # 4 m at 2 m/s: the trim itself
  defect_tol: 1.0e-6
  library:
    - {name: straight, end: [4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]}

controller:
  Q: [10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
  R: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
  gamma: 5.0
  S_T: steady

funnel:
  inlet: box              # X0_des: half-widths of the inlet
  x0_des: [0.1, 0.1, 0.1, 0.05, 0.05, 0.05, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
  certificate: quadratic  # one small LMI per Bernstein coefficient, every interval
  shape: free
  shape_weights: [10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
  max_step_change: 0.15
  input_limits: true
  mirror: false
  tail_samples: 0

composability:
  placement: shift-xy
  inlet_set: projection
