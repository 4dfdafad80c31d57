"""Planning: funnels placed in the world (``placement``, ``tracking``), their swept
sections (``sections``), the collision check (``qp``, ``osqp_adapter``,
``collision``, ``clearance``) and the two planners (``planner``: ReplanFunnels of
Algorithm 1; ``nominal``: the baseline)."""
