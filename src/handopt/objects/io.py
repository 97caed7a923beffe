"""Object files (YAML) and plain-dict descriptions → :class:`Shape`.

File format (lengths: numbers in metres or strings like ``"25 mm"``; angles: radians or
``"15 deg"``)::

    id: pear            # optional; default = file stem
    name: pear-2circ    # optional; default = id
    shapes:             # a union; a single-shape file may put the shape keys at top level
      - {type: circle, radius: 20 mm, center: [0 mm, 0 mm]}
      - {type: ellipse, axes: [70 mm, 40 mm], center: [0, 0], angle: 0 deg}  # FULL axes
      - {type: rectangle, size: [70 mm, 35 mm], center: [0, 0], angle: 0 deg}
      - {type: regular_polygon, sides: 6, circumradius: 25 mm, center: [0, 0], angle: 0}
      - {type: stadium, length: 80 mm, width: 30 mm, center: [0, 0], angle: 0 deg}
      - {type: polygon, vertices: [[0, 0], [60 mm, 0], [0, 60 mm]]}   # CCW

Every error is an :class:`ObjectFileError` whose ``str`` is one line
``"<file>:<line>: <key>: <what was expected, what was found>"``.
"""
from __future__ import annotations

import math
import os

import numpy as np

import handopt.objects.primitives as pr
from handopt.objects.shapes import Shape, shape_from_canonical
from handopt.units import UnitError, parse_angle, parse_length
from handopt.yamlio import Located, YamlError, load_yaml

__all__ = ["ObjectFileError", "load_object_file", "parse_object", "shape_from_dict",
           "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 64 * 1024

_KEYS = {
    "circle": {"radius", "center"},
    "ellipse": {"axes", "center", "angle"},
    "rectangle": {"size", "center", "angle"},
    "regular_polygon": {"sides", "circumradius", "center", "angle"},
    "stadium": {"length", "width", "center", "angle"},
    "polygon": {"vertices"},
}
_REQUIRED = {"circle": ("radius",), "ellipse": ("axes",), "rectangle": ("size",),
             "regular_polygon": ("sides", "circumradius"), "stadium": ("length", "width"),
             "polygon": ("vertices",)}


class ObjectFileError(ValueError):
    """Invalid object file; ``str()`` is ``"<file>:<line>: <key>: <problem>"``."""


def _keystr(keys) -> str:
    out = ""
    for k in keys:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "(top level)"


class _Ctx:
    def __init__(self, loc: Located):
        self.loc = loc

    def fail(self, keys, msg):
        raise ObjectFileError(f"{self.loc.path}:{self.loc.line_of(keys)}: {_keystr(keys)}: {msg}")

    def length(self, keys, v, positive=False):
        try:
            x = parse_length(v)
        except UnitError as exc:
            self.fail(keys, str(exc))
        if positive and x <= 0:
            self.fail(keys, f"expected a positive length, got {v!r}")
        if abs(x) > pr.MAX_SIZE:
            self.fail(keys, f"expected at most {pr.MAX_SIZE:g} m, got {v!r} = {x:g} m "
                            "(bare numbers are metres; write e.g. '25 mm')")
        return x

    def angle(self, keys, v):
        try:
            return parse_angle(v)
        except UnitError as exc:
            self.fail(keys, str(exc))

    def pair(self, keys, v, positive=False):
        if not isinstance(v, list) or len(v) != 2:
            self.fail(keys, f"expected a list of two lengths like [10 mm, 20 mm], got {v!r}")
        return np.array([self.length(keys + (i,), x, positive) for i, x in enumerate(v)])


def _rot(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _primitive(ctx: _Ctx, keys, d, out):
    if not isinstance(d, dict):
        ctx.fail(keys, f"expected a mapping with a 'type' key, got {type(d).__name__}")
    t = d.get("type")
    if t is None:
        ctx.fail(keys, f"expected a 'type' key (one of {', '.join(_KEYS)}), found none")
    if t not in _KEYS:
        ctx.fail(keys + ("type",), f"expected one of {', '.join(_KEYS)}, got {t!r}")
    for k in d:
        if k != "type" and k not in _KEYS[t]:
            ctx.fail(keys + (k,), f"unknown key for a {t} (expected: "
                                  f"{', '.join(sorted(_KEYS[t]))})")
    for k in _REQUIRED[t]:
        if k not in d:
            ctx.fail(keys, f"a {t} needs '{k}', found none")
    center = ctx.pair(keys + ("center",), d["center"]) if "center" in d else np.zeros(2)
    angle = ctx.angle(keys + ("angle",), d["angle"]) if "angle" in d else 0.0
    if t == "circle":
        out["circles"].append([*center, ctx.length(keys + ("radius",), d["radius"], True)])
    elif t == "ellipse":
        ax = ctx.pair(keys + ("axes",), d["axes"], True)
        out["ellipses"].append([*center, ax[0] / 2, ax[1] / 2, angle])
    elif t == "rectangle":
        w, h = ctx.pair(keys + ("size",), d["size"], True)
        V = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        out["polygons"].append((V @ _rot(angle).T + center, keys))
    elif t == "regular_polygon":
        n = d["sides"]
        if isinstance(n, bool) or not isinstance(n, int) or not 3 <= n <= 1000:
            ctx.fail(keys + ("sides",), f"expected an integer from 3 to 1000, got {n!r}")
        R = ctx.length(keys + ("circumradius",), d["circumradius"], True)
        a = angle + 2 * np.pi * np.arange(n) / n
        out["polygons"].append((center + R * np.stack([np.cos(a), np.sin(a)], 1), keys))
    elif t == "stadium":
        length = ctx.length(keys + ("length",), d["length"], True)
        width = ctx.length(keys + ("width",), d["width"], True)
        if length < width:
            ctx.fail(keys + ("length",), f"expected length ≥ width ({width:g} m), got {length:g} m")
        u = (length - width) / 2 * np.array([math.cos(angle), math.sin(angle)])
        out["capsules"].append([*(center - u), *(center + u), width / 2])
    else:
        vk = keys + ("vertices",)
        vs = d["vertices"]
        if not isinstance(vs, list):
            ctx.fail(vk, f"expected a list of [x, y] vertices, got {type(vs).__name__}")
        V = np.array([ctx.pair(vk + (i,), v) for i, v in enumerate(vs)]).reshape(-1, 2)
        try:
            pr.validate_polygon(V)
        except ValueError as exc:
            ctx.fail(vk, str(exc))
        out["polygons"].append((V, keys))


def parse_object(loc: Located, default_id: str = "object") -> Shape:
    """Build a :class:`Shape` from parsed YAML ``loc.data`` (errors name ``loc.path``)."""
    ctx = _Ctx(loc)
    d = loc.data
    if not isinstance(d, dict):
        ctx.fail((), f"expected a mapping with 'shapes' or 'type', got {type(d).__name__}")
    if "shapes" in d and "type" in d:
        ctx.fail(("type",), "expected either 'shapes' (a union) or top-level shape keys, got both")
    out = {"circles": [], "ellipses": [], "capsules": [], "polygons": []}
    if "shapes" in d:
        for k in d:
            if k not in ("id", "name", "shapes"):
                ctx.fail((k,), "unknown key (expected: id, name, shapes)")
        items = d["shapes"]
        if not isinstance(items, list) or not items:
            ctx.fail(("shapes",), f"expected a non-empty list of shapes, got {items!r}")
        for i, item in enumerate(items):
            _primitive(ctx, ("shapes", i), item, out)
    elif "type" in d:
        _primitive(ctx, (), {k: v for k, v in d.items() if k not in ("id", "name")}, out)
    else:
        ctx.fail((), "expected a 'shapes' list or a top-level 'type', found neither")
    ids = {}
    for k, default in (("id", default_id), ("name", None)):
        v = d.get(k, default if default is not None else ids["id"])
        if isinstance(v, bool) or not isinstance(v, (str, int)) or not str(v).strip():
            ctx.fail((k,), f"expected a non-empty string, got {v!r}")
        ids[k] = str(v).strip()
    try:
        return Shape.union(ids["id"], ids["name"], circles=out["circles"],
                           ellipses=out["ellipses"], capsules=out["capsules"],
                           polygons=[V for V, _ in out["polygons"]])
    except ValueError as exc:
        ctx.fail(("shapes",) if "shapes" in d else ("type",), str(exc))


def load_object_file(path) -> Shape:
    """Load a YAML object file (at most 64 KiB) as a re-centred :class:`Shape`.

    Raises
    ------
    ObjectFileError
        One line ``"<file>:<line>: <key>: <problem>"`` for any unreadable, malformed or
        invalid file.
    """
    path = os.fspath(path)
    try:
        loc = load_yaml(path, max_bytes=MAX_FILE_BYTES)
    except YamlError as exc:
        msg = str(exc)
        # yamlio messages are "<path>:<line>: reason" or "<path>: reason"; keep one format
        rest = msg[len(path) + 1:] if msg.startswith(path + ":") else msg
        head, _, reason = rest.strip().partition(": ")
        if head.isdigit():
            raise ObjectFileError(f"{path}:{head}: (file): {reason}") from None
        raise ObjectFileError(f"{path}:1: (file): {rest.strip()}") from None
    stem = os.path.splitext(os.path.basename(path))[0]
    return parse_object(loc, default_id=stem)


def shape_from_dict(d: dict) -> Shape:
    """Inverse of :meth:`Shape.to_dict` (coordinates kept exactly, no re-centring).

    A dict in the object-file format (with ``shapes`` or ``type``) is also accepted and
    built like a file (re-centred).
    """
    if not isinstance(d, dict):
        raise ValueError(f"expected a dict, got {type(d).__name__}")
    if "shapes" in d or "type" in d:
        return parse_object(Located(data=d, path="<dict>"), default_id=str(d.get("id", "object")))
    if "id" not in d:
        raise ValueError("shape dict needs an 'id'")
    return shape_from_canonical(d)
