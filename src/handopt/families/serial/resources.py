"""What a serial sweep needs before it starts: memory per worker."""
from __future__ import annotations

import math

from handopt.objects.orientations import orientations

__all__ = ["evaluation_size", "memory_bytes"]


def evaluation_size(cfg, objects=None) -> tuple[float, float]:
    """(commands + 2, poses) of the largest serial evaluation, as floats (may be huge)."""
    r = cfg.resolution
    nx = round((r.pose_box.x[1] - r.pose_box.x[0]) / r.pose_step) + 1
    ny = round((r.pose_box.y[1] - r.pose_box.y[0]) / r.pose_step) + 1
    orders = [getattr(s, "symmetry_order", 1) for s in objects.values()] if objects else [1]
    nt = 1.0
    for k in orders:  # a circle has one orientation; order k covers 2π/k
        if k:
            nt = max(nt, float(orientations(k, r.angle_step))
                     if math.isfinite(2 * math.pi / k / r.angle_step) else math.inf)
    return float(r.commands + 2), float(nx) * float(ny) * nt


def memory_bytes(cfg, objects=None) -> tuple[float, str]:
    """Peak bytes of the largest serial evaluation, and what it is (for an error).

    A serial evaluation holds about 12 float64 arrays over (commands + 2) × poses at its
    peak -- the finger and hand energies, the wrench field (3 components) and its
    gradients, the escape barrier and temporaries -- measured at 96 bytes per
    (command, pose) at three resolutions; poses = nx·ny·nθ for the least symmetric
    object (nθ = 2π / angle_step for an asymmetric one). Plus the per-node finger
    tables (joint_samples³ nodes).
    """
    cmds, poses = evaluation_size(cfg, objects)
    nodes = float(cfg.resolution.joint_samples) ** 3
    shown = f"{poses:,.0f}" if poses < 1e15 else f"{poses:.3g}"
    return 8.0 * 12 * cmds * poses + 8.0 * 40 * nodes, f"one serial evaluation: {cmds:.0f} commands x {shown} poses"
