# An experiment, not a shipped library: two yaw turns of Drake's 12-state
# quadrotor with the settings of configs/quad3d.yaml, as a check that they carry
# over to manoeuvres that end at another heading.  Each starts in trim at yaw 0
# (2 m/s along +x) and ends in trim flight at 2 m/s along the turned heading
# (yaw +-0.3 rad, the velocity rotated), at the end of a 4 m arc of radius
# 4/0.3 m, followed by the same 1 s trim tail.  Their composability needs a
# placement that turns the funnel about z, which is written on another branch,
# so they are not in the shipped config; `python benchmarks/quad3d_compose_probe.py
# benchmarks/quad3d_turns.yaml` certifies them and prints how far their outlets
# are from the common inlet.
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
    - {name: turn_left03,  end: [3.9403,  0.5955, 0.0, 0, 0,  0.3, 1.9107,  0.5910, 0, 0, 0, 0]}
    - {name: turn_right03, end: [3.9403, -0.5955, 0.0, 0, 0, -0.3, 1.9107, -0.5910, 0, 0, 0, 0]}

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
  outlet_target: 0.01
  max_step: 0.02
  trim_tail: 1.0

composability:
  placement: shift-xy     # translation in x, y and z
  inlet_set: projection
