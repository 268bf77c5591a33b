"""Seeing a run in meshcat: a live view in the browser and a standalone HTML replay.

Imports meshcat (and Pinocchio's meshcat visualizer); opt-in. The simulation
never imports this module.

A scene (:class:`CaseView`) is drawn under the meshcat path ``/meshcat/hic``:

* ``robot/visuals/<geometry>`` — the arm's URDF visuals (meshes where the URDF
  has them, primitives otherwise), drawn by
  :class:`pinocchio.visualize.MeshcatVisualizer`;
* ``wall`` — a finite translucent patch of the contact plane around the
  tool's path; its front face is the contact surface;
* ``force/shaft``, ``force/head`` — the force f_e of the tool on the surface,
  an arrow whose tip is the contact point and whose length is
  ``|f_e| × force_scale`` (hidden when there is no contact);
* ``reference`` — the reference tool path (the whole plan, from the start);
* ``tool_path`` — the tool's actual path, drawn up to the current time.

Both paths are drawn on top of everything (no depth test): on a planar arm
the path lies in the arm's plane and would otherwise hide behind its links.

:class:`LiveView` plays scenes in a meshcat server (started on a free local
port, or the port asked for) at real time or a chosen speed.
:func:`write_html` writes a scene as one self-contained HTML page that replays
the motion (a meshcat animation) with no server.
"""

from __future__ import annotations

import importlib
from typing import Any

# Submodule of each public name; imported on first use, so that importing
# ``hybrid_impedance.viz.figures`` (matplotlib) does not load meshcat.
_WHERE = {
    "ROOT": "scene", "Style": "scene", "CaseView": "scene", "VizError": "scene",
    "load_visual_model": "scene", "render_html": "html", "write_html": "html",
    "scene_commands": "html", "LiveView": "live", "check_visuals": "live",
    "start_live_view": "live", "play_cases": "live", "write_case_html": "live",
    "case_figures": "figures", "comparison_figures": "figures",
    "summary_figure": "summary", "sweep_figure": "summary",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    """The public name ``name`` from the submodule that defines it (or a submodule)."""
    if name in ("scene", "drawing", "html", "live", "figures", "summary"):
        return importlib.import_module(f".{name}", __name__)
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
