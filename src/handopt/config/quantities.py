"""The scalar quantities of a config: unit kind, bounds and the "expected ..." text.

:mod:`handopt.config.value_reader` checks every scalar of a config (and of an inline
fractal design) against one of these; a bound is part of the schema, so it lives beside
its peers rather than at each use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from handopt.config.models import DEG
from handopt.units import UnitError, parse_angle, parse_length, parse_quantity


@dataclass(frozen=True)
class _Q:
    """Unit kind and bounds of one scalar; ``describe()`` is the 'expected ...' text."""

    name: str                       # "length", "angle", "number", "integer"
    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    units: tuple = ()               # extra unit suffixes for "number" quantities

    def parse(self, v) -> float:
        if self.name == "length":
            return parse_length(v)
        if self.name == "angle":
            return parse_angle(v)
        if self.name == "integer":
            if isinstance(v, bool) or not isinstance(v, int):
                raise UnitError("not an integer")
            return float(v)
        return parse_quantity(v, dict(self.units) or {"": 1.0}, "number")

    def contains(self, x: float) -> bool:
        tol = 1e-12 * max(1.0, abs(self.lo), abs(self.hi))  # '180 deg' is pi up to rounding
        above = x > self.lo if self.lo_open else x >= self.lo - tol
        below = x < self.hi if self.hi_open else x <= self.hi + tol
        return math.isfinite(x) and above and below

    def describe(self) -> str:
        scale, unit, eg = {"length": (1.0, " m", " such as 0.04 or '40 mm'"),
                           "angle": (DEG, " deg", " such as 0.5 or '30 deg'")}.get(
                               self.name, (1.0, "", ""))
        a, b = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        art = "an" if self.name[0] in "aeiou" else "a"
        return f"{art} {self.name} in {a}{self.lo / scale:g}, {self.hi / scale:g}{b}{unit}{eg}"


_LEN = _Q("length", 0.0, 1.0, lo_open=True)
_POS = _Q("length", -1.0, 1.0)              # coordinates may be negative
_ANG = _Q("angle", -math.pi, math.pi)


#: The serial family's parameters and their bounds (a config's sample space, or one
#: inline design's values): lengths in (0, 1] m, angles in [-180, 180] deg.
_SERIAL_PARAMS = {"palm": _LEN, "d": _LEN, "phi": _ANG,
                  **{f"d_{j}": _LEN for j in (1, 2, 3)}, **{f"phi_{j}": _ANG for j in (1, 2, 3)}}

#: The fractal family's parameters and their bounds (a config's sample space, or one
#: inline design's values).
_FRACTAL_PARAMS = {"n": _Q("integer", 1, 6), "d_w": _LEN, "d_p": _LEN,
                   "level_scale": _Q("number", 0, 1, True), "r": _LEN, "rho": _LEN,
                   "k_s": _Q("number", 0, 1e3), "k_c": _Q("number", 0, 1e12, True),
                   "F_a": _Q("number", 0, 1e4, True, units=(("N", 1.0),)),
                   "theta_lim": _Q("angle", 0, math.pi, True, True)}
