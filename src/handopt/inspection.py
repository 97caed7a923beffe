"""``handopt inspect``: one design, one object, one pose (one command), in full detail.

Family-agnostic: the design JSON names its family (or a family claims its keys), and
that family's :meth:`~handopt.families.base.Family.inspect` does the rest.
"""
from __future__ import annotations

import json
import os

from handopt.config import ConfigError, load_config_text
from handopt.families.base import Design, InputError
from handopt.families.registry import FAMILIES, UnknownFamily, get
from handopt.sweep.sampling import sample_designs
from handopt.units import UnitError, parse_angle, parse_length

__all__ = ["InspectError", "inspect_design", "parse_design", "load_shape", "default_config"]


class InspectError(ValueError):
    """Bad inspect input; the message is one line."""


def default_config():
    """The defaults: every resolution and constant as DESIGN.md gives it."""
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
    family = _family_of(raw)
    try:
        return family.parse_design(raw, cfg or default_config())
    except (ConfigError, InputError) as exc:
        raise InspectError(str(exc)) from None


def load_shape(key: str):
    """An object by built-in id or name, or from an object file; :class:`InspectError`."""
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
    cfg = cfg or default_config()
    shape = load_shape(object_key)
    try:
        q = (parse_length(pose[0]), parse_length(pose[1]), parse_angle(pose[2]))
    except UnitError as exc:
        raise InspectError(f"--pose: {exc}") from None
    head = {"design_id": design.design_id, "family": design.family, "topology": design.topology,
            "params": design.params, "object": shape.id, "pose": list(q)}
    try:
        return {**head, **get(design.family).inspect(design, shape, q, command_text, cfg)}
    except InputError as exc:
        raise InspectError(str(exc)) from None
