"""Simulation: the true plant flying a plan (``simulate``), the disturbances
(``wind``) and a flight's outputs (``report``)."""
