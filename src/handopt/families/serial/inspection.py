"""One serial design in full detail: ``handopt inspect`` and the design figures.

Everything at one pose and one command: both fingers' settled configurations, the hand's
energy, exact wrench and cage status, and the pose's ball radius over every command pair
(the Minkowski sum of the fingers' wrench sets, docs/model.md §6). Energies, wrenches and
radii are those of the pose itself; the cage status comes from the pose grid shifted to
put the pose on a node.
"""
from __future__ import annotations

import json
import math

import numpy as np

from handopt.config.models import SERIAL_TOPOLOGIES
from handopt.families.base import Design, InputError, design_id
from handopt.families.serial.ball import ball_radius
from handopt.families.serial.design import design_from_params
from handopt.units import UnitError

__all__ = ["parse_serial_design", "parse_command", "inspect_serial"]

_KEYS = {"family", "topology", "palm", "d", "phi", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3"}


def parse_serial_design(raw: dict, cfg) -> Design:
    """A serial design from ``{"topology": ..., "palm": ..., "d": [...], "phi": [...]}``
    (SI numbers or unit strings; ``d_1``… and ``phi_1``… instead of the lists), with
    ``cfg``'s resolution and constants in its id. Raises :class:`~handopt.families.base.InputError`."""
    topo = str(raw.get("topology", ""))
    unknown = set(raw) - _KEYS
    if unknown:
        raise InputError(f"--design: unknown key(s) {', '.join(sorted(unknown))}")
    if topo not in SERIAL_TOPOLOGIES:  # before the counts of d and φ, which follow from it
        raise InputError(f"--design: {'no topology' if not topo else f'unknown topology {topo!r}'}; "
                         f"expected one of {', '.join(SERIAL_TOPOLOGIES)}")
    k = len(topo)
    params = {"palm": raw.get("palm", 0.08)}
    for name in ("d", "phi"):
        vals = raw.get(name, [raw.get(f"{name}_{j + 1}") for j in range(k)])
        if not isinstance(vals, list) or len(vals) != k or any(v is None for v in vals):
            raise InputError(f"--design: {name} needs {k} values for topology {topo!r}")
        for j, v in enumerate(vals):
            params[f"{name}_{j + 1}"] = v
    params = _bounded(params)
    try:
        design_from_params(topo, params)  # validates
    except (ValueError, UnitError) as exc:
        raise InputError(f"--design: {exc}") from None
    model = cfg.model_settings()
    model["family"] = "serial"
    return Design(design_id("serial", topo, params, model), "serial", topo, params)


def _bounded(params: dict) -> dict:
    """SI values of a serial design's parameters, within the bounds a config's serial
    family has (lengths in (0, 1] m, angles in [-180, 180] deg); InputError names the key."""
    from handopt.config import ConfigError, read_serial_params

    try:
        return read_serial_params(params, "--design")
    except ConfigError as exc:
        raise InputError(str(exc)) from None


def parse_command(text: str | None, fm, notes: list | None = None) -> tuple[list, list, tuple]:
    """Joint set points snapped to the finger's grid.

    ``text`` is ``{"left": [...], "right": [...]}`` (SI), or ``closed`` / ``open`` (every
    joint at its closing / opening end), or None for closed. Returns ``(left values,
    right values, (left node, right node))``. A set point outside its joint's range is
    clamped to the range's end, with a line appended to ``notes`` (when given). Raises
    :class:`~handopt.families.base.InputError`.
    """
    g = fm.grid
    k = len(g.shape)
    word = (text or "closed").strip().lower()
    if word in ("closed", "open"):
        left = right = (g.closed if word == "closed" else g.nominal_open).tolist()
    else:
        try:
            cmd = json.loads(text)
            left, right = [float(x) for x in cmd["left"]], [float(x) for x in cmd["right"]]
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f'--command: expected {{"left": [...], "right": [...]}}, "open" or "closed" '
                             f'({exc})') from None
        if len(left) != k or len(right) != k:
            raise InputError(f"--command: this topology needs {k} set points per finger")
        for side, vals in (("left", left), ("right", right)):
            for j, v in enumerate(vals):
                lo, hi = float(np.min(g.values[j])), float(np.max(g.values[j]))
                unit = "m" if g.is_prismatic[j] else "rad"
                if not math.isfinite(v):
                    raise InputError(f"--command: {side}[{j}]: expected a finite set point in [{lo:.6g}, {hi:.6g}] "
                                     f"{unit}, got {v!r}")
                tol = 1e-3 * (hi - lo)  # far below a grid step: -1.5708 for -pi/2 is no clamp worth a note
                if notes is not None and not lo - tol <= v <= hi + tol:
                    end = lo if v < lo else hi
                    notes.append(f"--command: {side}[{j}] = {v:.6g} {unit} is outside the joint's range "
                                 f"[{lo:.7g}, {hi:.7g}] {unit}; clamped to {end:.7g} {unit}")
    snap = [g.snap(left), g.snap(right)]
    used = [[float(g.values[j][i]) for j, i in enumerate(s)] for s in snap]
    nodes = tuple(int(np.ravel_multi_index(s, g.shape)) for s in snap)
    return used[0], used[1], nodes


def inspect_serial(design: Design, shape, q, command_text: str | None, st) -> dict:
    """The model at one (design, object, pose ``q``, command); JSON-able.

    ``st`` is the family's :class:`~handopt.families.serial.family.SerialSettings`.
    Raises InputError for a missing or malformed command.
    """
    from handopt.families.serial.evaluate import field_for
    from handopt.families.serial.fields import finger_model, settle
    from handopt.families.serial.gradients import finger_gradients, wrenches
    from handopt.families.serial.grids import design_commands, pose_grid
    from handopt.families.serial.minkowski import minkowski_radius
    from handopt.families.serial.wrench import pair_wrenches

    sd = design_from_params(design.topology, design.params)
    res, const = st.resolution, st.constants
    fm = finger_model(sd, const, res.joint_samples)
    if not fm.valid:
        return {"valid": False, "error": "no admissible finger configuration"}
    if command_text is None:
        raise InputError("--command is required for serial designs")
    notes: list[str] = []
    used_l, used_r, nodes = parse_command(command_text, fm, notes)
    used = [used_l, used_r]
    sampled = design_commands(fm, res, st.seed, design.design_id)
    cmds = np.vstack([sampled, [nodes]])
    grid = pose_grid(res, shape.symmetry_order, anchor=q)
    ev = field_for(sd, shape, res, const, st.seed, design.design_id, grid=grid, commands=cmds)
    i = int(np.argmin(np.abs(grid.xs - q[0])))
    j = int(np.argmin(np.abs(grid.ys - q[1])))
    t = grid.theta_index(q[2])
    fingers = {}
    for side, c, right_side in (("left", used[0], False), ("right", used[1], True)):
        th, e = settle(fm, shape, q, c, const, res.boundary_iterations, right_side)
        fingers[side] = {"theta": None if th is None else th.tolist(), "energy": e}
    feas = bool(ev.field.feasible[i, j, t])
    caged = ev.caged[:, i, j, t]
    E = float(ev.field.E[-1, i, j, t])
    B = float(ev.B[-1, i, j, t])
    # at q itself (not the grid node): the exact wrench of the command, and the wrench set
    # of every node pair
    pose = np.asarray(q, dtype=float)[None]
    W = pair_wrenches(fm, shape, pose, cmds, const, res.boundary_iterations)[:, 0]
    two_d = shape.symmetry_order == 0
    sets = [finger_gradients(fm, shape, pose, const, res.boundary_iterations, r) for r in (False, True)]
    radius = minkowski_radius(*(wrenches(g.at(0), float(shape.L), two_d) for g in sets)) if feas else 0.0
    return {
        "valid": True,
        "command_used": {"left": used[0], "right": used[1]},
        "fingers": fingers,
        "energy": E,
        "wrench": None if not feas or np.isnan(W[-1]).any() else W[-1].tolist(),
        "wrench_axes": ["fx", "fy"] if two_d else ["fx", "fy", "tau/L"],
        "feasible": feas,
        "caged": bool(caged[-1]),
        "escape_barrier": B,
        "cage_depth": (B - E) if feas else None,
        "cageable": bool(caged[:-1].any()),
        "radius": radius,
        "radius_caged": ball_radius(W[:-1][caged[:-1]]) if feas and caged[:-1].any() else 0.0,
        "wrench_set_sizes": {"left": int(len(sets[0].at(0))), "right": int(len(sets[1].at(0)))},
        "n_commands": int(len(sampled)),
        "grid_steps": list(grid.steps),
        "notes": notes,
    }
