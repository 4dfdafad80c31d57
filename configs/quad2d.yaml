# A library for the planar quadrotor (funnelkit/models/quad2d.py) in forward flight.
#
# Units: metres, seconds, radians, newtons.  State [x, z, theta, xdot, zdot,
# thetadot], x forward, z up; inputs the two rotor thrusts u1, u2 in [0, 4] N
# (hover takes m g / 2 = 2.38 N each).  Every manoeuvre starts and ends in
# level flight at 3 m/s (theta = 0), 4 m further on, so any manoeuvre may
# follow any other; funnels are placed by translation in x-z (gravity breaks
# rotation), and flights go +x between a floor and a ceiling.
model: quad2d

parameters:
  m: 0.486               # kg
  l: 0.25                # m, rotor arm
  J: 0.00383             # kg m^2
  g: 9.81                # m/s^2

uncertainty:
  # The disturbance acceleration (d_x, d_z) lies in a disc of this radius (m/s^2):
  # gusts and unmodelled drag.  The certificate covers the disc by a regular polygon.
  disturbance_radius: 0.3
  disc_polygon_vertices: 8

trajectories:
  start: [0.0, 0.0, 0.0, 3.0, 0.0, 0.0]
  samples: 21            # collocation knots = funnel time samples
  R: 1.0                 # J = integral of (1 + R |u - u_hover|^2) dt
  input_min: [0.0, 0.0]  # the rotors' limits, N
  input_max: [4.0, 4.0]
  input_margin: 0.2      # trajectories keep 20% of the range free for feedback
  state_bounds: {theta: 0.6, thetadot: 4.0}
  # At least the cruise time (4 m at 3 m/s): level flight is then exactly the trim.
  duration_bounds: [1.3333333333, 3.0]
  defect_tol: 1.0e-6
  # Level flight, climbs of 0.5 and 0.8 m and descents of 0.5 and 0.65 m over
  # 4 m (7 to 11 deg).  A descent of 0.8 m was certified too, but its outlet
  # fits only the level funnel's inlet (21 of 25 pairs composed with it).
  library:
    - {name: level,   end: [4.0,  0.0,  0.0, 3.0, 0.0, 0.0]}
    - {name: up05,    end: [4.0,  0.5,  0.0, 3.0, 0.0, 0.0]}
    - {name: down05,  end: [4.0, -0.5,  0.0, 3.0, 0.0, 0.0]}
    - {name: up08,    end: [4.0,  0.8,  0.0, 3.0, 0.0, 0.0]}
    - {name: down065, end: [4.0, -0.65, 0.0, 3.0, 0.0, 0.0]}

controller:              # H-infinity (generalized Riccati equation)
  Q: [10.0, 10.0, 3.0, 3.0, 3.0, 0.3]
  # On the rotor thrusts: collective thrust (1, 1)/sqrt 2 costs 2, differential
  # thrust (1, -1)/sqrt 2 costs 10.  A gentler pitch loop keeps the outlets'
  # velocity and pitch-rate errors inside the next inlet (condition (4)).
  R: [[6.0, -4.0], [-4.0, 6.0]]
  gamma: 5.0
  S_T: steady

funnel:
  # The inlet is the robust invariant ellipsoid of the trim's closed loop
  # (linearised, disturbance disc), scaled by inlet_scale: every funnel starts
  # there and contracts towards the invariant set, so manoeuvres compose.
  inlet: invariant
  inlet_scale: 4.0
  certificate: interval  # certified on every whole interval between samples
  shape: free
  # Half-widths weighed in the sweep's objective; the heavy pitch-rate weight
  # keeps that coordinate, which the next inlet constrains most, small.
  shape_weights: [10.0, 10.0, 1.0, 1.0, 1.0, 50.0]
  max_step_change: 0.15
  input_limits: true     # u0 - K xbar within [0, 4] N on the whole funnel
  mirror: false          # gravity: a climb is not the mirror image of a descent
  taylor_order: 2        # sin/cos of the pitch to order 2: the deviation is cubic
  remainder: true
  multiplier_degree: 2
  gram_margin: 1.0e-6
  tail_samples: 0

composability:
  placement: shift-xy    # translation in x-z only
  # Condition (4): an outlet must fit the next inlet's projection, and a first
  # funnel is placed at the translation that minimises V there.  All 25
  # ordered pairs compose (condition (5), the slice, composes none).
  inlet_set: projection

# The field flights go through: obstacles between a floor (z = -4) and a
# ceiling (z = 4), over 40 m of forward flight.
forest:
  corridor_width_m: 8.0
  length_m: 40.0
  clear_zone_m: 4.0
  density_per_m2: 0.03
  tree_radius_m: [0.3, 0.8]
  vertices: [4, 8]

# Plans of two composable funnels: the first checked exactly where it is
# flown, the second for every start the first one's outlet allows (guaranteed
# plans are preferred), and one preview level that only ranks plans.
flight:
  horizon: 2
  preview: 1
  sensor_range_m: 16.0   # sees as far as the plan and its preview reach (3 x 4 m, and the widths)
  max_time_s: 25.0
