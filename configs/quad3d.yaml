# A library for Drake's 12-state quadrotor (funnelkit/models/quad3d.py) in
# forward flight at 2 m/s along +x.
#
# Units: metres, seconds, radians.  State [x, y, z, roll, pitch, yaw, xdot, ydot,
# zdot, rolldot, pitchdot, yawdot]; inputs the four rotor commands in [0, 3.8]
# (hover 1.90 each).  Every manoeuvre starts and ends in steady flight at
# 2 m/s along +x (yaw 0), 4 m further on, so any manoeuvre may follow any other
# under translation in x, y, z (the only placement the model declares: a turn
# that ends at another heading needs a placement that turns the funnel and its
# velocity about z, which does not exist yet).  The sideways manoeuvres are
# therefore lane changes: the heading swings out and back.
model: quad3d

uncertainty:
  # m/s^2, a world-frame ball (README, "The 12-state quadrotor's library": the
  # lane changes are refused at 0.1 with 21 knots, certified at 0.05).
  disturbance_radius: 0.05

trajectories:
  start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  samples: 21
  R: 1.0
  input_min: [0.0, 0.0, 0.0, 0.0]
  input_max: [3.8, 3.8, 3.8, 3.8]
  input_margin: 0.2
  state_bounds: {roll: 0.25, pitch: 0.25, rolldot: 1.0, pitchdot: 1.0}
  duration_bounds: [2.0, 3.0]   # at least 4 m at 2 m/s: straight flight is the trim
  defect_tol: 1.0e-6
  library:
    - {name: straight,   end: [4.0,  0.0,  0.0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
    - {name: left05,     end: [4.0,  0.5,  0.0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
    - {name: right05,    end: [4.0, -0.5,  0.0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
    - {name: left10,     end: [4.0,  1.0,  0.0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}
    - {name: right10,    end: [4.0, -1.0,  0.0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0]}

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
  inlet_scale: 1.5
  inlet_floor: [0.003, 0.003, 0.003, 0.003, 0.003, 0.04, 0.003, 0.003, 0.003, 0.003, 0.003, 0.06]
  certificate: quadratic  # one small LMI per Bernstein coefficient, every interval
  shape: free
  shape_weights: [10.0, 10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
  max_step_change: 0.15
  input_limits: true      # u0 - K xbar within [0, 3.8] on the whole funnel
  mirror: false           # the y -> -y mirror maps the inputs by a matrix: solved instead
  tail_samples: 0

composability:
  placement: shift-xy     # translation in x, y and z
  inlet_set: projection
