"""The fused kernels of one compiled control period (:mod:`..simulation.compiled`).

Each is a composition of the plant's, the controller's and the limits' own
kernels (no equation is written here), fused so that a period costs two kernel
calls besides the integrator's later stages: :func:`run_sense` (close the last
step, the sensors, the state check), :func:`run_control` (the control step, the
torque check, the integrator's first stage) and :func:`run_stage` for every
later stage.

Every array that stays the same over a run reaches them through one ``int64``
table (its ``T_*`` slots: addresses, sizes, a few counts; the arrays viewed with
:func:`.memory.array_at`), so a call passes the table, the Jacobians Pinocchio
just made, and integers: 5 calls and 12 array arguments per RK4 period. The
run's record has one row per control sample (:data:`RECORD`): the
reference (input) and everything the period logs.
"""

from __future__ import annotations

from . import kernel
from .codes import COMPENSATOR_FAULT, OK, SATURATED, SINGULAR, STATE_FAULT, TORQUE_FAULT
from .control import control_step
from .layout import Layout, part
from .limits import state_within, torque_within
from .memory import array_at, int_array_at
from .plant import (
    P_N,
    P_NS,
    P_PENDING,
    actuate_command,
    actuate_step,
    plant_close,
    plant_sense,
    plant_stage,
    slots,
)
from .plant import step_configuration as _step_configuration
from .records import REFERENCE, STEP

__all__ = ["COMPENSATOR_FAULT", "OK", "RECORD", "SATURATED", "SINGULAR", "STATE_FAULT",
           "TORQUE_FAULT", "run_control", "run_sense", "run_stage"]

#: Slots of the table's arrays: the plant's workspace (:mod:`.plant`), the controller's
#: (:mod:`.control`: its float64 workspace and its int64 header), the compensator's
#: compiled state, parameters and per-sample terms (:mod:`.compensators`), the packed
#: bounds (:mod:`.limits`), the run's record, and live views of Pinocchio's data: the
#: plant's tool position and q̈ (``aba``'s result), the controller's M̂ (its column-major
#: storage), ĥ and tool position, the passivity layers' workspace and log (:mod:`.passivity`).
#: Each address is at its slot, its size at ``T_SIZES`` + slot.
(T_PLANT, T_CONTROL, T_COUNTS, T_COMP_STATE, T_COMP_PARAMS, T_COMP_AUX, T_BOUNDS, T_RECORD,
 T_TOOL, T_DDQ, T_MASS, T_BIAS, T_EST_TOOL, T_LAYERS, T_LAYER_LOG) = range(15)
T_ARRAYS = 15
T_SIZES = T_ARRAYS
#: Scalar slots after the sizes: the record's rows and row width, the integrator's stages
#: per step (4 RK4, 1 Euler) and per control period (times the substeps).
T_ROWS, T_WIDTH, T_STAGES, T_PERIOD_STAGES = range(2 * T_ARRAYS, 2 * T_ARRAYS + 4)

#: A record row for n joints, s environment states, m task axes: the reference
#: (:data:`.records.REFERENCE`), the plant's reading (q, q̇, s, the wrench (6), Jᵀ F (n),
#: |F|, the depth: the layout of :func:`.plant.plant_sense`), the controller's record
#: (:data:`.records.STEP`), the torque applied (n), q̈ and the friction torque at the
#: period's start (n each), the controller's tool position (3).
RECORD = Layout("record", ("ref", REFERENCE), ("q", "n"), ("dq", "n"), ("s", "s"),
                ("wrench", 6), ("tau_contact", "n"), ("f_contact", 1), ("penetration", 1),
                ("ctrl", STEP), ("tau", "n"), ("ddq", "n"), ("friction", "n"), ("p_tool", 3))
RECORD_SPEC, RECORD_F = RECORD.spec, RECORD.fields

#: Then the run's record row offsets (:data:`RECORD`'s, for its n, m, s: written once by
#: Python, so that no period's kernel builds them), and the table's end.
T_ROW_AT = 2 * T_ARRAYS + 4
T_ROW_TO = T_ROW_AT + len(RECORD.names) + 1
T_SIZE = T_ROW_TO


@kernel
def _arrays(T):  # pragma: no cover - compiled
    """The table's arrays, viewed again at their addresses."""
    Wp = array_at(T[T_PLANT], T[T_SIZES + T_PLANT])
    n = int(Wp[P_N])
    return (Wp, array_at(T[T_CONTROL], T[T_SIZES + T_CONTROL]),
            int_array_at(T[T_COUNTS], T[T_SIZES + T_COUNTS]),
            array_at(T[T_COMP_STATE], T[T_SIZES + T_COMP_STATE]),
            array_at(T[T_COMP_PARAMS], T[T_SIZES + T_COMP_PARAMS]),
            array_at(T[T_COMP_AUX], T[T_SIZES + T_COMP_AUX]),
            array_at(T[T_BOUNDS], T[T_SIZES + T_BOUNDS]),
            array_at(T[T_RECORD], (T[T_ROWS], T[T_WIDTH])),
            array_at(T[T_TOOL], 3), array_at(T[T_DDQ], n),
            array_at(T[T_MASS], (n, n)).T,  # Pinocchio's M is column-major
            array_at(T[T_BIAS], n), array_at(T[T_EST_TOOL], 3),
            array_at(T[T_LAYERS], T[T_SIZES + T_LAYERS]),
            array_at(T[T_LAYER_LOG], T[T_SIZES + T_LAYER_LOG]))


@kernel
def _first_stage(Wp, ddq, row, r):  # pragma: no cover - compiled
    """The truth at the period's start into its row: stage 0's q̈ and friction d(q̇).

    r: the row's offsets (:data:`RECORD`).
    """
    n = ddq.size
    o = slots(n, n, int(Wp[P_NS]))
    dd, fr = part(row, r, RECORD_F.ddq), part(row, r, RECORD_F.friction)
    for j in range(n):
        dd[j] = ddq[j]
        fr[j] = Wp[o.out + n + j]


@kernel
def _after_stage(Wp, i, stages):  # pragma: no cover - compiled
    """After stage i's forces: the configuration of the step's end, once it is known."""
    if i == stages - 1:
        _step_configuration(Wp)


@kernel
def _row_offsets(T):  # pragma: no cover - compiled
    """A record row's offsets (:data:`RECORD`) for this run's plant and controller (T's)."""
    return T[T_ROW_AT:T_ROW_TO]


@kernel
def run_sense(T, J, k):  # pragma: no cover - compiled
    """Close the step of the period before (if any), then the sensors and the state check.

    Args:
        T: the run's table.
        J: (6, n) the plant's tool Jacobian at the state (after the close: the
            configuration was known before it, :func:`.plant.step_configuration`).
        k: the record row of this sample.

    Returns:
        True when the state is finite and within its bounds.
    """
    Wp, Wc, Ic, S, hp, aux, bounds, rec, p, ddq, M, h, pe, Wl, Llog = _arrays(T)
    r = _row_offsets(T)
    if Wp[P_PENDING] != 0.0:
        if T[T_PERIOD_STAGES] == 1:
            _first_stage(Wp, ddq, rec[k - 1], r)
        plant_close(Wp, ddq, T[T_STAGES] - 1)
        Wp[P_PENDING] = 0.0
    row = rec[k]
    plant_sense(Wp, J, p, row[r[RECORD_F.q]:r[RECORD_F.ctrl]])
    return state_within(part(row, r, RECORD_F.q), part(row, r, RECORD_F.dq),
                        part(row, r, RECORD_F.s), bounds)


@kernel
def run_control(T, J, jdq, J_plant, k):  # pragma: no cover - compiled
    """The control step, the torque check, then the integrator's first stage.

    :func:`.control.control_step` on row k (eq 11–15, ε, the compensator), the
    torque to apply (:func:`.limits.torque_within`) into the row and the plant's
    held torque, and :func:`.plant.plant_stage` 0 at the sensed state.

    Args:
        T: the run's table.
        J, jdq: (6, n) the controller's tool Jacobian and (6,) J̇q̇ (its model).
        J_plant: (6, n) the plant's tool Jacobian at the state (the sensing's).
        k: the record row.

    Returns:
        A code of :mod:`.codes`: OK, SATURATED, SINGULAR, TORQUE_FAULT or COMPENSATOR_FAULT.
    """
    Wp, Wc, Ic, S, hp, aux, bounds, rec, p, ddq, M, h, pe, Wl, Llog = _arrays(T)
    n, ns = int(Wp[P_N]), int(Wp[P_NS])
    r = _row_offsets(T)
    row = rec[k]
    out = part(row, r, RECORD_F.ctrl)
    code = control_step(Wc, Ic, S, hp, aux, Wl, Llog, part(row, r, RECORD_F.q), J, jdq, M,
                        h, pe,
                        part(row, r, RECORD_F.dq), part(row, r, RECORD_F.ref),
                        part(row, r, RECORD_F.wrench), out)
    p_tool = part(row, r, RECORD_F.p_tool)
    for i in range(3):
        p_tool[i] = pe[i]
    if code != OK:
        return code
    tau = part(row, r, RECORD_F.tau)
    code = torque_within(out[:n], bounds, tau)
    if code < 0:
        return code
    o = slots(n, n, ns)
    for j in range(n):
        Wp[o.tau + j] = tau[j]
    actuate_command(Wp)  # plant.actuation (no-op without): the command into the actuators,
    actuate_step(Wp)     # and the torque they apply over the first integration step
    plant_stage(Wp, J_plant, p, ddq, 0)
    _after_stage(Wp, 0, int(T[T_STAGES]))
    Wp[P_PENDING] = 1.0
    return code


@kernel
def run_stage(T, J, j, k):  # pragma: no cover - compiled
    """Stage j (1 …) of the period's integration: close the one before, then its forces.

    The stage before is closed with its q̈ (``aba``'s result, a live view); at the
    first stage of a later substep that closes the substep into the state. Stage
    1 first logs stage 0's q̈ and friction into row k.

    Args:
        T: the run's table.
        J: (6, n) the plant's tool Jacobian at the stage's configuration.
        j: the stage within the period; k: the record row.
    """
    Wp, Wc, Ic, S, hp, aux, bounds, rec, p, ddq, M, h, pe, Wl, Llog = _arrays(T)
    stages = int(T[T_STAGES])
    i = j % stages
    if j == 1:
        _first_stage(Wp, ddq, rec[k], _row_offsets(T))
    if i == 0:  # a new substep (scheme as set: RK4 or Euler)
        plant_close(Wp, ddq, stages - 1)
        actuate_step(Wp)  # the actuators' torque over this substep (no-op without)
    plant_stage(Wp, J, p, ddq, i)
    _after_stage(Wp, i, stages)
