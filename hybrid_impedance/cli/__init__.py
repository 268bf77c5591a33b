"""Every command line of the package: four installed commands and three ``python -m``.

``hic-run`` is :mod:`.run` (and ``python -m hybrid_impedance.cli``), ``hic-sweep``
:mod:`.sweep`, ``hic-init`` :mod:`.init`, ``hic-bench`` :mod:`.bench`;
``python -m hybrid_impedance.cli.franka`` runs a config's case on an FR3
(:mod:`.franka`), ``python -m hybrid_impedance.cli.franka_sim`` starts franky-sim
with a surface (:mod:`.franka_sim`) and ``python -m hybrid_impedance.cli.stability_map``
draws a stability sweep's map (:mod:`.stability_map`). The one ``python -m`` outside
this room is the viz layer's own child process (``hybrid_impedance.viz._server``, the
meshcat server :mod:`hybrid_impedance.viz.live` starts): a command here would put the
viz layer's import of it above its layer.

They parse flags and call the library; :mod:`.guard` turns what they raise
into one stderr line and an exit code.
"""

from .run import main

__all__ = ["main"]
