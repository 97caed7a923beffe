"""Reading single values of a config: scalars with units, integers, choices, pairs and
parameter specs (``values``, ``linspace``, ``range``), each failing with one line.

:class:`_ValueReader` is the base of the config file's block reader in
:mod:`handopt.config.reader`; :func:`read_fractal_design` and :func:`read_serial_params`
use it for a design given inline (a command-line JSON object), which has no file and so
no lines.
"""
from __future__ import annotations

import difflib
from typing import NoReturn

from handopt.config.models import ConfigError, ParamSpec, _rng, _vals
from handopt.config.quantities import _FRACTAL_PARAMS, _Q, _SERIAL_PARAMS
from handopt.units import UnitError
from handopt.yamlio import Located
from handopt.yamlio import dotted as _dotted

__all__ = ["read_fractal_design", "read_serial_params"]

_MAX_LIST = 10_000          # no parameter needs more discrete values than this
_MISSING = object()


def _got(v) -> str:
    if v is _MISSING:
        return "nothing"
    if isinstance(v, dict):
        return f"a mapping with keys {_short(sorted(map(str, v)))}" if v else "an empty mapping"
    if isinstance(v, list):
        return f"a list of {len(v)} item{'s' * (len(v) > 1)}" if v else "an empty list"
    return _short(v)


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


# --------------------------------------------------------------------------- single values
class _ValueReader:
    """Validates single values of raw YAML data against the schema, failing with file,
    line and key; :class:`handopt.config.reader._Reader` adds the config's blocks."""

    def __init__(self, loc: Located):
        self.loc = loc

    def fail(self, path, msg: str) -> NoReturn:
        raise ConfigError(f"{self.loc.path}:{self.loc.line_of(path)}: {_dotted(path)}: {msg}")

    def expect(self, path, what: str, got) -> NoReturn:
        self.fail(path, f"expected {what}, got {_got(got)}")

    def mapping(self, raw, path, keys, what="a mapping") -> dict:
        if raw is None and path:  # 'resolution:' with nothing under it means defaults
            return {}
        if not isinstance(raw, dict):
            self.expect(path, f"{what} with keys from: {', '.join(keys)}", raw)
        for k in raw:
            if k not in keys or not isinstance(k, str):
                near = difflib.get_close_matches(str(k), keys, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                self.fail(path + (k,), f"unknown key {_short(k)} "
                                       f"(expected one of: {', '.join(keys)}){hint}")
        return raw

    def scalar(self, raw, path, q: _Q) -> float:
        try:
            x = q.parse(raw)
        except (UnitError, OverflowError, ValueError, TypeError) as exc:
            hint = f" ({exc})" if str(exc).startswith("unknown") else ""
            self.fail(path, f"expected {q.describe()}, got {_got(raw)}{hint}")
        if not q.contains(x):
            self.expect(path, q.describe(), raw)
        return x

    def integer(self, raw, path, lo: int, hi: int, note: str = "") -> int:
        if isinstance(raw, bool) or not isinstance(raw, int) or not lo <= raw <= hi:
            self.expect(path, f"an integer between {lo} and {hi}{note}", raw)
        return raw

    def choice(self, raw, path, options):
        if not isinstance(raw, str) or raw not in options:
            self.expect(path, "one of " + ", ".join(options), raw)
        return raw

    def boolean(self, raw, path) -> bool:
        if not isinstance(raw, bool):
            self.expect(path, "true or false", raw)
        return raw

    def pair(self, raw, path, q: _Q) -> tuple[float, float]:
        if not isinstance(raw, list) or len(raw) != 2:
            self.expect(path, f"a pair [lo, hi] of {q.name}s", raw)
        lo, hi = (self.scalar(v, path + (i,), q) for i, v in enumerate(raw))
        if not lo < hi:
            self.fail(path, f"expected lo < hi, got lo = {lo:g} and hi = {hi:g}")
        return lo, hi

    def param(self, raw, path, q: _Q) -> ParamSpec:
        forms = ("values", "linspace", "range")
        if isinstance(raw, list):
            self.expect(path, "a single value or a mapping with one of values, linspace, "
                              "range (e.g. {values: [...]})", raw)
        if not isinstance(raw, dict):
            return _vals(self.scalar(raw, path, q))
        self.mapping(raw, path, forms)
        if len(raw) != 1:
            self.expect(path, "exactly one of values, linspace, range", raw)
        form, body = next(iter(raw.items()))
        fp = path + (form,)
        if form == "values":
            if not isinstance(body, list) or not 1 <= len(body) <= _MAX_LIST:
                self.expect(fp, f"a non-empty list of at most {_MAX_LIST} {q.name}s", body)
            xs = [self.scalar(v, fp + (i,), q) for i, v in enumerate(body)]
            for i, x in enumerate(xs):
                if x in xs[:i]:
                    self.expect(fp + (i,), "distinct values", body[i])
            return _vals(*xs)
        shape = "[lo, hi, n]" if form == "linspace" else "[lo, hi]"
        if not isinstance(body, list) or len(body) != len(shape.split(",")):
            self.expect(fp, f"a list {shape} of {q.name}s", body)
        if form == "range":
            if q.name == "integer":
                self.expect(fp, "values or linspace (this parameter takes integers)", raw)
            return _rng(*self.pair(body, fp, q))
        lo, hi = (self.scalar(v, fp + (i,), q) for i, v in enumerate(body[:2]))
        n = self.integer(body[2], fp + (2,), 1, _MAX_LIST, " (the number of values)")
        if lo > hi:
            self.fail(fp, f"expected lo <= hi, got lo = {lo:g} > hi = {hi:g}")
        if (n == 1) != (lo == hi):
            self.fail(fp, f"expected n = 1 exactly when lo == hi, got lo = {lo:g}, "
                          f"hi = {hi:g}, n = {n}")
        xs = [lo] if n == 1 else [lo + (hi - lo) * i / (n - 1) for i in range(n - 1)] + [hi]
        if q.name == "integer" and any(x != round(x) for x in xs):
            self.expect(fp, "a linspace of integers", body)
        return ParamSpec(kind="linspace", values=tuple(xs), lo=lo, hi=hi)

    def fields(self, raw, path, specs: dict) -> dict:
        """Read the keys of ``raw`` named in ``specs`` (key -> reader); absent keys are
        left out so the model's defaults apply."""
        return {k: specs[k](v, path + (k,)) for k, v in raw.items() if k in specs}


class _InlineReader(_ValueReader):
    """A :class:`_ValueReader` for values that come from no file (a command-line JSON
    object): its errors name the key only."""

    def __init__(self, what: str):
        self.what = what

    def fail(self, path, msg: str) -> NoReturn:
        raise ConfigError(f"{self.what}: {_dotted(path)}: {msg}")


def read_fractal_design(raw: dict, what: str = "--design") -> dict:
    """One fractal design's parameters, given as plain values (SI numbers or unit strings),
    checked against the bounds a config's fractal family has.

    Returns the SI values of the keys given (a ``family`` key must say ``fractal``);
    unknown keys and bad values raise :class:`ConfigError` ``"<what>: <key>: expected …"``.
    """
    r = _InlineReader(what)
    r.mapping(raw, (), ("family",) + tuple(_FRACTAL_PARAMS), "a JSON object")
    if "family" in raw:
        r.choice(raw["family"], ("family",), ("fractal",))
    return {k: r.scalar(v, (k,), _FRACTAL_PARAMS[k]) for k, v in raw.items() if k != "family"}


def read_serial_params(params: dict, what: str = "--design") -> dict:
    """A serial design's flat parameters (``palm``, ``d_1``, ``phi_1``, ...: SI numbers or
    unit strings) as SI values, checked against the bounds a config's serial family has
    (lengths in (0, 1] m, angles in [-180, 180] deg).

    Bad values raise :class:`ConfigError` ``"<what>: <key>: expected …"``; keys are the
    caller's to check (their set depends on the topology).
    """
    r = _InlineReader(what)
    return {k: r.scalar(v, (k,), _SERIAL_PARAMS[k]) for k, v in params.items()}
