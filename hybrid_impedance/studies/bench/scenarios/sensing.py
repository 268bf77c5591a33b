"""``sensing``: the arm config's task seen through realistic sensors."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from ....registry import Entry
from ....schema.base import NonNegFloat
from .base import ArmFacts, ScenarioSpec, Variant

__all__ = ["ENTRY", "sensing", "SensingScenario"]


class SensingScenario(ScenarioSpec):
    """F/T noise, quantized encoders and an estimated acceleration instead of ideal sensors.

    Changes the ``sensors`` section only: the wrist F/T sensor with white noise
    of σ ``force_noise`` N per force component (unfiltered); encoders of
    ``counts_per_rev`` counts per revolution with the joint velocity a finite
    difference of the quantized positions (an arm with encoders only); the
    acceleration in ε from the kinematic Kalman filter at its documented
    settings (``jerk_psd`` 1e4 (m/s³)²·s, σ 1e-5 m and 1e-3 m/s:
    docs/beyond.md). Its noise is seeded by the case's ``seed``. The
    controller is given what a real one is, so a compensator that differentiates
    or learns from noisy signals pays for it: the measurement-noise robustness
    test (sensor noise and quantization; docs/beyond.md measures the paper's
    network under it).

    Attributes:
        force_noise: σ of the F/T sensor's force noise, N.
        counts_per_rev: encoder counts per revolution (2^18 = 262144).
    """

    name: Literal["sensing"] = "sensing"
    force_noise: NonNegFloat = 0.1
    counts_per_rev: Annotated[int, Field(ge=1)] = 2 ** 18
    summary: ClassVar[str] = "F/T sigma 0.1 N, 2^18-count encoders, Kalman acceleration estimate"


def sensing(spec: SensingScenario, arm: ArmFacts) -> list[Variant]:
    """One variant: the sensors section."""
    over = {"sensors": {"encoder": {"counts_per_rev": int(spec.counts_per_rev),
                                    "velocity": "finite_difference"},
                        "force": {"noise": float(spec.force_noise)},
                        "acceleration": {"estimator": "kalman"}}}
    return [Variant("", over, {"force_noise": float(spec.force_noise),
                               "counts_per_rev": float(spec.counts_per_rev)})]


#: the registry entry: factory(spec, ctx: ScenarioContext) -> sensing(spec, ctx.arm)
ENTRY = Entry("sensing", SensingScenario, lambda spec, ctx: sensing(spec, ctx.arm))
