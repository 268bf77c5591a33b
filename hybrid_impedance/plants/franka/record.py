"""The Franka plant's per-cycle record: preallocated arrays written in place."""

from __future__ import annotations

import numpy as np

__all__ = ["CycleRecord"]


class CycleRecord:
    """Preallocated per-cycle arrays (rows written in place: nothing the collector tracks).

    The arrays are :meth:`FrankaPlant.record`'s (which documents them), ``capacity`` rows each.
    """

    def __init__(self, capacity: int, deadline: float = 1.5e-3):
        self.capacity, self.deadline = capacity, deadline
        f = np.full
        self.t = f(capacity, np.nan)
        self.period = f(capacity, np.nan)
        self.robot_period = f(capacity, np.nan)
        self.compute = f(capacity, np.nan)
        self.advance_time = f(capacity, np.nan)
        self.sense_time = f(capacity + 1, np.nan)
        self.success_rate = f(capacity, np.nan)
        self.q = f((capacity, 7), np.nan)
        self.dq = f((capacity, 7), np.nan)
        self.tau_J = f((capacity, 7), np.nan)
        self.tau = f((capacity, 7), np.nan)
        self.tau_cmd = f((capacity, 7), np.nan)
        self.tau_sent = f((capacity, 7), np.nan)
        self.rate_limited = np.zeros(capacity + 1, dtype=bool)
        self.over = np.zeros(capacity + 1, dtype=bool)
        self.wrench = f((capacity, 6), np.nan)
        self.f_n = f(capacity, np.nan)
        self.written = np.zeros(capacity + 1, dtype=bool)
        self.t0: float | None = None

    def sensed(self, k, state, q, dq, w, f_n, period, robot_period):
        """Row k of what sense() read: the robot's state, q, q̇ (7,), the wrench (6,), f_n N."""
        if k >= self.capacity:
            return
        t = state.time.to_sec()
        if self.t0 is None:
            self.t0 = t
        self.t[k] = t - self.t0
        self.period[k] = period
        self.robot_period[k] = robot_period
        self.success_rate[k] = state.control_command_success_rate
        self.q[k] = q
        self.dq[k] = dq
        self.tau_J[k] = state.tau_J
        self.wrench[k] = w
        self.f_n[k] = f_n

    def command(self, k, compute, tau, cmd, sent, limited):
        """Row k of what advance() made: compute s, τ, τ − g, the shaped command (7,) N·m."""
        if k >= self.capacity:
            return
        self.compute[k] = compute
        self.tau[k] = tau
        self.tau_cmd[k] = cmd
        self.tau_sent[k] = sent
        self.rate_limited[k] = limited

    def arrays(self, k: int) -> dict[str, np.ndarray]:
        """Copies of the rows of the samples reached, k commanded (see FrankaPlant.record)."""
        # the samples sensed: one more than commanded when the run ended in sense()
        k = min(k + (1 if k < self.capacity and np.isfinite(self.t[k]) else 0), self.capacity)
        out = {name: getattr(self, name)[:k].copy() for name in
               ("t", "period", "robot_period", "compute", "advance_time", "sense_time",
                "success_rate", "q", "dq", "tau_J", "tau", "tau_cmd", "tau_sent", "rate_limited",
                "over", "wrench", "f_n", "written")}
        out["missed"] = out["robot_period"] > self.deadline + 1e-9
        out["robot_t0"] = np.array(np.nan if self.t0 is None else self.t0)
        return out
