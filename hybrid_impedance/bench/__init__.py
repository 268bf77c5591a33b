"""The compensator benchmark: scenarios for any arm, the grid, its leaderboard (issue 19).

* :mod:`.scenarios` — the force-control tests of the literature as named
  transformations of an arm config's case (:data:`~hybrid_impedance.registry.SCENARIOS`).
"""
