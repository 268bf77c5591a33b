"""The arm's joints as the compiled recursive Newton–Euler kernel takes them.

:class:`Chain` is read once from a Pinocchio model (placements at q = 0, constant
motion subspaces, parents, gravity) for :mod:`hybrid_impedance.kernels.rnea`, whose
regressor the adaptive compensator's compiled form evaluates every sample. It is the
arm's description, not a compensator's, so it lives with the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["Chain"]


@dataclass(frozen=True)
class Chain:
    """The joints as :mod:`hybrid_impedance.kernels.rnea` takes them (N 1-DOF joints).

    Attributes:
        R0: (N, 3, 3), p0: (N, 3) each joint's placement in its parent's frame at q = 0.
        s_v, s_w: (N, 3) the motion subspaces (linear, angular), joint frame.
        parents: (N,) int64, the parent joint's index (−1: the base).
        gravity: (3,) the model's gravity, m/s², base frame.
    """

    R0: np.ndarray
    p0: np.ndarray
    s_v: np.ndarray
    s_w: np.ndarray
    parents: np.ndarray
    gravity: np.ndarray

    @classmethod
    def of(cls, model: pin.Model) -> Chain | None:
        """The model's chain, or None unless every joint is revolute or prismatic, 1-DOF.

        A joint qualifies when its motion subspace S = (s_v, s_ω) is constant and a pure
        rotation about an axis through its origin (s_v = 0, ‖s_ω‖ = 1) or a pure
        translation (s_ω = 0, ‖s_v‖ = 1): then its motion is exp(S q)
        (:func:`~hybrid_impedance.kernels.rnea.placements`). Joint i's velocity must be
        q̇_i (one each, in order).
        """
        N = model.njoints - 1
        if model.nq != N or model.nv != N:
            return None
        S = np.empty((N, 6))
        for i in range(1, N + 1):
            jm = model.joints[i]
            if jm.nq != 1 or jm.nv != 1 or jm.idx_v != i - 1 or jm.idx_q != i - 1:
                return None
            cols = []
            for angle in (0.0, 0.7):
                jd = jm.createData()
                jm.calc(jd, np.array([angle]))
                cols.append(np.array(jd.S).ravel())
            v, w = cols[0][:3], cols[0][3:]
            rotation = not v.any() and np.isclose(np.linalg.norm(w), 1.0, rtol=1e-14)
            translation = not w.any() and np.isclose(np.linalg.norm(v), 1.0, rtol=1e-14)
            if not np.array_equal(cols[0], cols[1]) or not (rotation or translation):
                return None
            S[i - 1] = cols[0]
        return cls(np.array([model.jointPlacements[i].rotation for i in range(1, N + 1)]),
                   np.array([model.jointPlacements[i].translation for i in range(1, N + 1)]),
                   S[:, :3].copy(), S[:, 3:].copy(),
                   np.array([model.parents[i] - 1 for i in range(1, N + 1)], dtype=np.int64),
                   np.array(model.gravity.linear, float))
