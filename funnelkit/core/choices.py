"""The choice lists of the settings, defined once.  Each is read by the config
or settings parser that validates it and by the module that acts on it."""

#: composability.placement: how a funnel is placed at a pose (online/placement.py).
#: ``shift-xyz-yaw``: translation in every position coordinate plus a turn about the
#: vertical axis that turns the model's ``position_vectors`` too (the 3-D quadrotor).
PLACEMENTS = ("shift-xy-heading", "shift-xy", "shift-xyz-yaw")
#: Placements that turn the model's position vectors with the yaw; their successors
#: are turned by the predecessor's nominal end yaw, and their inlet is the projection
#: over translations (library format_version 4).
YAW_PLACEMENTS = ("shift-xyz-yaw",)
#: composability.inlet_set: what of the next funnel's inlet an outlet must fit in,
#: condition (5) of the paper (the inlet's slice at zero shifted deviation: the
#: next funnel is placed at the state's own pose) or condition (4) (its
#: projection: the next funnel is placed at the pose that minimises V there).
INLET_SETS = ("slice", "projection")
#: flight.objective: the planner's preference after guarantee and depth.
OBJECTIVES = ("progress", "margin")
#: flight.look_ahead: what is asked of a plan's later funnels (online/planner.py).
LOOK_AHEAD = ("outlet", "prefer-outlet", "nominal")
#: flight.preview_chain: which funnel may follow which in the preview levels (they
#: only rank plans): the composability relation, or any funnel whose inlet holds the
#: previous funnel's nominal end (online/planner.py).
PREVIEW_CHAINS = ("composable", "nominal")
#: flight.collision_check: the exact prune then QP (7), or QP (7) for every pair.
CHECK_MODES = ("prune", "qp")
