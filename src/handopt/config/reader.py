"""Reading a config: the validating walk over the parsed YAML, with file:line errors.

The walk knows each key's line, its unit kind and its bounds, so every problem raises
:class:`~handopt.config.models.ConfigError` with one line
``"<file>:<line>: <dotted.key>: expected <...>, got <...>"``; the models of
:mod:`handopt.config.models` then hold the result. The checks of single values
(scalars, integers, choices, parameter specs) are in :mod:`handopt.config.value_reader`.
"""
from __future__ import annotations

import hashlib
import math
import os

import yaml
from pydantic import ValidationError

from handopt.config.models import (
    DEG,
    MAX_COUNT,
    SERIAL_TOPOLOGIES,
    Box,
    Config,
    ConfigError,
    Constants,
    Families,
    FractalFamily,
    ObjectRef,
    Resolution,
    SerialFamily,
    _canon,
)
from handopt.config.quantities import _ANG, _FRACTAL_PARAMS, _LEN, _POS, _Q, _SERIAL_PARAMS
from handopt.config.value_reader import (
    _MAX_LIST,
    _MISSING,
    _got,
    _short,
    _ValueReader,
    read_fractal_design,
    read_serial_params,
)
from handopt.yamlio import DEFAULT_MAX_BYTES, Located, YamlError, load_yaml
from handopt.yamlio import dotted as _dotted

__all__ = ["load_config", "load_config_text", "read_fractal_design", "read_serial_params"]

_MAX_NODES = 200_000        # YAML alias expansion budget (a "billion laughs" guard)


# --------------------------------------------------------------------------- the walk
class _Reader(_ValueReader):
    """Validates raw YAML data against the schema, block by block, failing with file,
    line and key."""

    def resolution(self, raw, path) -> Resolution:
        box = lambda v, p: self.box(v, p)  # noqa: E731
        specs = {
            "joint_samples": lambda v, p: self.integer(v, p, 2, 64),
            "pose_step": lambda v, p: self.scalar(v, p, _Q("length", 1e-3, 0.05)),
            "angle_step": lambda v, p: self.scalar(v, p, _Q("angle", 0, 2 * math.pi, True)),
            "pose_box": box, "test_box": box,
            "commands": lambda v, p: self.integer(v, p, 1, 65536),
            "symmetric_fraction": lambda v, p: self.scalar(v, p, _Q("number", 0, 1)),
            "boundary_iterations": lambda v, p: self.integer(v, p, 1, 60),
            "fractal_angle_step": lambda v, p: self.scalar(
                v, p, _Q("angle", 0, 2 * math.pi, True)),
            "fractal_offsets": self.offsets,
            "wrench_sets": lambda v, p: self.choice(v, p, ("all", "cageable")),
            "manipulation": self.boolean,
        }
        raw = self.mapping(raw, path, tuple(specs))
        res = Resolution(**self.fields(raw, path, specs))
        for axis in ("x", "y"):
            (plo, phi), (tlo, thi) = getattr(res.pose_box, axis), getattr(res.test_box, axis)
            margin = res.pose_step * (1 - 1e-9)
            if tlo - plo < margin or phi - thi < margin:
                self.fail(path + ("test_box", axis),
                          f"expected a range inside pose_box {axis} [{plo:g}, {phi:g}] m with "
                          f"at least one pose_step ({res.pose_step:g} m) of margin on each "
                          f"side, got [{tlo:g}, {thi:g}]")
        return res

    def box(self, raw, path) -> Box:
        raw = self.mapping(raw, path, ("x", "y"))
        default = Resolution.model_fields[path[-1]].default
        return Box(**{a: self.pair(raw[a], path + (a,), _POS) if a in raw
                      else getattr(default, a) for a in ("x", "y")})

    def offsets(self, raw, path) -> tuple[float, ...]:
        if not isinstance(raw, list) or not 1 <= len(raw) <= _MAX_LIST:
            self.expect(path, "a non-empty list of lengths (offsets across the closing axis)",
                        raw)
        xs = [self.scalar(v, path + (i,), _POS) for i, v in enumerate(raw)]
        for i, x in enumerate(xs):
            if x in xs[:i]:
                self.expect(path + (i,), "distinct offsets", raw[i])
        return tuple(xs)

    def constants(self, raw, path) -> Constants:
        num = lambda lo, hi, units=(), lo_open=True: (  # noqa: E731
            lambda v, p: self.scalar(v, p, _Q("number", lo, hi, lo_open, units=units)))
        ang = lambda v, p: self.scalar(v, p, _ANG)  # noqa: E731
        length = lambda v, p: self.scalar(v, p, _LEN)  # noqa: E731
        specs = {"r_link": length, "stroke": length, "theta_min": ang, "theta_max": ang,
                 "torque": num(0, 1e4, (("Nm", 1.0),)), "force": num(0, 1e5, (("N", 1.0),)),
                 "transmission": num(0, 1e4),
                 "eps_cage": num(0, 1e3, (("J", 1.0), ("mJ", 1e-3)), lo_open=False),
                 "eps_move": num(0, 1e3, (("J", 1.0), ("mJ", 1e-3)), lo_open=False)}
        raw = self.mapping(raw, path, tuple(specs))
        out = Constants(**self.fields(raw, path, specs))
        if not out.theta_min < out.theta_max:
            self.fail(path + ("theta_max" if "theta_max" in raw else "theta_min",),
                      f"expected theta_min < theta_max, got theta_min = "
                      f"{out.theta_min / DEG:g} deg and theta_max = {out.theta_max / DEG:g} deg")
        return out

    def family(self, raw, path, cls, params: dict, extra: dict, topologies: int):
        raw = self.mapping(raw, path, tuple(extra) + ("sampler", "count") + tuple(params))
        default = cls.model_fields["sampler"].default
        sampler = self.choice(raw.get("sampler", default), path + ("sampler",),
                              ("sobol", "grid"))
        kw = self.fields(raw, path, extra)
        n_top = len(kw.get("topologies", ())) or topologies
        if sampler == "sobol":
            floor = n_top if cls is SerialFamily else 1
            note = f" (at least the {n_top} topologies)" if cls is SerialFamily else ""
            if "count" not in raw:
                note += "; count is required with sampler: sobol"
            self.integer(raw.get("count", _MISSING), path + ("count",), floor, MAX_COUNT, note)
        elif "count" in raw:
            self.expect(path + ("count",), "no count with sampler: grid (the grid's size "
                                           "is the count)", raw["count"])
        kw.update(sampler=sampler, count=raw.get("count"))
        for key, q in params.items():
            if key in raw:
                kw[key] = spec = self.param(raw[key], path + (key,), q)
                at = path + (key, "range")
            else:
                spec, at = cls.model_fields[key].default, path
            if spec is not None and spec.kind == "range" and sampler != "sobol":
                self.fail(at, f"range needs sampler: sobol, got sampler: {sampler}"
                              + ("" if key in raw else f" (the default of {key} is a range;"
                                                       " give values or linspace)"))
        fam = cls(**kw)
        if fam.design_count() > MAX_COUNT:
            how = ("the product of every parameter's value count" if sampler == "grid" else
                   "count" + (" times the palm widths" if cls is SerialFamily and fam.palm.kind != "range" else ""))
            self.fail(path, f"expected at most {MAX_COUNT:,} designs, got {fam.design_count():,} ({how}); "
                            + ("give fewer values or sampler: sobol with a count" if sampler == "grid" else
                               "give a smaller count or fewer palm widths"))
        return fam

    def topologies(self, raw, path) -> tuple[str, ...]:
        if raw == "all":
            return SERIAL_TOPOLOGIES
        if not isinstance(raw, list) or not raw:
            self.expect(path, "'all' or a non-empty list of topologies such as [RR, RRR]", raw)
        for i, t in enumerate(raw):
            if not isinstance(t, str) or t not in SERIAL_TOPOLOGIES:
                self.expect(path + (i,), "a topology of 1 to 3 joints, each R or P (one of: "
                                         + ", ".join(SERIAL_TOPOLOGIES) + ")", t)
            if t in raw[:i]:
                self.expect(path + (i,), "each topology once", t)
        return tuple(t for t in SERIAL_TOPOLOGIES if t in raw)

    def families(self, raw, path) -> Families:
        raw = self.mapping(raw, path, ("serial", "fractal"))
        kw = {}
        if "serial" in raw:  # "serial:" with nothing under it: the defaults
            params = dict(_SERIAL_PARAMS)
            extra = {"topologies": self.topologies,
                     "allocation": lambda v, p: self.choice(v, p, ("proportional", "equal"))}
            kw["serial"] = self.family(raw["serial"], path + ("serial",), SerialFamily,
                                       params, extra, len(SERIAL_TOPOLOGIES))
        if "fractal" in raw:
            params = dict(_FRACTAL_PARAMS)
            extra = {"opening_max": lambda v, p: self.scalar(v, p, _LEN),
                     "contact": lambda v, p: self.choice(v, p, ("hertz", "linear"))}
            kw["fractal"] = self.family(raw["fractal"], path + ("fractal",), FractalFamily,
                                        params, extra, 1)
        if not kw:
            self.expect(path, "at least one family (serial and/or fractal)", raw)
        return Families(**kw)

    def objects(self, raw, path) -> tuple[ObjectRef, ...]:
        ids, names = _builtin_table()
        what = (f"a built-in object id ({', '.join(ids)}), a built-in name "
                f"({', '.join(names)}) or {{file: path}}")
        if not isinstance(raw, list) or not raw:
            self.expect(path, "a non-empty list of objects, each " + what, raw)
        lookup = {i.lower(): i for i in ids} | {n.lower(): i for n, i in names.items()}
        refs, seen = [], {}
        for i, item in enumerate(raw):
            p = path + (i,)
            if isinstance(item, str) and item.lower() in lookup:  # as lenient as builtin()
                ref = ObjectRef(key=lookup[item.lower()])
            elif isinstance(item, dict):
                ref = self.object_file(self.mapping(item, p, ("file",)), p)
            else:
                self.expect(p, what, item)
            if ref.key in seen:
                self.fail(p, f"expected each object once, got {ref.key!r} again "
                             f"(first as objects[{seen[ref.key]}])")
            seen[ref.key] = i
            refs.append(ref)
        return tuple(refs)

    def object_file(self, raw, path) -> ObjectRef:
        fp = path + ("file",)
        name = raw.get("file", _MISSING)
        if not isinstance(name, str) or not name.strip() or "\0" in name:
            self.expect(fp, "a path to an object file", name)
        base = os.path.dirname(os.path.abspath(self.loc.path))
        full = os.path.normpath(os.path.join(base, os.path.expanduser(name)))
        if not os.path.isfile(full):
            self.fail(fp, f"expected an existing object file, got {name!r} (no file {full})")
        try:
            from handopt.objects import load_object_file
        except ImportError:
            self.fail(fp, "object files need handopt.objects, which is not available")
        try:
            shape = load_object_file(full)
            with open(full, "rb") as fh:
                digest = hashlib.sha256(fh.read()).hexdigest()
        except (ValueError, OSError) as exc:  # ObjectFileError is a ValueError
            self.fail(fp, f"invalid object file: {exc}")
        key = getattr(shape, "id", None) or getattr(shape, "name", None)
        key = key if isinstance(key, str) and key else os.path.splitext(os.path.basename(full))[0]
        content = {"sha256": digest}
        if callable(getattr(shape, "to_dict", None)):
            content["shape"] = _canon(shape.to_dict())
        return ObjectRef(key=key, path=full, content=content)


def _builtin_table() -> tuple[tuple[str, ...], dict[str, str]]:
    """Built-in ids and a name -> id map, from handopt.objects (docs/model.md §2)."""
    try:
        from handopt.objects import BUILTIN_IDS, BUILTIN_NAMES
    except ImportError:  # objects module not built yet: the table of docs/model.md §2
        BUILTIN_IDS = tuple(f"T{i}" for i in range(1, 11))
        BUILTIN_NAMES = dict(zip(BUILTIN_IDS, (
            "disk-25", "disk-40", "square-50", "rect-70x35", "triangle-60", "hexagon-50",
            "ellipse-70x40", "stadium-80x30", "ell-60", "tee-60")))
    return tuple(BUILTIN_IDS), {name: i for i, name in BUILTIN_NAMES.items()}


def _build(loc: Located) -> Config:
    r = _Reader(loc)
    specs = {
        "name": lambda v, p: v if isinstance(v, str) and len(v) <= 1000
        else r.expect(p, "a string of at most 1000 characters", v),
        "seed": lambda v, p: r.integer(v, p, 0, 2**63 - 1),
        "objects": r.objects, "resolution": r.resolution,
        "constants": r.constants, "families": r.families,
    }
    if loc.data is None:
        r.fail((), "expected a mapping of config keys, got an empty document")
    raw = r.mapping(loc.data, (), tuple(specs), what="a mapping of config keys")
    if "families" not in raw:
        r.expect(("families",), "a families block (serial and/or fractal)", _MISSING)
    try:
        return Config(**r.fields(raw, (), specs))
    except ValidationError as exc:  # the walk should have caught it; convert regardless
        err = exc.errors()[0]
        r.fail(tuple(err["loc"]), f"{err['msg']}, got {_got(err.get('input'))}")


_SAFE_TAGS = {f"tag:yaml.org,2002:{t}" for t in
              ("str", "int", "float", "bool", "null", "map", "seq", "timestamp", "binary")}


def _precheck(text: str, path: str) -> None:
    """Reject what load_yaml would let through: tags on mappings and sequences (it builds
    those itself, silently dropping e.g. ``!!python/object:os.system``), unknown or
    Python tags, and aliases that expand to a huge tree ("billion laughs")."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except (yaml.YAMLError, RecursionError, ValueError):
        return  # load_yaml reports the syntax error with its line
    memo: dict[int, int] = {}

    def fail(node, keys, msg):
        raise ConfigError(f"{path}:{node.start_mark.line + 1}: {_dotted(keys)}: {msg}")

    def size(node, keys: tuple) -> int:
        if id(node) in memo:
            return memo[id(node)]
        if len(keys) > 200:
            fail(node, keys[:3], "expected YAML nested at most 200 deep, got deeper "
                                 "(or recursive) data")
        if node.tag not in _SAFE_TAGS:
            fail(node, keys, f"expected plain YAML data, got the tag {_short(node.tag)}")
        total = 1
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                total += size(k, keys) + size(v, keys + (str(k.value),))
        elif isinstance(node, yaml.SequenceNode):
            total += sum(size(v, keys + (i,)) for i, v in enumerate(node.value))
        if total > _MAX_NODES:
            fail(node, keys, f"expected at most {_MAX_NODES} YAML nodes after alias "
                             "expansion, got more")
        memo[id(node)] = total
        return total

    if root is not None:
        size(root, ())


def _load(path: str, text: str | None) -> Config:
    if text is not None:
        _precheck(text, path)
    try:
        loc = load_yaml(path, max_bytes=DEFAULT_MAX_BYTES, text=text)
    except YamlError as exc:
        msg = str(exc)
        if msg.startswith(f"{path}: "):  # a few YamlErrors carry no line; keep the format
            msg = f"{path}:1: (top level): {msg[len(path) + 2:]}"
        raise ConfigError(msg) from None
    except Exception as exc:  # noqa: BLE001 - PyYAML's safe constructors can raise
        # ValueError/TypeError/AttributeError on odd scalars (e.g. a date 2001-13-45 or an
        # unhashable key); bad input must never escape as a traceback.
        raise ConfigError(f"{path}:1: (top level): expected valid YAML, got "
                          f"{type(exc).__name__}: {exc}") from None
    return _build(loc)


def load_config(path) -> Config:
    """Load and validate a config file.

    Raises
    ------
    ConfigError
        For any problem with the file or its content; ``str()`` is one line.
    """
    path = os.fspath(path)
    text = None
    try:  # read it here too so _precheck can run before the expanding loader
        if os.path.getsize(path) <= DEFAULT_MAX_BYTES:
            with open(path, "rb") as fh:
                text = fh.read().decode("utf-8")
    except (OSError, UnicodeDecodeError, ValueError):
        text = None  # load_yaml below reports the problem in its own words
    return _load(path, text)


def load_config_text(text: str, path: str = "<string>") -> Config:
    """Load and validate a config from ``text``; ``path`` names it in messages and is the
    base for relative object file paths."""
    if not isinstance(text, str):
        raise ConfigError(f"{path}:1: (top level): expected YAML text, got {_got(text)}")
    if len(text.encode("utf-8", "surrogatepass")) > DEFAULT_MAX_BYTES:
        raise ConfigError(f"{path}:1: (top level): expected at most {DEFAULT_MAX_BYTES} "
                          f"bytes, got {len(text)} characters")
    return _load(path, text)
