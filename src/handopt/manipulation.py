"""``handopt simulate`` and ``handopt plan``: an object moved on a serial hand's energy maps.

Inputs are parsed as ``handopt inspect`` parses them (:mod:`handopt.inspection`); the
model is :mod:`handopt.families.serial.maps` (docs/model.md §11). Bad input raises
:class:`~handopt.inspection.InspectError` (exit 2); a goal no plan reaches raises
:class:`~handopt.families.serial.plan.NoPlan` (exit 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handopt.families.base import InputError
from handopt.families.registry import get
from handopt.families.serial.plan import NoPlan
from handopt.inspection import InspectError, default_config, load_shape, parse_design, parse_pose

__all__ = ["simulate_design", "plan_design", "plan_request", "PlanResult", "parse_rotation", "NoPlan"]


def _setup(design_text: str, object_key: str, cfg, what: str):
    from handopt.families.serial.design import design_from_params

    design = parse_design(design_text, cfg)
    cfg = cfg or default_config()
    fam = get(design.family)
    if not fam.energy_maps:
        raise InspectError(f"--design: {what} works on designs with energy maps (serial designs); this is a "
                           f"{design.family} design")
    shape = load_shape(object_key)
    st = fam.settings(cfg)
    return design, design_from_params(design.topology, design.params), shape, st, cfg


def _maps(design, sd, shape, st, extra=None):
    from handopt.families.serial.maps import design_maps

    maps = design_maps(sd, shape, st.resolution, st.constants, st.seed, design.design_id, st.constants.eps_move,
                       extra)
    if maps is None:
        raise InspectError(f"--design: design {design.design_id} ({design.topology}) has no admissible finger "
                           f"configuration")
    return maps


def _start(maps, q, what: str, notes: list) -> int:
    from handopt.families.serial.motion import nearest_pose

    flat, snapped = nearest_pose(maps.grid, q)
    if not np.allclose(snapped[:2], q[:2], atol=1e-9) or _angle_gap(maps.grid, snapped[2], q[2]) > 1e-9:
        notes.append(f"{what} ({_fmt(q)}) is not a grid pose: started from the nearest, ({_fmt(snapped)})")
    if not maps.field.feasible.ravel()[flat]:
        raise InspectError(f"{what}: the object at ({_fmt(snapped)}) overlaps the hand or its palm in every "
                           f"configuration (an infeasible pose); choose another start")
    return flat


def _angle_gap(grid, a: float, b: float) -> float:
    if not grid.period:
        return 0.0
    return abs(math.remainder(a - b, grid.period))


def _fmt(q) -> str:
    return f"{q[0]:.4g} m, {q[1]:.4g} m, {math.degrees(q[2]):.4g} deg"


def _pose_json(grid, flat: int, turn: int | None = None, theta0: float = 0.0) -> dict:
    from handopt.families.serial.motion import pose_of

    x, y, t = pose_of(grid, flat)
    out = {"x": x, "y": y, "theta": t}
    if turn is not None:
        out["theta_unwrapped"] = theta0 + turn * float(grid.steps[2]) if grid.period else t
    return out


def simulate_design(design_text: str, object_key: str, command_text: str | None, start, cfg=None) -> dict:
    """The quasi-static walk of the object from ``start`` (x, y, θ) under one command;
    JSON-able (docs/model.md §11)."""
    from handopt.families.serial.caging import escape_barrier
    from handopt.families.serial.fields import finger_model
    from handopt.families.serial.inspection import parse_command
    from handopt.families.serial.motion import endpoint_share

    design, sd, shape, st, cfg = _setup(design_text, object_key, cfg, "simulate")
    q, notes = parse_pose(start, cfg, "--from")
    fm = finger_model(sd, st.constants, st.resolution.joint_samples)
    if not fm.valid:
        raise InspectError(f"--design: design {design.design_id} has no admissible finger configuration")
    try:
        left, right, nodes = parse_command(command_text, fm, notes)
    except InputError as exc:
        raise InspectError(str(exc)) from None
    maps = _maps(design, sd, shape, st, np.array([nodes], np.int64))
    row = maps.commands.shape[0] - 1
    q0 = _start(maps, q, "--from", notes)
    w = maps.walk(row, q0)
    turns = np.cumsum(w.theta_steps)
    theta0 = float(maps.grid.thetas[q0 % maps.grid.shape[2]])
    path = [{**_pose_json(maps.grid, int(p), int(k), theta0), "energy": float(e)}
            for p, k, e in zip(w.poses, turns, w.energies)]
    E_c = maps.field.E[row]
    out = {"design_id": design.design_id, "topology": design.topology, "object": shape.id,
           "command_used": {"left": left, "right": right}, "from": list(q), "start": path[0],
           "outcome": "escaped" if w.escaped else "rest", "steps": len(path) - 1, "path": path}
    if w.escaped:
        out.update(rest_pose=None, energy_share=None, caged=False, grasp=None)
    else:
        B = float(escape_barrier(E_c[None], maps.field.feasible).ravel()[w.end])
        e = float(E_c.ravel()[w.end])
        out.update(rest_pose=path[-1], energy_share=endpoint_share(E_c, w.end),
                   caged=bool(B - e >= st.constants.eps_cage), cage_depth=B - e,
                   grasp="power" if bool(maps.power_of(np.array([w.end]))[0]) else "pinch")
    out["eps_move"] = maps.eps_move
    out["notes"] = notes
    return out


def parse_rotation(text) -> float:
    """A ``--rotate`` value in rad: a bare number is degrees, else any angle unit
    (``'1.57 rad'``, ``'90 deg'``). Raises :class:`InspectError`."""
    from handopt.units import UnitError, parse_angle

    if not isinstance(text, str):
        return float(text)
    t = text.strip()
    try:
        angle = math.radians(float(t))
    except ValueError:
        try:
            angle = parse_angle(t)
        except (UnitError, OverflowError, ValueError) as exc:
            raise InspectError(f"--rotate: {exc}") from None
    if not math.isfinite(angle):
        raise InspectError(f"--rotate: expected a finite angle, got {text!r}")
    return angle


@dataclass
class PlanResult:
    """A plan and what it was computed on: the maps, the start and goal grid poses (flat
    indices; goal None for a turn), the steps, and the JSON-able report."""

    maps: object
    start: int
    goal: int | None
    steps: list
    report: dict


def plan_request(design_text: str, object_key: str, start, to=None, rotate=None, cfg=None) -> PlanResult:
    """The fewest command switches from ``start`` to the pose ``to`` or by a turn of
    ``rotate`` (rad, or text as :func:`parse_rotation`). Raises :class:`InspectError`
    for bad input and :class:`NoPlan` when no plan exists."""
    from handopt.families.serial.motion import nearest_pose
    from handopt.families.serial.plan import plan_motion

    if (to is None) == (rotate is None):
        raise InspectError("give exactly one goal: --to X Y THETA or --rotate DEG")
    design, sd, shape, st, cfg = _setup(design_text, object_key, cfg, "plan")
    q, notes = parse_pose(start, cfg, "--from")
    if rotate is not None:
        rotate = parse_rotation(rotate)
        if shape.symmetry_order == 0:
            raise InspectError(f"--rotate: {shape.id} is a circle: turning it changes nothing (it has no "
                               f"orientation to plan for); give --to X Y THETA instead")
    qt = None
    if to is not None:
        qt, more = parse_pose(to, cfg, "--to")
        notes += more
    maps = _maps(design, sd, shape, st)
    q0 = _start(maps, q, "--from", notes)
    grid = maps.grid
    goal_flat = steps = None
    if qt is not None:
        goal_flat, snapped = nearest_pose(grid, qt)
        if not np.allclose(snapped[:2], qt[:2], atol=1e-9) or _angle_gap(grid, snapped[2], qt[2]) > 1e-9:
            notes.append(f"--to ({_fmt(qt)}) is not a grid pose: the goal is the nearest, ({_fmt(snapped)})")
        goal = {"pose": _pose_json(grid, goal_flat)}
    else:
        ht = float(grid.steps[2])
        steps = int(round(rotate / ht))
        if steps == 0:
            raise InspectError(f"--rotate {math.degrees(rotate):g} deg: expected at least one orientation step "
                               f"({math.degrees(ht):g} deg for {shape.id})")
        if abs(steps * ht - rotate) > 1e-9:
            notes.append(f"--rotate {math.degrees(rotate):g} deg is not a whole number of {math.degrees(ht):g} deg "
                         f"steps: planning for {math.degrees(steps * ht):g} deg")
        goal = {"rotate": steps * ht, "theta_steps": steps}
    plan = plan_motion(maps, q0, goal_pose=goal_flat, rotate_steps=steps)
    theta0 = float(grid.thetas[q0 % grid.shape[2]])
    g = maps.graph()
    out_steps = []
    for k, s in enumerate(plan):
        E_c = maps.field.E[s.command]
        out_steps.append({"step": k + 1, "command": maps.command_values(s.command), "command_index": s.command,
                          "rest_pose": _pose_json(grid, s.pose, s.turn, theta0),
                          "energy": float(E_c.ravel()[s.pose]),
                          "grasp": "power" if bool(g.power[s.state]) else "pinch"})
    report = {"design_id": design.design_id, "topology": design.topology, "object": shape.id, "from": list(q),
              "start": _pose_json(grid, q0, 0, theta0), "goal": goal, "switches": len(plan) - 1,
              "steps": out_steps, "notes": notes}
    return PlanResult(maps, q0, goal_flat, plan, report)


def plan_design(design_text: str, object_key: str, start, to=None, rotate=None, cfg=None) -> dict:
    """:func:`plan_request`'s JSON-able report."""
    return plan_request(design_text, object_key, start, to, rotate, cfg).report
