"""The compensator benchmark: scenarios for any arm, the grid, its leaderboard (issue 19).

* :mod:`.scenarios` — the force-control tests of the literature as named
  transformations of an arm config's case (:data:`~hybrid_impedance.registry.SCENARIOS`).
* :mod:`.grid` — the points (arm, scenario, variant, seed), their configs and the
  seeds' model errors, validated before anything runs.
* :mod:`.runner` — the worker, the resumable journal, the result tables.
* :mod:`.leaderboard`, :mod:`.figures` — medians over seeds, ranked; the heat maps and
  force traces (matplotlib imported only there). :mod:`.expected` — the known faults.
"""
