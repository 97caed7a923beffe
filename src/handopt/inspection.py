"""``handopt inspect``: one design, one object, one pose (one command), in full detail.

Family-agnostic: the design JSON names its family (or a family claims its keys), and
that family's :meth:`~handopt.families.base.Family.inspect` does the rest.
"""
from __future__ import annotations

import json
import math
import os
import re

from handopt.config import ConfigError, load_config_text
from handopt.families.base import Design, InputError
from handopt.families.registry import FAMILIES, UnknownFamily, get
from handopt.sweep.sampling import sample_designs
from handopt.units import UnitError, parse_angle, parse_length

__all__ = ["InspectError", "inspect_design", "parse_design", "parse_pose", "load_shape", "default_config"]

#: What only a design_id (or a prefix of one) looks like: hex digits.
_ID = re.compile(r"[0-9a-fA-F]+")
#: An object key naming a file rather than a built-in object.
_FILE_SUFFIXES = (".yaml", ".yml", ".json")


class InspectError(ValueError):
    """Bad inspect input; the message is one line."""


def default_config():
    """The defaults: every resolution and constant as docs/model.md gives it."""
    return load_config_text("families: {fractal: {}}\n", "<defaults>")


def _family_of(raw: dict):
    if "family" in raw:
        try:
            return get(str(raw["family"]))
        except UnknownFamily:
            raise InspectError(f"--design: family: expected {' or '.join(FAMILIES)}, got {raw['family']!r}") from None
    claimed = [f for f in FAMILIES.values() if f.claims(raw)]
    return claimed[0] if claimed else next(iter(FAMILIES.values()))


def parse_design(text: str, cfg=None) -> Design:
    """A design from inline JSON (an object), or by (a prefix of) its design_id (hex
    digits) among ``cfg``'s designs.

    Without ``cfg`` an inline design takes the default resolution and constants, and a
    design_id is refused (it belongs to some config's sample)."""
    text = text.strip()
    if _ID.fullmatch(text):
        if cfg is None:
            raise InspectError(f"--design {text!r}: a design_id needs the --config it came from "
                               f"(or give the design as inline JSON)")
        matches = [d for d in sample_designs(cfg) if d.design_id.startswith(text.lower())]
        if len(matches) != 1:
            raise InspectError(f"--design {text!r}: {'no' if not matches else 'several'} designs of the config "
                               f"match this id")
        return matches[0]
    try:
        raw = json.loads(text)
    except ValueError as exc:
        if not text.startswith("{"):
            raise InspectError(f"--design: expected a JSON object such as {{\"topology\": \"RR\", ...}} or a "
                               f"design_id (hex digits), got {_short(text)}") from None
        raise InspectError(f"--design: not valid JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise InspectError(f"--design: expected a JSON object such as {{\"topology\": \"RR\", ...}} or a "
                           f"design_id (hex digits), got a JSON {_json_kind(raw)}")
    family = _family_of(raw)
    try:
        return family.parse_design(raw, cfg or default_config())
    except (ConfigError, InputError) as exc:
        raise InspectError(str(exc)) from None


def _short(text: str) -> str:
    return repr(text if len(text) <= 40 else text[:37] + "...")


def _json_kind(v) -> str:
    return {list: "array", str: "string", bool: "boolean", type(None): "null"}.get(type(v), "number")


def parse_pose(pose, cfg=None, what: str = "--pose") -> tuple[tuple[float, float, float], list[str]]:
    """``(x, y, θ)`` in SI from three values (numbers or unit strings), and notes.

    x and y must lie in the config's ``resolution.pose_box`` (the poses its sweeps
    evaluate; ``cfg`` None: the default box); θ may be any finite angle, one outside
    [-π, π] being taken as the same orientation within it (with a note). Raises
    :class:`InspectError` (one line naming ``what`` and the allowed range)."""
    box = (cfg or default_config()).resolution.pose_box
    try:
        x, y, theta = parse_length(pose[0]), parse_length(pose[1]), parse_angle(pose[2])
    except (UnitError, OverflowError, ValueError, TypeError) as exc:
        raise InspectError(f"{what}: {exc}") from None
    for axis, v in (("x", x), ("y", y)):
        lo, hi = getattr(box, axis)
        tol = 1e-12 * max(1.0, abs(lo), abs(hi))
        if not (math.isfinite(v) and lo - tol <= v <= hi + tol):
            raise InspectError(f"{what}: {axis} = {v:g} m is outside the config's pose box: expected {axis} in "
                               f"[{lo:g}, {hi:g}] m (resolution.pose_box.{axis})")
    if not math.isfinite(theta):
        raise InspectError(f"{what}: expected a finite angle theta, got {theta!r}")
    theta, notes = wrap_angle(theta, f"{what}: theta")
    return (x, y, theta), notes


def wrap_angle(theta: float, what: str) -> tuple[float, list[str]]:
    """``theta`` (rad, finite) as the same orientation in [-π, π], and a note when it
    moved (a huge angle would overflow the pose grid's anchor)."""
    if abs(theta) <= math.pi:
        return theta, []
    wrapped = math.remainder(theta, 2 * math.pi)
    return wrapped, [f"{what} = {theta:g} rad is taken as {wrapped:.6g} rad, the same orientation in [-pi, pi]"]


def load_shape(key: str):
    """An object by built-in id or name, or from an object file; :class:`InspectError`."""
    from handopt.objects import ObjectFileError, builtin, load_object_file

    if os.path.exists(key):
        try:
            return load_object_file(key)
        except ObjectFileError as exc:
            raise InspectError(str(exc)) from None
    if key.lower().endswith(_FILE_SUFFIXES) or "/" in key or os.sep in key:
        raise InspectError(f"--object {key}: no such file (an object file, or a built-in id or name such as "
                           f"T3 or square-50)")
    try:
        return builtin(key)
    except KeyError as exc:
        raise InspectError(f"--object: {exc.args[0] if exc.args else key}") from None


def inspect_design(design_text: str, object_key: str, pose, command_text: str | None, cfg=None) -> dict:
    """Everything the model says about one (design, object, pose, command); JSON-able.

    Its ``notes`` list what was taken otherwise than given: a θ outside [-π, π], set
    points clamped into their joint's range, a command the design's family ignores."""
    design = parse_design(design_text, cfg)
    cfg = cfg or default_config()
    shape = load_shape(object_key)
    q, notes = parse_pose(pose, cfg)
    head = {"design_id": design.design_id, "family": design.family, "topology": design.topology,
            "params": design.params, "object": shape.id, "pose": list(q)}
    try:
        out = {**head, **get(design.family).inspect(design, shape, q, command_text, cfg)}
    except InputError as exc:
        raise InspectError(str(exc)) from None
    notes += list(out.pop("notes", None) or [])
    if command_text is not None and "command_used" not in out and out.get("valid", True) is not False:
        notes.append(f"--command is ignored for {design.family} designs (they take no command)")
    out["notes"] = notes
    return out
