"""``handopt inspect``: one design, one object, one pose, one command, in full detail."""
from __future__ import annotations

import json
import os

import numpy as np

from handopt.config import SERIAL_TOPOLOGIES, ConfigError, load_config_text, read_fractal_design
from handopt.families.serial.ball import ball_radius
from handopt.sweep.sampling import Design, design_id, sample_designs, serial_design_from_params
from handopt.sweep.tasks import settings_from_config
from handopt.units import UnitError, parse_angle, parse_length

__all__ = ["InspectError", "inspect_design", "parse_design", "parse_command"]


class InspectError(ValueError):
    """Bad inspect input; the message is one line."""


def _default_config():
    """The defaults: every resolution and constant as DESIGN.md gives it."""
    return load_config_text("families: {fractal: {}}\n", "<defaults>")


def parse_design(text: str, cfg=None) -> Design:
    """A design from inline JSON, or by (a prefix of) its design_id among ``cfg``'s designs.

    Without ``cfg`` an inline design takes the default resolution and constants, and a
    design_id is refused (it belongs to some config's sample)."""
    text = text.strip()
    if not text.startswith("{"):
        if cfg is None:
            raise InspectError(f"--design {text!r}: a design_id needs the --config it came from "
                               f"(or give the design as inline JSON)")
        matches = [d for d in sample_designs(cfg) if d.design_id.startswith(text)]
        if len(matches) != 1:
            raise InspectError(f"--design {text!r}: {'no' if not matches else 'several'} designs of the config "
                               f"match this id")
        return matches[0]
    try:
        raw = json.loads(text)
    except ValueError as exc:
        raise InspectError(f"--design: not valid JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise InspectError("--design: expected a JSON object")
    cfg = cfg or _default_config()
    model = cfg.model_settings()
    if raw.get("family", "serial") not in ("serial", "fractal"):
        raise InspectError(f"--design: family: expected serial or fractal, got {raw['family']!r}")
    if raw.get("family", "serial") == "fractal" or "n" in raw:
        from handopt.sweep.sampling import FRACTAL_PARAM_COLUMNS

        defaults = cfg.families.fractal or _default_config().families.fractal
        try:
            given = read_fractal_design(raw)
        except ConfigError as exc:
            raise InspectError(str(exc)) from None
        params = {c: given.get(c, float(getattr(defaults, c).discrete()[0])) for c in FRACTAL_PARAM_COLUMNS}
        model.update(family="fractal", opening_max=round(defaults.opening_max, 6), contact=defaults.contact)
        topo = f"n{int(params['n'])}"
        return Design(design_id("fractal", topo, params, model), "fractal", topo, params)
    topo = str(raw.get("topology", ""))
    unknown = set(raw) - {"family", "topology", "palm", "d", "phi", "d_1", "d_2", "d_3", "phi_1", "phi_2", "phi_3"}
    if unknown:
        raise InspectError(f"--design: unknown key(s) {', '.join(sorted(unknown))}")
    if topo not in SERIAL_TOPOLOGIES:  # before the counts of d and φ, which follow from it
        raise InspectError(f"--design: {'no topology' if not topo else f'unknown topology {topo!r}'}; "
                           f"expected one of {', '.join(SERIAL_TOPOLOGIES)}")
    k = len(topo)
    params = {"palm": raw.get("palm", 0.08)}
    for name in ("d", "phi"):
        vals = raw.get(name, [raw.get(f"{name}_{j + 1}") for j in range(k)])
        if not isinstance(vals, list) or len(vals) != k or any(v is None for v in vals):
            raise InspectError(f"--design: {name} needs {k} values for topology {topo!r}")
        for j, v in enumerate(vals):
            params[f"{name}_{j + 1}"] = v
    try:
        params = {key: (parse_angle(v) if key.startswith("phi") else parse_length(v)) for key, v in params.items()}
        serial_design_from_params(topo, params)  # validates
    except (ValueError, UnitError) as exc:
        raise InspectError(f"--design: {exc}") from None
    model["family"] = "serial"
    return Design(design_id("serial", topo, params, model), "serial", topo, params)


def parse_command(text: str | None, fm) -> tuple[list, list, tuple]:
    """Joint set points snapped to the finger's grid.

    ``text`` is ``{"left": [...], "right": [...]}`` (SI), or ``closed`` / ``open`` (every
    joint at its closing / opening end), or None for closed. Returns ``(left values,
    right values, (left node, right node))``.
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
            raise InspectError(f'--command: expected {{"left": [...], "right": [...]}}, "open" or "closed" ({exc})') from None
        if len(left) != k or len(right) != k:
            raise InspectError(f"--command: this topology needs {k} set points per finger")
    snap = [g.snap(left), g.snap(right)]
    used = [[float(g.values[j][i]) for j, i in enumerate(s)] for s in snap]
    nodes = tuple(int(np.ravel_multi_index(s, g.shape)) for s in snap)
    return used[0], used[1], nodes


def _shape(key: str):
    from handopt.objects import ObjectFileError, builtin, load_object_file

    if os.path.exists(key):
        try:
            return load_object_file(key)
        except ObjectFileError as exc:
            raise InspectError(str(exc)) from None
    try:
        return builtin(key)
    except KeyError as exc:
        raise InspectError(f"--object: {exc.args[0] if exc.args else key}") from None


def inspect_design(design_text: str, object_key: str, pose, command_text: str | None, cfg=None) -> dict:
    """Everything the model says about one (design, object, pose, command); JSON-able."""
    design = parse_design(design_text, cfg)
    cfg = cfg or _default_config()
    shape = _shape(object_key)
    try:
        q = (parse_length(pose[0]), parse_length(pose[1]), parse_angle(pose[2]))
    except UnitError as exc:
        raise InspectError(f"--pose: {exc}") from None
    st = settings_from_config(cfg)
    head = {"design_id": design.design_id, "family": design.family, "topology": design.topology,
            "params": design.params, "object": shape.id, "pose": list(q)}
    if design.family == "fractal":
        from handopt.families.fractal.evaluate import inspect_fractal
        from handopt.sweep.tasks import _fractal_spec

        return {**head, **inspect_fractal(_fractal_spec(design.params, st), shape, q)}
    return {**head, **_inspect_serial(design, shape, q, command_text, st)}


def _inspect_serial(design: Design, shape, q, command_text, st) -> dict:
    from handopt.families.serial.evaluate import field_for
    from handopt.families.serial.grids import command_seed, pose_grid, sample_commands
    from handopt.families.serial.fields import finger_model, settle

    sd = serial_design_from_params(design.topology, design.params)
    res, const = st.resolution, st.constants
    fm = finger_model(sd, const, res.joint_samples)
    if not fm.valid:
        return {"valid": False, "error": "no admissible finger configuration"}
    if command_text is None:
        raise InspectError("--command is required for serial designs")
    used_l, used_r, nodes = parse_command(command_text, fm)
    used = [used_l, used_r]
    sampled = sample_commands(fm.grid.is_prismatic, res.joint_samples, res.commands, res.symmetric_fraction,
                              command_seed(st.seed, design.design_id))
    cmds = np.vstack([sampled, [nodes]])
    grid = pose_grid(res, shape.symmetry_order, anchor=q)
    ev = field_for(sd, shape, res, const, st.seed, design.design_id, grid=grid, commands=cmds)
    i = int(np.argmin(np.abs(grid.xs - q[0])))
    j = int(np.argmin(np.abs(grid.ys - q[1])))
    t = int(np.argmin(np.abs(grid.thetas - q[2])))
    fingers = {}
    for side, c, right_side in (("left", used[0], False), ("right", used[1], True)):
        th, e = settle(fm, shape, q, c, const, res.boundary_iterations, right_side)
        fingers[side] = {"theta": None if th is None else th.tolist(), "energy": e}
    feas = bool(ev.field.feasible[i, j, t])
    W = ev.W[:, i, j, t]
    caged = ev.caged[:, i, j, t]
    E = float(ev.field.E[-1, i, j, t])
    B = float(ev.B[-1, i, j, t])
    return {
        "valid": True,
        "command_used": {"left": used[0], "right": used[1]},
        "fingers": fingers,
        "energy": E,
        "wrench": None if np.isnan(W[-1]).any() else W[-1].tolist(),
        "wrench_axes": ["fx", "fy"] if shape.symmetry_order == 0 else ["fx", "fy", "tau/L"],
        "feasible": feas,
        "caged": bool(caged[-1]),
        "escape_barrier": B,
        "cage_depth": (B - E) if feas else None,
        "cageable": bool(caged[:-1].any()),
        "radius": ball_radius(W[:-1]) if feas else 0.0,
        "radius_caged": ball_radius(W[:-1][caged[:-1]]) if feas and caged[:-1].any() else 0.0,
        "n_commands": int(len(sampled)),
        "grid_steps": list(grid.steps),
    }
