"""The online stage (paper section 4.3): fly a funnel library through a forest.

Reads only the library file; never imports the offline stage, CasADi or cvxpy.

- ``settings``     the ``forest:`` / ``flight:`` config sections, validated
- ``world``        forests, their JSON, convex polygons, walls, the sensor
- ``planning``     placement, swept sections, QP (7) behind an exact prune, the
  planners (ReplanFunnels of Algorithm 1, and the baseline)
- ``simulation``   the true plant, disturbances, the flight, its outputs
- ``experiment``   batch evaluation, results, statistics, the paper's scenarios
"""
