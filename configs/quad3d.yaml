# The shipped library for Drake's 12-state quadrotor (funnelkit/models/quad3d.py):
# eleven manoeuvres at 2 m/s along +x (straight; lane changes of +-0.5 m; a climb
# and a descent of 0.5 m; a lane change with a climb or descent of 0.25 m; turns to
# a heading of +-0.3 and +-0.6 rad along 4 m arcs), each 2 s of manoeuvre that
# starts and ends in steady flight with hover inputs (trajectories.trim_end_inputs),
# smoothed by an input-rate cost (input_rate_weight), then 1 s of exact trim flight
# (funnel.trim_tail) in which the closed loop contracts the funnel back; the
# sweep's steps are capped at 0.02 s (funnel.max_step: the chord term), its
# objective measures the funnel against the inlet's projection over the placed
# coordinates (funnel.outlet_target), and the common inlet is 4 times the trim's
# robust invariant ellipsoid, so that every outlet fits in it (README, "The
# 12-state quadrotor's library").
#
# Units: metres, seconds, radians.  State [x, y, z, roll, pitch, yaw, xdot, ydot,
# zdot, rolldot, pitchdot, yawdot]; inputs the four rotor commands in [0, 3.8]
# (hover 1.90 each).  Placement: translation in x, y, z plus a turn about z
# (shift-xyz-yaw; condition (4) with the successor turned by the predecessor's
# nominal end yaw).
model: quad3d

uncertainty:
  # m/s^2, a world-frame ball.
  disturbance_radius: 0.05

trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  samples: 21
  R: 1.0
  input_min: [0.0, 0.0, 0.0, 0.0]
  input_max: [3.8, 3.8, 3.8, 3.8]
  input_margin: 0.2
  input_rate_weight: 0.3
  trim_end_inputs: true
  state_bounds: {roll: 0.25, pitch: 0.25, rolldot: 1.0, pitchdot: 1.0}
  duration_bounds: [2.0, 3.0]   # at least 4 m at 2 m/s: straight flight is the trim
  defect_tol: 1.0e-6
  library:
    - {name: straight,       end: [4.0,     0.0,    0.0,  0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: left05,         end: [4.0,     0.5,    0.0,  0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: right05,        end: [4.0,    -0.5,    0.0,  0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: up05,           end: [4.0,     0.0,    0.5,  0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: down05,         end: [4.0,     0.0,   -0.5,  0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: left05up025,    end: [4.0,     0.5,    0.25, 0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    - {name: right05down025, end: [4.0,    -0.5,   -0.25, 0, 0,  0.0, 2.0,     0.0,    0, 0, 0, 0]}
    # turns: 4 m arcs to a heading of +-0.3 and +-0.6 rad, velocity turned with it
    - {name: turn_left03,    end: [3.9403,  0.5955, 0.0,  0, 0,  0.3, 1.9107,  0.5910, 0, 0, 0, 0]}
    - {name: turn_right03,   end: [3.9403, -0.5955, 0.0,  0, 0, -0.3, 1.9107, -0.5910, 0, 0, 0, 0]}
    - {name: turn_left06,    end: [3.7643,  1.1644, 0.0,  0, 0,  0.6, 1.6507,  1.1293, 0, 0, 0, 0]}
    - {name: turn_right06,   end: [3.7643, -1.1644, 0.0,  0, 0, -0.6, 1.6507, -1.1293, 0, 0, 0, 0]}

controller:
  Q: [10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
  R: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
  gamma: 5.0
  S_T: steady

funnel:
  # The inlet is the trim's robust invariant ellipsoid (linearised, disturbance
  # ball) times inlet_scale, with a floor on the yaw and yaw rate, which the
  # disturbance does not reach; every funnel starts there.
  inlet: invariant
  inlet_scale: 4.0
  inlet_floor: [0.003, 0.003, 0.003, 0.003, 0.003, 0.04, 0.003, 0.003, 0.003, 0.003, 0.003, 0.06]
  certificate: quadratic  # one small LMI per Bernstein coefficient, every interval
  shape: free
  shape_weights: [10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
  max_step_change: 0.15
  input_limits: true      # u0 - K xbar within [0, 3.8] on the whole funnel
  mirror: false           # the y -> -y mirror maps the inputs by a matrix: solved instead
  tail_samples: 0
  outlet_target: 0.01
  max_step: 0.02
  trim_tail: 1.0

composability:
  placement: shift-xyz-yaw  # translation in x, y and z plus a turn about z (yaw)
  inlet_set: projection
