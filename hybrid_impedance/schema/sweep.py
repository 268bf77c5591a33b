"""The sweep file's schema: parameters (grid or Monte Carlo), the summary figure, the sweep."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["ID_COLUMNS", "METRIC_COLUMNS", "RESERVED_COLUMNS", "STATUS_COLUMNS", "TIME_COLUMNS",
           "ParameterSpec", "SummarySpec", "SweepSpec"]

#: Table columns before the parameters, and after them before the metrics.
ID_COLUMNS = ("point", "case")
STATUS_COLUMNS = ("status", "error_type", "error")
TIME_COLUMNS = ("wall_s",)
#: Metric names of :func:`hybrid_impedance.simulation.metrics.compute_metrics` (a parameter
#: may not be named like a column).
METRIC_COLUMNS = ("sse_pos", "sse_vel", "sse_rot", "sse_fe", "max_abs_fe_error", "rms_fe_error",
                  "max_abs_pos_error", "eps_settle_time", "eps_final_rms", "samples",
                  "completed", "events", "torque_saturated_samples", "fe_tail_min",
                  "fe_osc_growth", "impact_overshoot", "force_settling_time",
                  "fe_steady_error", "rms_pos_error", "rms_torque", "contact_losses")
#: Names a sweep parameter may not take (they are the table's own columns).
RESERVED_COLUMNS = set(ID_COLUMNS + STATUS_COLUMNS + TIME_COLUMNS + METRIC_COLUMNS)

Finite = Annotated[float, Field(allow_inf_nan=False)]
PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]

builtin_range = range  # ParameterSpec has a field named 'range'

_GRID_KINDS = ("values", "linspace", "logspace", "range")
_MC_KINDS = ("uniform", "loguniform", "normal", "integers", "choice")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ParameterSpec(_Strict):
    """One swept quantity: the config key(s) it sets and how its values are made.

    Exactly one of ``key``/``keys``, and exactly one generator: for a grid
    ``values``, ``linspace: [start, stop, num]``, ``logspace: [start, stop,
    num]`` (geometric) or ``range: [start, stop, step]`` (integers, stop
    excluded, as Python's); for a Monte Carlo ``uniform: [low, high]``,
    ``loguniform: [low, high]``, ``normal: [mean, std]``, ``integers: [low,
    high]`` (both included) or ``choice: [a, b, ...]``.
    """

    key: str | None = None
    keys: Annotated[list[str], Field(min_length=1)] | None = None
    name: str | None = None
    group: str | None = None
    values: Annotated[list[Any], Field(min_length=1)] | None = None
    linspace: tuple[Finite, Finite, Annotated[int, Field(ge=1)]] | None = None
    logspace: tuple[PosFloat, PosFloat, Annotated[int, Field(ge=1)]] | None = None
    range: Annotated[list[int], Field(min_length=1, max_length=3)] | None = None
    uniform: tuple[Finite, Finite] | None = None
    loguniform: tuple[PosFloat, PosFloat] | None = None
    normal: tuple[Finite, NonNegFloat] | None = None
    integers: tuple[int, int] | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _one_of(self) -> ParameterSpec:
        if (self.key is None) == (self.keys is None):
            raise ValueError("give exactly one of 'key' or 'keys'")
        kinds = [k for k in _GRID_KINDS + _MC_KINDS if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError(f"give exactly one generator of {', '.join(_GRID_KINDS)} (grid) "
                             f"or {', '.join(_MC_KINDS)} (monte_carlo); got "
                             f"{', '.join(kinds) or 'none'}")
        for name in ("uniform", "loguniform", "integers"):
            lo_hi = getattr(self, name)
            if lo_hi is not None and lo_hi[0] > lo_hi[1]:
                raise ValueError(f"{name}: low {lo_hi[0]} is above high {lo_hi[1]}")
        if self.range is not None:
            if len(self.range) == 3 and self.range[2] == 0:
                raise ValueError("range: step must not be 0")
            if not list(builtin_range(*self.range)):
                raise ValueError(f"range {self.range} is empty")
        return self

    @property
    def kind(self) -> str:
        """The generator this parameter uses (``values``, ``linspace``, ...)."""
        return next(k for k in _GRID_KINDS + _MC_KINDS if getattr(self, k) is not None)

    @property
    def all_keys(self) -> list[str]:
        """The config keys this parameter sets (``key`` or ``keys``)."""
        return [self.key] if self.key is not None else list(self.keys or [])

    @property
    def column(self) -> str:
        """Its column name in the results table."""
        return self.name or self.all_keys[0]


class SummarySpec(_Strict):
    """The summary figure: metrics against one parameter, a line per case."""

    x: str | None = None
    metrics: Annotated[list[str], Field(min_length=1)] = ["sse_pos", "sse_vel", "sse_fe"]
    log_y: bool = True


class SweepSpec(_Strict):
    """A sweep file (YAML), validated."""

    name: str | None = None
    config: str
    cases: Annotated[list[str], Field(min_length=1)] | None = None
    method: Literal["grid", "monte_carlo"] = "grid"
    samples: Annotated[int, Field(ge=1)] | None = None
    seed: int = 0
    overrides: dict[str, Any] = {}
    parameters: Annotated[list[ParameterSpec], Field(min_length=1)]
    summary: SummarySpec = SummarySpec()

    @model_validator(mode="after")
    def _method(self) -> SweepSpec:
        allowed = _GRID_KINDS if self.method == "grid" else _MC_KINDS
        for i, p in enumerate(self.parameters):
            if p.kind not in allowed:
                raise ValueError(f"parameters.{i}: '{p.kind}' is not a {self.method} generator; "
                                 f"use one of {', '.join(allowed)}")
            if p.group is not None and self.method != "grid":
                raise ValueError(f"parameters.{i}.group: groups apply to grids only")
        if self.method == "monte_carlo" and self.samples is None:
            raise ValueError("samples: a monte_carlo sweep needs 'samples: N'")
        if self.method == "grid" and self.samples is not None:
            raise ValueError("samples: only a monte_carlo sweep takes 'samples'")
        return self
