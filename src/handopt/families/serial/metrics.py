"""Per (design, object) scores from wrench sets and cage status (docs/model.md §6)."""
from __future__ import annotations

import numpy as np

__all__ = ["METRICS", "MANIPULATION_METRICS", "aggregate", "aggregate_arrays"]

METRICS = (
    "manipulability",
    "manipulability_free",
    "manipulability_caged",
    "cageable_fraction",
    "feasible_fraction",
    "max_radius",
)

#: The manipulation graph's columns (docs/model.md §11,
#: :func:`handopt.families.serial.manipulation.manipulation_scores`).
MANIPULATION_METRICS = ("rest_states", "reorientation_range", "continuous_rotation", "power_pinch")


def aggregate(per_pose: list[dict]) -> dict:
    """Means over test poses (non-feasible poses count as 0)."""
    if len(per_pose) == 0:
        return {m: 0.0 for m in METRICS}
    return aggregate_arrays(np.array([p["radius"] for p in per_pose]),
                            np.array([p["radius_caged"] for p in per_pose]),
                            np.array([p["cageable"] for p in per_pose]),
                            np.array([p["feasible"] for p in per_pose]))


def aggregate_arrays(r: np.ndarray, rc: np.ndarray, cg: np.ndarray, fe: np.ndarray) -> dict:
    """:func:`aggregate` on per-pose arrays (P,): radius and caged radius (float64, N),
    cageable and feasible (bool). Same arithmetic, so the same bits."""
    if len(r) == 0:
        return {m: 0.0 for m in METRICS}
    held = np.where(cg, r, 0.0)
    return {
        "manipulability": float(held.mean()),
        "manipulability_free": float(r.mean()),
        "manipulability_caged": float(rc.mean()),
        "cageable_fraction": float(cg.mean()),
        "feasible_fraction": float(fe.mean()),
        "max_radius": float(held.max()),
    }
