"""The compiled implementation of a control period, for the loop of :mod:`.loop`.

:func:`~hybrid_impedance.simulation.loop.simulate` has one loop; per control
sample it asks a *period* to sense (the state into the run's record, and
whether it is within its bounds) and to act (the control step, the torque
check, the plant's step). This module's period is the fast one, used when the
plant and the controller both offer compiled pieces
(:meth:`~hybrid_impedance.plants.base.Plant.compiled`,
:meth:`~hybrid_impedance.control.controller.HybridImpedanceController.compiled`)
and the sensors are ideal. Per period it calls Pinocchio for what only
Pinocchio computes (the floor's calls) and the fused kernels of
:mod:`hybrid_impedance.kernels.loop`: ``run_sense``, ``run_control``, and
``run_stage`` per later integrator stage. Every array that stays the same over
the run reaches those kernels through one table of addresses, so a kernel call
passes the table, the fresh Jacobians and integers.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..control.controller import CompiledController, singular_jacobian_error
from ..errors import CompensatorError, SimulationFault
from ..kernels import loop as _kloop
from ..kernels.control import COUNTS_F
from ..kernels.memory import address
from ..kernels.plant import P_N, P_NS
from ..kernels.records import STEP
from ..plants.base import CompiledPlant
from ..robot.model import KinematicState

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class CompiledPeriod:
    """A control period of compiled pieces, on the run's record (:data:`kernels.loop.RECORD`).

    Args:
        plant, controller: the pieces' compiled parts (their own storage).
        bounds: the packed bounds (``JointLimits.kernel_bounds``).
        record: (N + 1, width) the run's record (reference columns filled).
        R_ref: (N, 3, 3) the reference orientations (for ``controller.prepare``).

    Attributes:
        plant_fault: always None (the built-in plant raises no fault of its own; the
            protocol period keeps a robot's).
    """

    plant_fault: SimulationFault | None = None

    def __init__(self, plant: CompiledPlant, controller: CompiledController,
                 bounds: np.ndarray, record: np.ndarray, R_ref: np.ndarray):
        est = controller.model
        M, h, p_est, _ = est.live_views()
        # Every array of the table stays referenced here (and unmoved) for the run.
        arrays: list[np.ndarray] = [np.empty(0)] * _kloop.T_ARRAYS
        arrays[_kloop.T_PLANT] = plant.workspace
        form = controller.compensator
        arrays[_kloop.T_CONTROL] = controller.workspace
        arrays[_kloop.T_COUNTS] = controller.counts
        arrays[_kloop.T_COMP_STATE] = form.state
        arrays[_kloop.T_COMP_PARAMS] = form.params
        arrays[_kloop.T_COMP_AUX] = form.aux
        arrays[_kloop.T_BOUNDS] = bounds
        arrays[_kloop.T_RECORD] = record
        arrays[_kloop.T_TOOL] = plant.tool_position
        arrays[_kloop.T_DDQ] = plant.ddq
        arrays[_kloop.T_MASS] = M
        arrays[_kloop.T_BIAS] = h
        arrays[_kloop.T_EST_TOOL] = p_est
        # the passivity layers' workspace, and the log of their samples (events after the run)
        arrays[_kloop.T_LAYERS] = controller.layers
        arrays[_kloop.T_LAYER_LOG] = np.zeros(1) if controller.layer_log is None else \
            controller.layer_log(len(record))
        self._keep = arrays
        T = self.table = np.zeros(_kloop.T_SIZE, dtype=np.int64)
        for i, a in enumerate(arrays):
            T[i], T[_kloop.T_SIZES + i] = address(a), a.size
        T[_kloop.T_ROWS], T[_kloop.T_WIDTH] = record.shape
        T[_kloop.T_STAGES], T[_kloop.T_PERIOD_STAGES] = plant.stages, plant.period_stages
        T[_kloop.T_ROW_AT:_kloop.T_ROW_TO] = _kloop.RECORD.offsets(
            int(plant.workspace[P_N]), int(controller.counts[COUNTS_F.m]),
            int(plant.workspace[P_NS]))
        self.plant, self.controller, self.record, self.R_ref = plant, controller, record, R_ref
        n, m = len(plant.q), int(controller.counts[COUNTS_F.m])
        self.slots = _kloop.RECORD.starts(n, m, int(plant.workspace[P_NS]))
        self._sigma = self.slots.ctrl + STEP.starts(n, m).sigma_min  # σ_min in the record
        self._J_plant = np.zeros((6, len(plant.q)))
        # what a period calls, bound once (a period is ~25 µs: lookups count)
        self._state, self._prepare = est.state, controller.prepare
        self._terms, self._aux = form.terms, form.aux
        self._q = (plant.q, plant.dq)
        self._jacobian, self._aba = pin.computeFrameJacobian, pin.aba
        self._at_next = (plant.model, plant.data, plant.next_q, plant.tool_id, _LWA)
        self._at_stage = (plant.model, plant.data, plant.stage_q, plant.stage_v,
                          plant.stage_tau)
        self._later_stages = range(1, plant.period_stages)
        self._sense, self._control, self._stage = (_kloop.run_sense, _kloop.run_control,
                                                   _kloop.run_stage)
        #: the exception of a numerical failure (SINGULAR), for the fault's message
        self.error: Exception | None = None
        # plant.actuation: the period's noise before the control step, and the torque
        # the actuators applied over each period's first step (the loop's tau_applied)
        self._before = plant.before_period
        self._applied_now = plant.applied
        self.applied: np.ndarray | None = None if plant.applied is None else \
            np.full((len(record) - 1, len(plant.q)), np.nan)

    def sense(self, k: int) -> bool:
        """The state at sample k into row k (after closing the last step); True within bounds."""
        # the configuration is known before the step is closed (kernels.plant.step_configuration)
        J = self._J_plant = self._jacobian(*self._at_next)
        return bool(self._sense(self.table, J, k))

    def act(self, k: int) -> int:
        """The control step of sample k and the plant's step under its torque.

        Returns:
            A code of :mod:`hybrid_impedance.kernels.loop` (OK, SATURATED, or a fault's).
        """
        q, dq = self._q
        # the controller's model terms (eq 1–7) at the state the sensing just closed
        # (q, dq are its views); M̂, ĥ and the tool position are the table's live views
        st = self._state(q, dq, copy=False)
        if self._prepare is not None:
            self._prepare(q, st.R_world_tool, self.R_ref[k])
        T = self.table
        if self._before is not None:
            self._before()
        try:
            if self._terms is not None:  # the compensator's Pinocchio terms
                self._terms(q, dq, self._aux)
            code = int(self._control(T, st.J, st.Jdot_dq, self._J_plant, k))
        except Exception as exc:  # a compensator's terms or kernel raised: the run's fault
            self.error = CompensatorError(f"the compensator failed: {exc}")
            return _kloop.COMPENSATOR_FAULT
        if code < 0:
            if code == _kloop.SINGULAR:
                self.error = singular_jacobian_error(float(self.record[k, self._sigma]))
            elif code == _kloop.COMPENSATOR_FAULT:
                self.error = CompensatorError("the compensator returned a fault code or a "
                                              "non-finite output")
            return code
        if self.applied is not None:
            self.applied[k] = self._applied_now
        aba, jacobian, stage = self._aba, self._jacobian, self._stage
        stage_args, at_next = self._at_stage, self._at_next
        for j in self._later_stages:
            aba(*stage_args)
            stage(T, jacobian(*at_next), j, k)
        aba(*stage_args)  # the last stage's q̈ (live in pk.ddq): the next sensing closes it
        return code

    def view(self, k: int) -> tuple[KinematicState, np.ndarray, None]:
        """(the controller's state, the wrench (6,), no true velocity) at row k's sensing."""
        r = self.slots
        row = self.record[k]
        state = self.controller.model.state(row[r.q:r.dq].copy(), row[r.dq:r.s].copy())
        return state, row[r.wrench:r.tau_contact].copy(), None
