"""Unit-suffixed scalars in configs and object files.

Configs may write lengths as ``"40 mm"`` and angles as ``"15 deg"``; everything stored
and computed is SI (metres, radians). Bare numbers are taken as SI already.
"""
from __future__ import annotations

import math
import re

__all__ = ["UnitError", "parse_length", "parse_angle", "parse_quantity"]

_LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6}
_ANGLE = {"rad": 1.0, "deg": math.pi / 180.0, "°": math.pi / 180.0}
_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z°]*)\s*$")


class UnitError(ValueError):
    """A value that is not a number or a number with a known unit."""


def _a(kind: str) -> str:
    return ("an " if kind[:1] in "aeiou" else "a ") + kind


def parse_quantity(value, units: dict[str, float], kind: str) -> float:
    """Convert ``value`` (number or ``"<number> <unit>"`` string) to SI.

    Raises
    ------
    UnitError
        For booleans, non-numeric strings, unknown units, NaN or infinite values.
    """
    if isinstance(value, bool):
        raise UnitError(f"expected {_a(kind)}, got a boolean")
    if isinstance(value, (int, float)):
        out = float(value)
    elif isinstance(value, str):
        m = _NUM.match(value)
        if not m:
            raise UnitError(f"expected {_a(kind)} such as 1.5 or '1.5 {next(iter(units))}', got {value!r}")
        number, unit = m.groups()
        if unit and unit not in units:
            raise UnitError(f"unknown {kind} unit {unit!r} in {value!r} (known: {', '.join(units)})")
        out = float(number) * (units[unit] if unit else 1.0)
    else:
        raise UnitError(f"expected {_a(kind)}, got {type(value).__name__}")
    if not math.isfinite(out):
        raise UnitError(f"expected a finite {kind}, got {value!r}")
    return out


def parse_length(value) -> float:
    """Length in metres from a number (metres) or a string like ``'40 mm'``."""
    return parse_quantity(value, _LENGTH, "length")


def parse_angle(value) -> float:
    """Angle in radians from a number (radians) or a string like ``'15 deg'``."""
    return parse_quantity(value, _ANGLE, "angle")
