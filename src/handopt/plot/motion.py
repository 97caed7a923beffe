"""Figures of quasi-static motion on a serial design's energy maps (docs/model.md §11):
walks from a grid of starts over one command's map, the histogram of the walks'
endpoint energy shares (the Model W study's Fig. 4A), and a plan's rest poses."""
from __future__ import annotations

import math

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from handopt.plot.design import (
    SerialCase,
    draw_object,
    draw_serial_hand,
    extent_points,
    format_command,
    square_view,
)
from handopt.plot.figure import _HAND, MM, PlotError, new_figure

__all__ = ["case_maps", "trajectories_figure", "endpoints_figure", "plan_figure", "endpoint_report", "plan_report"]

_REST, _ESC, _PATH = "#e41a1c", "#ff7f00", "white"


def case_maps(case: SerialCase, extra=None):
    """The energy maps of ``case`` on its object at its settings' resolution
    (:func:`handopt.families.serial.maps.design_maps`), ``extra`` (k, 2) command pairs
    (flat nodes) appended after the sampled ones."""
    from handopt.families.serial.maps import design_maps

    st = case.st
    maps = design_maps(case.sd, case.shape, st.resolution, st.constants, st.seed, case.design.design_id,
                       st.constants.eps_move, None if extra is None else np.asarray(extra, np.int64))
    if maps is None:  # serial_case refuses these first; kept for callers that build a case by hand
        raise PlotError(f"design {case.design.design_id} has no admissible finger configuration")
    return maps


def _cell_edges(v):
    h = v[1] - v[0] if len(v) > 1 else 1.0
    return np.r_[v - h / 2, v[-1] + h / 2]


def _where(case: SerialCase) -> str:
    return f"{case.sd.topology} {case.design.design_id} on {case.shape.id}"


def _command_text(maps, row: int, fm) -> str:
    v = maps.command_values(row)
    return f"L {format_command(v['left'], fm)} R {format_command(v['right'], fm)}"


def _test_box(ax, case: SerialCase, colour="white"):
    tb = case.st.resolution.test_box
    ax.add_patch(Rectangle((tb.x[0] * MM, tb.y[0] * MM), np.ptp(tb.x) * MM, np.ptp(tb.y) * MM, fc="none",
                           ec=colour, ls="--", lw=0.8, zorder=1))


# ------------------------------------------------------------------ trajectories
def trajectories_figure(case: SerialCase, maps, row: int, theta_index: int = 0, starts=None,
                        size=None) -> tuple[Figure, dict]:
    """Quasi-static walks under command ``row`` from a grid of starts, over the map's
    slice at the starts' orientation (cf. the study's Fig. 4B–E).

    Paths are the walks' (x, y) projected onto that slice: a diamond marks each step that
    turns the object by one θ step. A filled red dot is a rest pose at the slice's θ, a
    hollow one a rest at another θ (the colour under it is then not its energy), an
    orange cross the border pose where a walk escaped. Returns the figure and
    ``{"starts", "walks" (None at infeasible starts), "theta"}``.
    """
    from handopt.families.serial.endpoints import start_grid

    g = maps.grid
    nx, ny, nt = g.shape
    starts = start_grid(g, theta_index=theta_index) if starts is None else np.asarray(starts, np.int64)
    E = maps.field.E[row]
    t = theta_index
    walks = [maps.walk(row, int(s)) if np.isfinite(E.ravel()[s]) else None for s in starts]
    xe, ye = _cell_edges(g.xs) * MM, _cell_edges(g.ys) * MM
    sl = E[:, :, t]
    fig = new_figure(size)
    ax = fig.add_subplot()
    cmap = colormaps["viridis"].with_extremes(bad="#d9d9d9")
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(np.where(np.isfinite(sl), sl, np.nan)).T * MM, cmap=cmap,
                         shading="flat", zorder=0)
    fig.colorbar(mesh, ax=ax, label=f"E (mJ) at θ = {math.degrees(g.thetas[t]):.0f}°; grey: infeasible",
                 shrink=0.85)
    _test_box(ax, case)
    op = maps.finger.grid.node_values()[maps.finger.open_idx]
    draw_serial_hand(ax, case.sd, op, op, case.st.constants.r_link)
    n_rest = n_esc = n_bad = 0
    ends = {}
    for s, w in zip(starts, walks):
        i, j, _ = np.unravel_index(int(s), g.shape)
        if w is None:
            n_bad += 1
            ax.plot(g.xs[i] * MM, g.ys[j] * MM, "x", color="#595959", ms=6, mew=1.2, zorder=6)
            continue
        pi, pj, pt = np.unravel_index(w.poses, g.shape)
        px, py = g.xs[pi] * MM, g.ys[pj] * MM
        ax.plot(px, py, color=_PATH, lw=1.2, zorder=5, solid_capstyle="round")
        turn = w.theta_steps != 0
        if turn.any():
            ax.plot(px[turn], py[turn], "d", color=_PATH, mec="black", mew=0.5, ms=4, zorder=6)
        ax.plot(px[0], py[0], "o", mfc="white", mec="black", ms=5, mew=0.8, zorder=7)
        if w.escaped:
            n_esc += 1
            ax.plot(px[-1], py[-1], "X", color=_ESC, mec="black", mew=0.5, ms=8, zorder=8)
        else:
            n_rest += 1
            same = pt[-1] == t
            ax.plot(px[-1], py[-1], "o", mfc=_REST if same else "none", mec=_REST if not same else "black",
                    mew=1.4 if not same else 0.6, ms=7, zorder=8)
            ends[w.end] = ends.get(w.end, 0) + 1
    handles = [Line2D([], [], color="none", marker="o", mfc="white", mec="black", label="start"),
               Line2D([], [], color=_PATH, lw=1.2, marker="d", mec="black", ms=4, label="path (◆ a θ step)"),
               Line2D([], [], color="none", marker="o", mfc=_REST, mec="black", ms=7, label=f"rest ({n_rest})"),
               Line2D([], [], color="none", marker="o", mfc="none", mec=_REST, mew=1.4, ms=7,
                      label="rest at another θ"),
               Line2D([], [], color="none", marker="X", mfc=_ESC, mec="black", ms=8, label=f"escaped ({n_esc})")]
    if n_bad:
        handles.append(Line2D([], [], color="none", marker="x", mec="#595959", mew=1.2,
                              label=f"infeasible start ({n_bad})"))
    if ends:
        # the rest most walks end in shows the object to scale where this command leaves it
        common = min(ends, key=lambda q: (-ends[q], q))
        draw_object(ax, case.shape, _pose(g, common), dashed=True, alpha=0.9)
        handles.append(Line2D([], [], color="#8a6d1f", ls="--", label=f"object at commonest rest ({ends[common]})"))
    handles.append(Patch(fc="#bfc7d5", ec=_HAND, label="hand (open)"))
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("object x (mm)")
    ax.set_ylabel("object y (mm)")
    ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.8)
    ax.set_title(f"{_where(case)}: quasi-static walks from {len(starts)} starts at θ = "
                 f"{math.degrees(g.thetas[t]):.0f}°\ncommand {_command_text(maps, row, case.fm)}; "
                 f"{n_rest} rest, {n_esc} escaped, {n_bad} infeasible starts", fontsize=9)
    return fig, {"starts": starts, "walks": walks, "theta": float(g.thetas[t])}


def _pose(g, flat):
    i, j, t = np.unravel_index(int(flat), g.shape)
    return float(g.xs[i]), float(g.ys[j]), float(g.thetas[t])


# ------------------------------------------------------------------ endpoint shares
def endpoints_figure(case: SerialCase, maps, starts=None, size=None, low: float = 10.0) -> tuple[Figure, object]:
    """Histogram of the endpoint energy shares of every start × sampled command (cf. the
    study's Fig. 4A), in 5 % bins, the walks that moved apart from those that stayed at
    their start (on a flat part of the map); escaped walks and infeasible starts are
    counted in the legend. Returns the figure and the
    :class:`~handopt.families.serial.endpoints.Endpoints`."""
    from handopt.families.serial.endpoints import INFEASIBLE, REST, endpoint_experiment, start_grid

    starts = start_grid(maps.grid) if starts is None else np.asarray(starts, np.int64)
    ep = endpoint_experiment(maps, starts)
    at_rest = ep.outcome == REST
    moved = ep.moved & at_rest
    stayed = at_rest & ~ep.moved
    counts = ep.counts()
    fig = new_figure(size)
    ax = fig.add_subplot()
    bins = np.linspace(0.0, 100.0, 21)
    runs = ep.runs
    scale = 100.0 / runs if runs else 1.0
    data = [ep.share[moved], ep.share[stayed]]
    if at_rest.any():
        ax.hist(data, bins=bins, stacked=True, weights=[np.full(len(d), scale) for d in data],
                color=["#1f78b4", "#a6cee3"], edgecolor="white", linewidth=0.5,
                label=[f"rest after moving ({int(moved.sum())})", f"rest at the start ({int(stayed.sum())})"])
    ax.axvline(low, color=_REST, ls="--", lw=1.2, label=f"{low:g} % of the map's energy range")
    of_rest, of_all = ep.below(low)
    ax.plot([], [], " ", label=f"escaped ({counts['escaped']}): not in the histogram")
    bad = int((ep.outcome == INFEASIBLE).all(axis=1).sum())
    if bad:
        ax.plot([], [], " ", label=f"infeasible starts: {bad} of {len(starts)}")
    if np.isfinite(of_rest):
        ax.text(0.97, 0.75, f"below {low:g} %:\n{of_rest:.1f} % of rest endpoints\n{of_all:.1f} % of all runs",
                transform=ax.transAxes, ha="right", va="top", fontsize=10,
                bbox={"fc": "white", "ec": _REST, "alpha": 0.9})
    else:
        ax.text(0.5, 0.5, "no walk came to rest", transform=ax.transAxes, ha="center", fontsize=11)
    ax.set_xlim(0, 100)
    ylabel = "runs (% of runs from feasible starts)"
    if at_rest.any() and np.histogram(ep.share[at_rest], bins)[0].max() > 0.9 * at_rest.sum() and \
            np.histogram(ep.share[at_rest], bins)[0][1:].any():
        # one bin holding nearly every run would flatten the rest of the histogram to nothing
        ax.set_yscale("log")
        ylabel += ", log scale"
    ax.set_xlabel("endpoint energy share: (E(rest) − min E) / (max E − min E) of the command's map (%)")
    ax.set_ylabel(ylabel)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    ax.set_title(f"{_where(case)}: endpoints of {runs} runs ({len(starts)} starts × {len(ep.rows)} sampled commands, "
                 f"θ = {math.degrees(maps.grid.thetas[0]):.0f}°)\n{counts['rest']} rest, {counts['escaped']} escaped "
                 f"({100.0 * counts['escaped'] / runs if runs else 0:.1f} %)", fontsize=9)
    return fig, ep


# ------------------------------------------------------------------ plan
def plan_figure(case: SerialCase, maps, start: int, steps, goal: int | None = None, size=None) -> Figure:
    """The object's rest poses along a plan (:func:`handopt.families.serial.plan.plan_motion`),
    numbered, over the hand settled at the first step's command on the first rest pose
    (the open hand dotted); the start grid pose dashed grey, a goal pose dotted green.
    The steps (command, rest pose, turn, grasp kind) are listed beside the drawing."""
    from handopt.families.serial.fields import settle

    if not steps:
        raise PlotError("the plan has no steps")
    g = maps.grid
    const, res = case.st.constants, case.st.resolution
    poses = [_pose(g, s.pose) for s in steps]
    power = maps.power_of(np.array([s.pose for s in steps], np.int64))
    fig = new_figure(size)
    gs = fig.add_gridspec(1, 2, width_ratios=[2.8, 1.4])
    ax = fig.add_subplot(gs[0])
    side = fig.add_subplot(gs[1])
    side.axis("off")
    op = maps.finger.grid.node_values()[maps.finger.open_idx]
    first = maps.command_values(steps[0].command)
    th = [settle(maps.finger, case.shape, poses[0], first[k], const, res.boundary_iterations, k == "right")[0]
          for k in ("left", "right")]
    draw_serial_hand(ax, case.sd, op, op, const.r_link, ghost=True, label="open configuration")
    settled = (th[0], th[1]) if th[0] is not None and th[1] is not None else (op, op)
    draw_serial_hand(ax, case.sd, *settled, const.r_link, label="settled under step 1's command")
    s0 = _pose(g, start)
    _outline(ax, case.shape, s0, "#7f7f7f", "--", "start")
    if goal is not None:
        _outline(ax, case.shape, _pose(g, goal), "#33a02c", ":", "goal")
    cols = colormaps["plasma"](np.linspace(0.05, 0.8, len(steps)))
    for k, (q, c) in enumerate(zip(poses, cols)):
        _outline(ax, case.shape, q, c, "-", "rest poses" if k == 0 else None, lw=1.4)
    xy = np.array([s0[:2]] + [q[:2] for q in poses]) * MM
    ax.plot(xy[:, 0], xy[:, 1], color="black", lw=0.8, ls="-", marker=".", ms=4, zorder=6)
    for k, (q, c) in enumerate(zip(poses, cols)):
        ax.annotate(str(k + 1), (q[0] * MM, q[1] * MM), xytext=(4, 4), textcoords="offset points", fontsize=9,
                    fontweight="bold", color=c, zorder=7,
                    bbox={"boxstyle": "circle,pad=0.15", "fc": "white", "ec": c, "lw": 0.8})
    pts = extent_points(case.sd, [(op, op), settled], None, None, const.r_link)
    for q in [s0, *poses] + ([_pose(g, goal)] if goal is not None else []):
        pts = np.vstack([pts] + [b * MM for b in case.shape.moved(*q).boundary()])
    square_view(ax, pts, margin=10.0)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    dt = math.degrees(g.steps[2]) if g.shape[2] > 1 else 0.0
    shown = 24  # rows that fit the side panel at the default size
    lines = ["  # cmd   x    y    θ  turn grasp", f"  0   –{_pose_cols(s0)}      start"]
    for k, (s, q) in enumerate(zip(steps[:shown], poses)):
        kind = "power" if power[k] else "pinch"
        lines.append(f"{k + 1:>3} {s.command:>3}{_pose_cols(q)} {s.turn * dt:+4.0f}° {kind}")
    if len(steps) > shown:
        lines.append(f"... {len(steps) - shown} more steps")
    side.text(0.0, 0.93, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=7,
              transform=side.transAxes)
    side.text(0.0, 0.06, "cmd: row of the design's sampled\ncommands; x, y in mm, θ in degrees;\n"
              "turn: θ unwrapped along the plan", va="bottom", ha="left", fontsize=6.5, transform=side.transAxes,
              color="#595959")
    ax.set_title(f"{_where(case)}: plan of {len(steps)} step(s), {len(steps) - 1} command switch(es)\n"
                 f"step 1: {_command_text(maps, steps[0].command, case.fm)}", fontsize=9)
    return fig


def _pose_cols(q) -> str:
    return f" {q[0] * MM:4.0f} {q[1] * MM:4.0f} {math.degrees(q[2]):4.0f}"


def _outline(ax, shape, pose, colour, ls, label, lw=1.1):
    from matplotlib.patches import Polygon

    for k, b in enumerate(shape.moved(*pose).boundary()):
        ax.add_patch(Polygon(b * MM, closed=True, fc="none", ec=colour, lw=lw, ls=ls, zorder=5,
                             label=label if k == 0 else None))


# ------------------------------------------------------------------ what the commands print
def endpoint_report(ep, low: float = 10.0) -> list[str]:
    """Two lines summing up an :class:`~handopt.families.serial.endpoints.Endpoints`."""
    c, runs = ep.counts(), ep.runs
    of_rest, of_all = ep.below(low)
    s = ep.share[ep.outcome == 0]
    med = float(np.median(s)) if len(s) else float("nan")
    esc = 100.0 * c["escaped"] / runs if runs else float("nan")
    return [f"runs: {runs} ({len(ep.starts)} starts x {len(ep.rows)} commands, {c['infeasible start']} infeasible "
            f"start-command pairs left out); rest: {c['rest']}, escaped: {c['escaped']} ({esc:.1f} %), moved: "
            f"{int(ep.moved.sum())}",
            f"below {low:g} %: {of_rest:.1f} % of rest endpoints, {of_all:.1f} % of all runs; median share "
            f"{med:.2f} %"]


def plan_report(maps, steps) -> list[str]:
    """One line per plan step: command row and set points (SI), rest pose, turn (deg)."""
    import json

    g = maps.grid
    dt = math.degrees(g.steps[2]) if g.shape[2] > 1 else 0.0
    out = [f"plan: {len(steps)} step(s), {len(steps) - 1} command switch(es)"]
    for k, s in enumerate(steps, 1):
        x, y, th = _pose(g, s.pose)
        cmd = json.dumps({side: [round(v, 6) for v in vs] for side, vs in maps.command_values(s.command).items()})
        out.append(f"{k}: command {s.command} {cmd} -> rest ({x:.6g}, {y:.6g}, {th:.6g}), turned {s.turn * dt:+g} deg")
    return out
