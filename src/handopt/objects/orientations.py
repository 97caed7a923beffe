"""How many orientations an object has on a pose grid of a given angle step (§4)."""
from __future__ import annotations

import math

__all__ = ["orientation_count", "orientations"]


def orientation_count(period: float, angle_step: float) -> int:
    """Orientations of the pose grid over one symmetry ``period`` (rad): the equal steps
    nearest ``angle_step`` (docs/model.md §4), at least one."""
    return max(1, int(round(period / angle_step)))


def orientations(symmetry_order: int, angle_step: float) -> int:
    """Orientations on the pose grid of an object of rotational ``symmetry_order``: 1 for
    a circle (order 0, no θ axis), else :func:`orientation_count` of its period 2π/k."""
    return 1 if not symmetry_order else orientation_count(2 * math.pi / symmetry_order, angle_step)
