"""hybrid-impedance: hybrid impedance control of URDF arms with neural-network compensation.

Data flows one way: URDF → :mod:`model` → controller pieces (:mod:`task`,
:mod:`controller`, :mod:`compensators`) → :mod:`simulation` (which alone couples
the arm to an :mod:`environment`) → results (:mod:`metrics`, :mod:`results`) →
figures and visualization (opt-in, never imported by the simulation).
"""

__version__ = "0.1.0"
