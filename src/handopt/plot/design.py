"""Figures of one design: the hand on an object (serial or fractal), and the serial model
access the field figures (:mod:`handopt.plot.fields`) share."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from handopt.plot.figure import _HAND, _OBJ, MM, PlotError, new_figure

__all__ = ["SerialCase", "serial_case", "parse_command", "format_command", "draw_object", "draw_serial_hand",
           "design_figure", "fractal_design_figure", "any_design_figure"]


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
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.fields import finger_model

    sd = design_from_params(design.topology, design.params)
    fm = finger_model(sd, st.constants, st.resolution.joint_samples)
    if not fm.valid:
        raise PlotError(f"design {design.design_id} ({design.topology}) has no admissible finger "
                        "configuration (valid = false); nothing to draw")
    return SerialCase(design, sd, fm, shape, st)


def parse_command(text: str | None, fm, note=None) -> tuple[list, list, tuple]:
    """Set points snapped to the joint grid, exactly as ``inspect`` does
    (:func:`handopt.families.serial.inspection.parse_command`); ``note(msg)`` is called
    for each set point clamped into its joint's range."""
    from handopt.families.base import InputError
    from handopt.families.serial.inspection import parse_command as parse

    notes: list[str] = []
    try:
        out = parse(text, fm, notes)
    except InputError as exc:
        raise PlotError(str(exc)) from None
    for msg in notes:
        if note is not None:
            note(msg)
    return out


def format_command(values, fm) -> str:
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


def square_view(ax, pts_mm, margin=12.0):
    pts = np.asarray(pts_mm, float).reshape(-1, 2)
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(True, lw=0.3, alpha=0.5)


def extent_points(sd, thetas, shape, pose, r_link):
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
def design_figure(case: SerialCase, pose, command: str | None = None, size=None, note=None) -> Figure:
    """The hand to scale with its fingers settled on the object at ``pose`` under a command
    (``note(msg)``: what was clamped)."""
    from handopt.families.serial.fields import settle

    left, right, _ = parse_command(command, case.fm, note)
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
    square_view(ax, extent_points(case.sd, [(op, op), shown], case.shape, pose, const.r_link))
    state = f"E = {e * MM:.3g} mJ" if feasible else "infeasible pose (object overlaps the palm or the open fingers)"
    ax.set_title(f"{case.sd.topology} design {case.design.design_id}, palm {case.sd.palm * MM:.0f} mm\n"
                 f"command L {format_command(left, case.fm)} R {format_command(right, case.fm)}; {state}", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    return fig


def any_design_figure(design, shape, st, pose, command: str | None = None, size=None, note=print) -> Figure:
    """The design figure of ``design``'s family (``st`` its settings): the serial hand
    under ``command``, or the fractal hand after its grasp (``note`` says what of the
    command is clamped, or that it is ignored)."""
    from handopt.families.fractal.family import FractalSettings, spec_from_params
    from handopt.families.serial.family import SerialSettings

    if isinstance(st, SerialSettings):
        return design_figure(serial_case(design, shape, st), pose, command, size=size, note=note)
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
    square_view(ax, np.vstack(pts) * MM, margin=10.0)
    ax.set_title(f"fractal n = {spec.n}, opening a = {rep['opening'] * MM:.1f} mm; "
                 f"{rep['n_contacts']} contacts, {'stable' if rep['stable'] else 'not stable'} "
                 f"(λ_min = {rep['lambda_min']:.3g} N/m)", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    return fig, rep
