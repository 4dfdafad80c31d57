"""The documented limits on what one input may ask of funnelkit (README, "Hostile
inputs and limits").  Each is checked where the input is read, before the work
starts, and breaking one is a one-line error (exit 2) that names the option or
key and the limit.  They are far above what the shipped configs use; they
exist so that a typo (``--density 1e6``) or a hostile file cannot make a
command run for hours or take all the memory.
"""

from __future__ import annotations

#: A YAML config (a file, or the text stored in a library): characters read.
MAX_YAML_CHARS = 1_000_000
#: The same document with every alias (``*name``) replaced by what it names:
#: nodes, and characters of scalar text.  A "billion laughs" document is tiny
#: on disk and enormous expanded; it is refused before it is expanded.
MAX_YAML_NODES = 100_000
MAX_YAML_EXPANDED_CHARS = 2_000_000
#: A forest file (JSON): bytes read.
MAX_FOREST_BYTES = 64_000_000
#: Trees in one forest (a file, or the expected count ``density * area`` of a
#: generated one).
MAX_TREES = 200_000
#: Vertices of one tree, and of a whole forest counted as trees times the
#: largest vertex count (the size of the padded arrays the checks use).
MAX_VERTICES = 64
MAX_FOREST_VERTICES = 2_000_000
#: Largest absolute coordinate (m) of a tree vertex or forest bound.
MAX_COORDINATE_M = 1.0e6
#: Integration steps of one flight, ``flight.max_time_s / flight.sim_step_s``.
MAX_PLANT_STEPS = 1_000_000
#: Flights of one ``evaluate`` (libraries x densities x winds x planners x forests).
MAX_FLIGHTS = 100_000
#: ``verify --samples``: simulations per funnel.
MAX_VERIFY_SAMPLES = 100_000
#: Funnels in one library, and samples in one funnel (the datasets' length).
MAX_FUNNELS = 1_000
#: Vertices of the polygon that stands for a disturbance disc, at most.
MAX_DISC_VERTICES = 64
MAX_FUNNEL_SAMPLES = 100_000
#: ``--jobs``: worker processes of ``build`` and ``evaluate``.
MAX_JOBS = 64
#: Random seeds: 0 <= seed <= this (numpy takes any non-negative integer; the
#: bound keeps them exact in JSON and CSV).
MAX_SEED = 2**63 - 1
