"""The world: forests of convex trees (``forest``, ``geometry``), their JSON
(``forestio``), the walls (``walls``), the spatial grid (``spatial``) and the
sensor (``sensing``)."""
