"""``hic-bench --controller-option``: every compensator also with the passivity layers.

Each option adds, beside every compensator's case ``<name>``, a case
``<name>+<suffix>`` with the same compensator section and the ``controller``
section below (the layers' default settings, not tuned on the benchmark), so
the leaderboard shows each compensator with and without each layer at the same
points and seeds (docs/passivity.md).
"""

from __future__ import annotations

import copy

from ...errors import ConfigError

__all__ = ["LAYER_OPTIONS", "layer_suffix", "plain_compensator", "with_layers"]

_TANK = {"type": "energy_tank"}
_GUARD = {"type": "oscillation"}

#: option → (case-name suffix, the ``controller`` section it adds)
LAYER_OPTIONS: dict[str, tuple[str, dict]] = {
    "passivity": ("tank", {"passivity": _TANK}),
    "guard": ("guard", {"guard": _GUARD}),
    "both": ("tank+guard", {"passivity": _TANK, "guard": _GUARD}),
}


def with_layers(cases: dict[str, dict], options: list[str] | None) -> dict[str, dict]:
    """``cases`` (name → overrides) and, per option, each case again with its layers on.

    Raises:
        ConfigError: an unknown option (naming ``--controller-option`` and the valid ones).
    """
    out = dict(cases)
    for opt in options or []:
        if opt not in LAYER_OPTIONS:
            raise ConfigError("--controller-option", f"unknown option '{opt}'; valid: "
                              f"{', '.join(LAYER_OPTIONS)}")
        suffix, section = LAYER_OPTIONS[opt]
        for name, over in cases.items():
            out[f"{name}+{suffix}"] = dict(copy.deepcopy(over), controller=copy.deepcopy(section))
    return out


def layer_suffix(case: str) -> str | None:
    """The layers' suffix of a case name (``tank``, ``guard``, ``tank+guard``), or None.

    The longest suffix of :data:`LAYER_OPTIONS` that ``case`` ends in after a ``+``
    (``nn+tank+guard`` is ``nn`` with ``tank+guard``, not ``nn+tank`` with ``guard``).
    """
    for suffix in sorted((s for s, _ in LAYER_OPTIONS.values()), key=len, reverse=True):
        if case.endswith("+" + suffix) and len(case) > len(suffix) + 1:
            return suffix
    return None


def plain_compensator(case: str) -> str:
    """The compensator of a case name without its layers: ``nn+tank+guard`` → ``nn``."""
    suffix = layer_suffix(case)
    return case if suffix is None else case[:-len(suffix) - 1]
