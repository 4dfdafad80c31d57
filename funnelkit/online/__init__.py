"""The online stage (paper section 4.3): fly a funnel library through a forest.

Reads only the library file; never imports the offline stage, CasADi or cvxpy.

- ``settings``   the ``forest:`` / ``flight:`` config sections, validated
- ``forest``, ``forestio``, ``geometry``   forests, their JSON, convex polygons
- ``walls``      the forest's side bounds as half-plane obstacles
- ``sensing``    which trees the planner knows
- ``placement``  funnels placed by rigid motions of the cyclic coordinates
- ``sections``   swept sections: what a funnel is checked in (sound between samples)
- ``qp``, ``osqp_adapter``, ``collision``   QP (7) behind an exact prune
- ``planner``    ReplanFunnels of Algorithm 1; ``nominal``: the baseline
- ``wind``, ``tracking``, ``simulate``   the true plant, disturbances, the flight
- ``report``     metrics.json and flight.csv
"""
