"""Figures of one serial design's energy fields: an energy map slice and a pose's wrench hull."""
from __future__ import annotations

import math

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle

from handopt.plot.design import (
    SerialCase,
    draw_object,
    draw_serial_hand,
    format_command,
    parse_command,
)
from handopt.plot.figure import _HAND, MM, new_figure

__all__ = ["energy_data", "energy_figure", "wrench_data", "wrench_figure"]


# ------------------------------------------------------------------ energy map
def energy_data(case: SerialCase, nodes, theta: float = 0.0) -> dict:
    """E, wrench and cage state of one command over the (x, y) pose grid at orientation θ.

    The grid is the config's pose grid with its θ axis anchored at ``theta``, so every
    (x, y) node is a pose ``handopt inspect`` evaluates with the same grid (equal numbers).
    The whole θ range is computed because cages and wrenches need the θ neighbours.
    """
    from handopt.families.serial.grids import pose_grid

    res = case.st.resolution
    grid = pose_grid(res, case.shape.symmetry_order, anchor=(res.pose_box.x[0], res.pose_box.y[0], theta))
    ev = case.evaluate(grid, np.array([nodes], dtype=np.int64))
    t = grid.theta_index(theta)
    return {"grid": grid, "t": t, "theta": float(grid.thetas[t]), "E": ev.field.E[0, :, :, t],
            "feasible": ev.field.feasible[:, :, t], "W": ev.W[0, :, :, t], "caged": ev.caged[0, :, :, t],
            "B": ev.B[0, :, :, t]}


def _cell_edges(v):
    h = v[1] - v[0]
    return np.r_[v - h / 2, v[-1] + h / 2]


def _mask_outline(mask, xe, ye) -> list:
    """Cell-edge segments around the True cells of ``mask`` (nx, ny): the exact outline."""
    m = np.pad(mask, 1)
    segs = []
    for i, j in zip(*np.nonzero(mask)):
        x0, x1, y0, y1 = xe[i], xe[i + 1], ye[j], ye[j + 1]
        if not m[i, j + 1]:
            segs.append([(x0, y0), (x0, y1)])
        if not m[i + 2, j + 1]:
            segs.append([(x1, y0), (x1, y1)])
        if not m[i + 1, j]:
            segs.append([(x0, y0), (x1, y0)])
        if not m[i + 1, j + 2]:
            segs.append([(x0, y1), (x1, y1)])
    return segs


def energy_figure(case: SerialCase, command: str | None, theta: float = 0.0, size=None,
                  note=None) -> tuple[Figure, dict]:
    """Heatmap of E(c; x, y, θ) for one command with wrench arrows and caged poses outlined
    (``note(msg)``: what of the command was clamped)."""
    left, right, nodes = parse_command(command, case.fm, note)
    d = energy_data(case, nodes, theta)
    g = d["grid"]
    xe, ye = _cell_edges(g.xs) * MM, _cell_edges(g.ys) * MM
    E = np.ma.masked_where(~d["feasible"] | ~np.isfinite(d["E"]), d["E"] * MM)
    fig = new_figure(size)
    ax = fig.add_subplot()
    cmap = colormaps["viridis"].with_extremes(bad="#d9d9d9")
    mesh = ax.pcolormesh(xe, ye, E.T, cmap=cmap, shading="flat", zorder=0)
    fig.colorbar(mesh, ax=ax, label="E (mJ); grey: infeasible", shrink=0.85)
    W = d["W"]
    ok = d["feasible"] & ~np.isnan(W[..., 0]) & ~np.isnan(W[..., 1])
    X, Y = np.meshgrid(g.xs * MM, g.ys * MM, indexing="ij")
    if ok.any():
        mag = np.hypot(W[..., 0][ok], W[..., 1][ok])
        ref = float(np.percentile(mag, 90)) or float(mag.max()) or 1.0
        # 90 % of the arrows fit inside their cell: big rim gradients must not hide the rest
        q = ax.quiver(X[ok], Y[ok], W[..., 0][ok], W[..., 1][ok], color="white", edgecolor="black", pivot="middle",
                      angles="xy", scale_units="xy", scale=ref / (0.9 * g.steps[0] * MM),
                      linewidth=0.4, width=0.004, zorder=4)
        ax.quiverkey(q, 0.86, 0.96, ref, f"{ref:.2g} N", labelpos="E", coordinates="axes", labelcolor="white",
                     fontproperties={"size": 7})
    segs = _mask_outline(d["caged"], xe, ye)
    ax.add_collection(LineCollection(segs, colors="#e41a1c", linewidths=1.6, zorder=5))
    tb = case.st.resolution
    ax.add_patch(Rectangle((tb.test_box.x[0] * MM, tb.test_box.y[0] * MM), np.ptp(tb.test_box.x) * MM,
                           np.ptp(tb.test_box.y) * MM, fc="none", ec="white", ls="--", lw=0.8, zorder=1))
    op = case.open_theta
    draw_serial_hand(ax, case.sd, op, op, case.st.constants.r_link)
    handles = [Line2D([], [], color="#e41a1c", lw=1.6, label="caged poses"),
               Line2D([], [], color="white", ls="--", lw=0.8, label="test box"),
               Patch(fc="#bfc7d5", ec=_HAND, label="hand (open)")]
    if d["caged"].any():
        # the deepest cage shows the object at scale where the hand holds it
        with np.errstate(invalid="ignore"):  # inf − inf at infeasible poses, masked anyway
            depth = np.where(d["caged"], d["B"] - d["E"], -np.inf)
        i, j = np.unravel_index(int(np.argmax(depth)), depth.shape)
        draw_object(ax, case.shape, (g.xs[i], g.ys[j], d["theta"]), dashed=True, alpha=0.9)
        handles.append(Line2D([], [], color="#8a6d1f", ls="--", label="object at deepest cage"))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("object x (mm)")
    ax.set_ylabel("object y (mm)")
    ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.8)
    ax.set_title(f"{case.sd.topology} {case.design.design_id} on {case.shape.id}, θ = {math.degrees(d['theta']):.0f}°; "
                 f"command L {format_command(left, case.fm)} R {format_command(right, case.fm)}\n"
                 f"{int(d['feasible'].sum())}/{d['feasible'].size} poses feasible, {int(d['caged'].sum())} caged; "
                 "arrows: wrench (fx, fy)", fontsize=9)
    return fig, d


# ------------------------------------------------------------------ wrench hull
def wrench_data(case: SerialCase, pose) -> dict:
    """The wrench set at ``pose`` (as ``inspect`` computes it): ``W`` the sampled pairs'
    wrenches (with their cage flags), ``set`` the vertices of the hull of every node pair's
    wrench (the Minkowski sum of the fingers' sets), and its ball radius."""
    from handopt.families.serial.gradients import finger_gradients, wrenches
    from handopt.families.serial.grids import pose_grid
    from handopt.families.serial.minkowski import minkowski_radius, minkowski_vertices

    grid = pose_grid(case.st.resolution, case.shape.symmetry_order, anchor=pose)
    ev = case.evaluate(grid, case.sampled_commands())
    i = int(np.argmin(np.abs(grid.xs - pose[0])))
    j = int(np.argmin(np.abs(grid.ys - pose[1])))
    t = grid.theta_index(pose[2])
    W, caged = ev.W[:, i, j, t], ev.caged[:, i, j, t]
    feasible = bool(ev.field.feasible[i, j, t])
    ok = ~np.isnan(W).any(axis=1)
    res, const = case.st.resolution, case.st.constants
    q = np.asarray(pose, dtype=float)[None]
    two_d = case.shape.symmetry_order == 0
    sets = [wrenches(finger_gradients(case.fm, case.shape, q, const, res.boundary_iterations, r).at(0),
                     float(case.shape.L), two_d) for r in (False, True)]
    return {"W": W[ok], "caged": caged[ok], "feasible": feasible, "n_commands": len(W),
            "set": minkowski_vertices(*sets) if feasible else np.zeros((0, W.shape[1])),
            "radius": minkowski_radius(*sets) if feasible else 0.0}


def _hull(P):
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(P) if len(np.unique(P, axis=0)) > P.shape[1] else None
    except QhullError:  # flat or degenerate sets have no full-dimensional hull
        return None


def wrench_figure(case: SerialCase, pose, size=None) -> tuple[Figure, dict]:
    """Wrench points, their convex hull and the largest origin-centred ball inside it."""
    d = wrench_data(case, pose)
    W, caged, r = d["W"], d["caged"], d["radius"]
    D = W.shape[1] if W.ndim == 2 and W.size else (2 if case.shape.symmetry_order == 0 else 3)
    fig = new_figure(size)
    S = d["set"]
    hull = _hull(S) if len(S) else None
    u = np.linspace(0, 2 * np.pi, 73)
    if D == 2:
        ax = fig.add_subplot()
        if hull is not None:
            v = S[hull.vertices]
            ax.add_patch(Polygon(v, fc="#a6cee3", ec="#1f78b4", alpha=0.5, label="hull of every command pair"))
        if r > 0:
            ax.plot(r * np.cos(u), r * np.sin(u), color="#e31a1c", lw=1.5, label=f"ball r = {r:.3g} N")
        ax.set_aspect("equal")
        ax.axhline(0, color="k", lw=0.4)
        ax.axvline(0, color="k", lw=0.4)
    else:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax = fig.add_subplot(projection="3d")
        if hull is not None:
            ax.add_collection3d(Poly3DCollection(S[hull.simplices], facecolor="#a6cee3", edgecolor="#1f78b4",
                                                 linewidths=0.4, alpha=0.25))
        if r > 0:
            vv = np.linspace(0, np.pi, 19)
            ax.plot_wireframe(r * np.outer(np.cos(u), np.sin(vv)), r * np.outer(np.sin(u), np.sin(vv)),
                              r * np.outer(np.ones_like(u), np.cos(vv)), color="#e31a1c", lw=0.5,
                              rstride=4, cstride=2, label=f"ball r = {r:.3g} N")
        ax.scatter([0], [0], [0], color="k", marker="+", s=40)
        ax.set_zlabel("τ/L (N)")
        if len(W) or len(S):
            span = np.ptp(np.vstack([W.reshape(-1, 3), S.reshape(-1, 3), [[0, 0, 0]]]), axis=0)
            # equal scales, so the ball looks like a ball; a flat set still gets a visible box
            ax.set_box_aspect(np.maximum(span, 0.2 * max(float(span.max()), 1e-9)))
    pts = [W[~caged], W[caged]] if len(W) else [np.empty((0, D))] * 2
    for P, kw in zip(pts, ({"color": "#4d4d4d", "s": 10, "label": f"not caged ({len(pts[0])})"},
                           {"color": "#e31a1c", "s": 28, "marker": "D", "label": f"caged ({len(pts[1])})"})):
        if len(P):
            ax.scatter(*P.T, **kw)
    ax.set_xlabel("fx (N)")
    ax.set_ylabel("fy (N)")
    where = f"({pose[0] * MM:.0f} mm, {pose[1] * MM:.0f} mm, {math.degrees(pose[2]):.0f}°)"
    status = "" if d["feasible"] else " — infeasible pose, no wrenches"
    ax.set_title(f"{case.sd.topology} {case.design.design_id} on {case.shape.id} at {where}{status}\n"
                 f"hull: every command pair; points: the {d['n_commands']} sampled pairs; r(W) = {r:.4g} N",
                 fontsize=9)
    if len(W) or len(S) or r > 0:
        ax.legend(loc="upper left", fontsize=7)
    return fig, d
