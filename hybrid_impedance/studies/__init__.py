"""Studies: analyses of whole experiments, at the edge.

A study reads what the edges make (a :class:`~hybrid_impedance.schema.Case`
built by :func:`~hybrid_impedance.experiment.build.build_case`, a sweep's run
folder) and turns it into the plain arguments of a core analysis, or into a
report of one. The core analyses themselves (:mod:`hybrid_impedance.studies.margin`)
take plain numbers and know no config.

* :mod:`.stability` — a case → the linearised axes and the predicted margin
  (:func:`~.stability.case_axes`, :func:`~.stability.case_stability`).
* :mod:`.stability_map` — ``python -m hybrid_impedance.cli.stability_map
  RUN_DIR``: a stability sweep's measured points against the predicted boundary.
"""
