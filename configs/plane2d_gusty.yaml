# The same plane in a gustier world (issue 8, "a regime where the guarantee
# pays"): the wind disc has radius 1.0 m/s instead of the paper's 0.3 m/s.
# Everything else is configs/plane2d.yaml; the yaw-rate inlet is wider because
# the outlets' yaw rate is (0.44-0.51 rad/s at this wind).
# The default funnel library for the paper's plane (section 5).
#
# Units: metres, seconds, radians.  State [x, y, psi, psidot]; the plane starts
# at the origin heading +y (psi = pi/2); psi > pi/2 moves it towards +x (right).
model: plane2d

uncertainty:
  v_nominal: 10.0        # m/s
  v_min: 9.5
  v_max: 10.5
  wind_min: -1.0         # m/s
  wind_max: 1.0
  # Funnels are placed by translation and rotation (composability.placement),
  # so they are verified for every rotated wind: a wind vector in the disc of
  # radius max(|wind_min|, |wind_max|), covered by a regular polygon.
  wind_set: disc
  disc_polygon_vertices: 8

trajectories:
  start: [0.0, 0.0, 1.5707963267948966, 0.0]
  samples: 41            # collocation knots = funnel time samples
  R: 0.1                 # J = integral of (1 + R u^2) dt, free final time
  input_bound: 20.0      # |u| <= 20 rad/s^2
  psidot_bound: 3.0      # |psidot| <= 3 rad/s
  duration_bounds: [0.2, 5.0]
  defect_tol: 1.0e-6     # largest collocation defect accepted
  # End conditions: a 10 m chord whose direction is the mean heading
  # pi/2 + turn/2, ending at heading pi/2 + turn with zero yaw rate, for turns
  # of 0, +-10, +-20, +-30, +-45 and +-60 degrees (a fan like Fig. 3(a)).
  library:
    - {name: straight, end: [0.0,      10.0000, 1.570796, 0.0]}   # turn   0 deg
    - {name: left10,   end: [-0.8716,   9.9619, 1.396263, 0.0]}   # turn -10 deg
    - {name: right10,  end: [0.8716,    9.9619, 1.745329, 0.0]}   # turn +10 deg
    - {name: left20,   end: [-1.7365,   9.8481, 1.221730, 0.0]}   # turn -20 deg
    - {name: right20,  end: [1.7365,    9.8481, 1.919862, 0.0]}   # turn +20 deg
    - {name: left30,   end: [-2.5882,   9.6593, 1.047198, 0.0]}   # turn -30 deg
    - {name: right30,  end: [2.5882,    9.6593, 2.094395, 0.0]}   # turn +30 deg
    - {name: left45,   end: [-3.8268,   9.2388, 0.785398, 0.0]}   # turn -45 deg
    - {name: right45,  end: [3.8268,    9.2388, 2.356194, 0.0]}   # turn +45 deg
    - {name: left60,   end: [-5.0000,   8.6603, 0.523599, 0.0]}   # turn -60 deg
    - {name: right60,  end: [5.0000,    8.6603, 2.617994, 0.0]}   # turn +60 deg

controller:              # H-infinity: generalized Riccati equation of section 5
  Q: [10.0, 0.1, 10.0, 10.0]     # diagonal, path frame (cross, along, heading, yaw rate)
  R: [0.1]
  gamma: 5.0
  # A gentle controller.  The funnel's shape is decided by the SOS program
  # (funnel.shape: free), so no stiff terminal weight is needed to make funnels
  # compose.  S_T is the steady state of the Riccati equation at the end, so
  # the gains keep their character up to T (S_T = Q would leave only yaw-rate
  # feedback there).  The input demanded inside every funnel stays within
  # trajectories.input_bound (funnel.input_limits, checked).
  S_T: steady

funnel:
  # The inlet X0_des = {sum (xbar_k / h_k)^2 <= 1}, half-widths h.  A funnel is
  # placed at the plane's actual pose, so the start's x, y, psi errors are
  # zero; the yaw-rate half-width is what the next funnel's inlet accepts, so
  # it must exceed every outlet's yaw-rate half-width.
  x0_des: [0.02, 0.02, 0.02, 0.6]
  # Certified on every whole interval between samples (not only at samples),
  # with the shape of every sample a decision of the SOS program.
  certificate: interval
  shape: free
  # Minimise tr(W M^-1) per step: W weighs squared half-widths in the path
  # frame (cross-track m^2, along-track m^2, heading rad^2 x (10 m)^2, yaw rate).
  shape_weights: [20.0, 8.0, 100.0, 100.0]
  max_step_change: 0.1   # shape change per step; the interval certificate's shell
  input_limits: true     # |u0 - K xbar| <= input_bound on the whole funnel
  mirror: true           # left turns are the mirror images of right turns
  taylor_order: 3
  remainder: true        # bound the Taylor remainder (certificate for the true dynamics)
  multiplier_degree: 2
  uncertainty_method: vertices
  gram_margin: 1.0e-6    # every Gram matrix >= this (scaled problem); certificates re-checked
  tail_samples: 0        # steps adapt instead (see README)

composability:
  placement: shift-xy-heading
