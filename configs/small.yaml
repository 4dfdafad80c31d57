# A small, fast library for the CLI tests: three trajectories, few samples.
# It uses the paper's sample-only sweep with the Riccati shape (fast); the
# default interval certificate with the free shape is tested on its own in
# tests/test_interval.py.
model: plane2d
uncertainty: {wind_set: disc, disc_polygon_vertices: 6}
trajectories:
  samples: 11
  library:
    - {name: straight, end: [0.0,     10.0000, 1.570796, 0.0]}
    - {name: left20,   end: [-1.7365,  9.8481, 1.221730, 0.0]}
    - {name: right20,  end: [1.7365,   9.8481, 1.919862, 0.0]}
funnel:
  certificate: samples
  shape: riccati
  tail_samples: 8
