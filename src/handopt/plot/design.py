"""Figures of one design: the hand on an object, energy maps and wrench hulls."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

from handopt.plot.figure import _HAND, _OBJ, MM, PlotError, new_figure

__all__ = ["SerialCase", "serial_case", "parse_command", "design_figure", "fractal_design_figure", "any_design_figure",
           "energy_data", "energy_figure", "wrench_data", "wrench_figure"]


# ------------------------------------------------------------------ serial model access
@dataclass
class SerialCase:
    """One serial design ready to evaluate: the library objects the figures need."""

    design: object  # families.base.Design (carries the design_id that seeds commands)
    sd: object  # families.serial.design.SerialDesign
    fm: object  # families.serial.fields.FingerModel
    shape: object
    st: object  # families.serial.family.SerialSettings

    @property
    def open_theta(self) -> np.ndarray:
        return self.fm.grid.node_values()[self.fm.open_idx]

    def sampled_commands(self) -> np.ndarray:
        from handopt.families.serial.grids import design_commands

        return design_commands(self.fm, self.st.resolution, self.st.seed, self.design.design_id)

    def evaluate(self, grid, commands):
        from handopt.families.serial.evaluate import field_for

        return field_for(self.sd, self.shape, self.st.resolution, self.st.constants, self.st.seed,
                         self.design.design_id, grid=grid, commands=commands)


def serial_case(design, shape, st) -> SerialCase:
    from handopt.families.serial.family import design_from_params
    from handopt.families.serial.fields import finger_model

    sd = design_from_params(design.topology, design.params)
    fm = finger_model(sd, st.constants, st.resolution.joint_samples)
    if not fm.valid:
        raise PlotError(f"design {design.design_id} ({design.topology}) has no admissible finger "
                        "configuration (valid = false); nothing to draw")
    return SerialCase(design, sd, fm, shape, st)


def parse_command(text: str | None, fm) -> tuple[list, list, tuple]:
    """Set points snapped to the joint grid, exactly as ``inspect`` does
    (:func:`handopt.families.serial.inspection.parse_command`)."""
    from handopt.families.base import InputError
    from handopt.families.serial.inspection import parse_command as parse

    try:
        return parse(text, fm)
    except InputError as exc:
        raise PlotError(str(exc)) from None


def _fmt_cmd(values, fm) -> str:
    return "[" + ", ".join(f"{v * MM:.0f}mm" if p else f"{math.degrees(v):.0f}°"
                           for v, p in zip(values, fm.grid.is_prismatic)) + "]"


# ------------------------------------------------------------------ drawing primitives
def _capsule(p0, p1, r, n=16) -> np.ndarray:
    """Outline of segment p0→p1 ⊕ disc r (closed polygon, (m, 2))."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    a = math.atan2(*(p1 - p0)[::-1]) if np.any(p1 != p0) else 0.0
    t0 = np.linspace(a + math.pi / 2, a + 3 * math.pi / 2, n)
    t1 = np.linspace(a - math.pi / 2, a + math.pi / 2, n)
    return np.vstack([p0 + r * np.c_[np.cos(t0), np.sin(t0)], p1 + r * np.c_[np.cos(t1), np.sin(t1)]])


def draw_object(ax, shape, pose, label=None, dashed=False, alpha=0.9):
    """The object at ``pose`` (m, rad), filled, in mm."""
    moved = shape.moved(*pose)
    for k, b in enumerate(moved.boundary()):
        ax.add_patch(Polygon(b * MM, closed=True, fc="none" if dashed else _OBJ, ec="#8a6d1f",
                             lw=1.2, ls="--" if dashed else "-", alpha=alpha, zorder=2,
                             label=label if k == 0 else None))
    ax.plot([pose[0] * MM], [pose[1] * MM], marker="+", color="#8a6d1f", ms=8, zorder=2)


def draw_serial_hand(ax, sd, theta_left, theta_right, r_link, ghost=False, label=None):
    """Palm capsule, both fingers' links as capsules of radius ``r_link``, joints marked R/P."""
    from handopt.families.serial.design import world_link_segments

    fc, ec, z = ("none", "#9a9a9a", 1.5) if ghost else ("#bfc7d5", _HAND, 3)
    ls = ":" if ghost else "-"
    if not ghost:
        ax.add_patch(Polygon(_capsule((-sd.palm / 2 * MM, 0), (sd.palm / 2 * MM, 0), r_link * MM),
                             fc="#7f8fa6", ec=_HAND, lw=1, zorder=z, label="palm"))
    segs = world_link_segments(sd, theta_left, theta_right)
    first = True
    for seg in segs:
        for s in seg:
            ax.add_patch(Polygon(_capsule(s[:2] * MM, s[2:] * MM, r_link * MM), fc=fc, ec=ec, lw=1,
                                 ls=ls, zorder=z, alpha=0.95, label=label if first else None))
            first = False
        if ghost:
            continue
        for s, kind in zip(seg, sd.topology):
            # R joints as open circles, P joints as squares, each at the link's start
            ax.plot(*(s[:2] * MM), marker="o" if kind == "R" else "s", ms=7, mfc="white", mec=_HAND,
                    mew=1.2, zorder=z + 0.1)
            ax.annotate(kind, s[:2] * MM, fontsize=6, ha="center", va="center", zorder=z + 0.2)
        ax.plot(*(seg[-1, 2:] * MM), marker=".", color=_HAND, zorder=z + 0.1)


def _square_view(ax, pts_mm, margin=12.0):
    pts = np.asarray(pts_mm, float).reshape(-1, 2)
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(True, lw=0.3, alpha=0.5)


def _extent_points(sd, thetas, shape, pose, r_link):
    from handopt.families.serial.design import world_link_segments

    pts = [[-sd.palm / 2 - r_link, -r_link], [sd.palm / 2 + r_link, r_link]]
    for tl, tr in thetas:
        for seg in world_link_segments(sd, tl, tr):
            pts += seg[:, :2].tolist() + seg[:, 2:].tolist()
    if shape is not None:
        for b in shape.moved(*pose).boundary():
            pts += b.tolist()
    return np.asarray(pts) * MM


# ------------------------------------------------------------------ design
def design_figure(case: SerialCase, pose, command: str | None = None, size=None) -> Figure:
    """The hand to scale with its fingers settled on the object at ``pose`` under a command."""
    from handopt.families.serial.fields import settle

    left, right, _ = parse_command(command, case.fm)
    const, res = case.st.constants, case.st.resolution
    th, e = [], 0.0
    for c, right_side in ((left, False), (right, True)):
        t, ef = settle(case.fm, case.shape, pose, c, const, res.boundary_iterations, right_side)
        th.append(t)
        e += ef
    feasible = th[0] is not None and th[1] is not None
    fig = new_figure(size)
    ax = fig.add_subplot()
    op = case.open_theta
    draw_object(ax, case.shape, pose, label=f"object {case.shape.id}")
    draw_serial_hand(ax, case.sd, op, op, const.r_link, ghost=True, label="open configuration")
    shown = (th[0], th[1]) if feasible else (op, op)
    draw_serial_hand(ax, case.sd, *shown, const.r_link, label="settled" if feasible else "open (infeasible pose)")
    _square_view(ax, _extent_points(case.sd, [(op, op), shown], case.shape, pose, const.r_link))
    state = f"E = {e * MM:.3g} mJ" if feasible else "infeasible pose (object overlaps the palm or the open fingers)"
    ax.set_title(f"{case.sd.topology} design {case.design.design_id}, palm {case.sd.palm * MM:.0f} mm\n"
                 f"command L {_fmt_cmd(left, case.fm)} R {_fmt_cmd(right, case.fm)}; {state}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    return fig


def any_design_figure(design, shape, st, pose, command: str | None = None, size=None, note=print) -> Figure:
    """The design figure of ``design``'s family (``st`` its settings): the serial hand
    under ``command``, or the fractal hand after its grasp (``note`` says that a command
    is ignored)."""
    from handopt.families.fractal.family import FractalSettings, spec_from_params
    from handopt.families.serial.family import SerialSettings

    if isinstance(st, SerialSettings):
        return design_figure(serial_case(design, shape, st), pose, command, size=size)
    if isinstance(st, FractalSettings):
        if command:
            note(f"--command is ignored for {design.family} designs (one closing actuator)")
        return fractal_design_figure(spec_from_params(design.params, st), shape, pose, size=size)[0]
    raise PlotError(f"no design figure for the {design.family} family")


def fractal_design_figure(spec, shape, pose, size=None) -> tuple[Figure, dict]:
    """Both fractal fingers (tree links, tip discs) after grasping, with the contacts."""
    from handopt.families.fractal.design import hand_fk, n_finger_joints, n_tips, tree
    from handopt.families.fractal.evaluate import inspect_fractal

    rep = inspect_fractal(spec, shape, pose)
    Theta = np.r_[rep["theta_finger1"], rep["theta_finger2"], rep["opening"]]
    fk = hand_fk(spec, Theta)
    t, nj, nt = tree(spec.n), n_finger_joints(spec), n_tips(spec)
    fig = new_figure(size)
    ax = fig.add_subplot()
    ax.axhline(0.0, color="#bbbbbb", lw=0.8, ls="--", zorder=0)  # the closing axis
    if np.hypot(*np.subtract(rep["settled_pose"][:2], pose[:2])) > 1e-4 or abs(rep["rotation"]) > 1e-3:
        draw_object(ax, shape, pose, label="test pose", dashed=True, alpha=0.7)
    draw_object(ax, shape, rep["settled_pose"], label=f"object {shape.id}, settled")
    pts = [fk["joints"].reshape(-1, 2), fk["centres"]]
    for f in range(2):
        J = fk["joints"][f] * MM
        base = J[0]
        sx = -1.0 if f == 0 else 1.0  # the actuator carriage sits behind each base
        ax.add_patch(Polygon([base + (0, -4), base + (0, 4), base + (sx * 10, 4), base + (sx * 10, -4)],
                             fc="#7f8fa6", ec=_HAND, zorder=3, label="actuator carriage" if f == 0 else None))
        for g in range(nj - nt):
            kids = np.flatnonzero(t.parent == g)
            ax.add_patch(Polygon([J[g], J[kids[0]], J[kids[1]]], fc="#bfc7d5", ec=_HAND, lw=0.8, zorder=3))
        for k in range(nt):
            g, c = nj - nt + k, fk["centres"][f * nt + k] * MM
            ax.plot([J[g, 0], c[0]], [J[g, 1], c[1]], color=_HAND, lw=1.5, zorder=3)
            ax.add_patch(Circle(c, spec.rho * MM, fc="#bfc7d5", ec=_HAND, lw=0.8, zorder=3))
        ax.plot(J[:, 0], J[:, 1], "o", ms=3, mfc="white", mec=_HAND, zorder=4)
    cp = np.asarray(rep["contacts"]["points"]).reshape(-1, 2)
    if len(cp):
        fn = np.asarray(rep["contacts"]["normals"]).reshape(-1, 2)
        f = np.asarray(rep["contacts"]["forces"])
        # the tip pushes the object along −n; arrows up to 15 mm long for the largest force
        vec = -fn * (15.0 * f / max(float(f.max()), 1e-12))[:, None]
        ax.quiver(cp[:, 0] * MM, cp[:, 1] * MM, vec[:, 0], vec[:, 1], angles="xy", scale_units="xy",
                  scale=1, color="#c0392b", width=0.004, zorder=5)
        ax.plot(cp[:, 0] * MM, cp[:, 1] * MM, "x", color="#c0392b", ms=7, mew=1.5, zorder=6,
                label=f"contacts ({len(cp)}), force on object")
        pts.append(cp)
    for p in (pose, rep["settled_pose"]):
        pts += shape.moved(*p).boundary()
    _square_view(ax, np.vstack(pts) * MM, margin=10.0)
    ax.set_title(f"fractal n = {spec.n}, opening a = {rep['opening'] * MM:.1f} mm; "
                 f"{rep['n_contacts']} contacts, {'stable' if rep['stable'] else 'not stable'} "
                 f"(λ_min = {rep['lambda_min']:.3g} N/m)", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    return fig, rep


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
    t = int(np.argmin(np.abs(grid.thetas - theta)))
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


def energy_figure(case: SerialCase, command: str | None, theta: float = 0.0, size=None) -> tuple[Figure, dict]:
    """Heatmap of E(c; x, y, θ) for one command with wrench arrows and caged poses outlined."""
    left, right, nodes = parse_command(command, case.fm)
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
                 f"command L {_fmt_cmd(left, case.fm)} R {_fmt_cmd(right, case.fm)}\n"
                 f"{int(d['feasible'].sum())}/{d['feasible'].size} poses feasible, {int(d['caged'].sum())} caged; "
                 "arrows: wrench (fx, fy)", fontsize=9)
    return fig, d


# ------------------------------------------------------------------ wrench hull
def wrench_data(case: SerialCase, pose) -> dict:
    """Wrench points of every sampled command at ``pose`` (as ``inspect`` computes them)."""
    from handopt.families.serial.ball import ball_radius
    from handopt.families.serial.grids import pose_grid

    grid = pose_grid(case.st.resolution, case.shape.symmetry_order, anchor=pose)
    ev = case.evaluate(grid, case.sampled_commands())
    i = int(np.argmin(np.abs(grid.xs - pose[0])))
    j = int(np.argmin(np.abs(grid.ys - pose[1])))
    t = int(np.argmin(np.abs(grid.thetas - pose[2])))
    W, caged = ev.W[:, i, j, t], ev.caged[:, i, j, t]
    feasible = bool(ev.field.feasible[i, j, t])
    ok = ~np.isnan(W).any(axis=1)
    return {"W": W[ok], "caged": caged[ok], "feasible": feasible, "n_commands": len(W),
            "radius": ball_radius(W) if feasible else 0.0}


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
    hull = _hull(W) if len(W) else None
    u = np.linspace(0, 2 * np.pi, 73)
    if D == 2:
        ax = fig.add_subplot()
        if hull is not None:
            v = W[hull.vertices]
            ax.add_patch(Polygon(v, fc="#a6cee3", ec="#1f78b4", alpha=0.5, label="convex hull"))
        if r > 0:
            ax.plot(r * np.cos(u), r * np.sin(u), color="#e31a1c", lw=1.5, label=f"ball r = {r:.3g} N")
        ax.set_aspect("equal")
        ax.axhline(0, color="k", lw=0.4)
        ax.axvline(0, color="k", lw=0.4)
    else:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax = fig.add_subplot(projection="3d")
        if hull is not None:
            ax.add_collection3d(Poly3DCollection(W[hull.simplices], facecolor="#a6cee3", edgecolor="#1f78b4",
                                                 linewidths=0.4, alpha=0.25))
        if r > 0:
            vv = np.linspace(0, np.pi, 19)
            ax.plot_wireframe(r * np.outer(np.cos(u), np.sin(vv)), r * np.outer(np.sin(u), np.sin(vv)),
                              r * np.outer(np.ones_like(u), np.cos(vv)), color="#e31a1c", lw=0.5,
                              rstride=4, cstride=2, label=f"ball r = {r:.3g} N")
        ax.scatter([0], [0], [0], color="k", marker="+", s=40)
        ax.set_zlabel("τ/L (N)")
        if len(W):
            span = np.ptp(np.vstack([W, [[0, 0, 0]]]), axis=0)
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
                 f"{len(W)} of {d['n_commands']} commands give a wrench; r(W) = {r:.4g} N", fontsize=9)
    if len(W) or r > 0:
        ax.legend(loc="upper left", fontsize=7)
    return fig, d
