"""What a serial sweep needs before it starts: memory per worker, and warnings about a
resolution that cannot score some object."""
from __future__ import annotations

import math

from handopt.objects.orientations import orientations

__all__ = ["evaluation_size", "memory_bytes", "orientation_warnings"]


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


def orientation_warnings(cfg, objects: dict) -> list[str]:
    """Warnings for objects whose θ grid is degenerate for the serial family.

    The grid has ``round(period / angle_step)`` orientations per symmetry period
    (docs/model.md §4). With one or two, the central difference in θ reaches the same
    orientation on both sides, so every torque is 0, W(q) is flat and every ball radius is
    0: the object scores 0 whatever the hand. Circles have no θ axis and are fine.
    """
    step = cfg.resolution.angle_step
    hit = []  # (key, symmetry order, orientations)
    for key, shape in objects.items():
        k = getattr(shape, "symmetry_order", 1)
        nt = orientations(k, step) if k else 3
        if nt <= 2:
            hit.append((key, k, nt))
    if not hit:
        return []
    names = ", ".join(f"{key} ({k}-fold: {nt})" for key, k, nt in hit)
    need = math.degrees(2 * math.pi / max(k for _, k, _ in hit) / 3)
    return [f"handopt: warning: angle_step {math.degrees(step):g} deg gives too few orientations per "
            f"symmetry period for {names}; there the θ central difference vanishes, every torque is 0 "
            f"and the object scores 0 for every hand. angle_step {need:g} deg or less gives three."]
