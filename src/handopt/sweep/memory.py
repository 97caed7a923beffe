"""How much memory a sweep's workers need, and sizes as users write them (``--max-memory``)."""
from __future__ import annotations

import math
import re

from handopt.families.registry import in_config

__all__ = ["DEFAULT_MAX_MEMORY", "MemoryLimitError", "parse_size", "format_size", "estimate_memory",
           "check_memory"]

DEFAULT_MAX_MEMORY = 4 * 2**30  # bytes per worker
BASELINE = 256 * 2**20  # an idle worker: interpreter, numpy, scipy, numba and the kernels


class MemoryLimitError(RuntimeError):
    """The resolution needs more memory per worker than allowed (``str()`` is one line)."""


_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(i?)([bB]?)\s*$")


def parse_size(text) -> int | None:
    """Bytes of a size such as ``2GiB``, ``512 MiB``, ``4G`` (binary), ``1.5GB`` (decimal),
    ``1000000``; ``none``/``off`` for no limit. Raises ValueError."""
    s = str(text).strip()
    if s.lower() in ("none", "off", "unlimited"):
        return None
    m = _SIZE.match(s)
    if not m:
        raise ValueError(f"expected a size such as 2GiB, 512MiB or 'none', got {s!r}")
    num, unit, binary, b = m.groups()
    power = "kmgt".find(unit.lower()) + 1 if unit else 0
    if binary and not unit:
        raise ValueError(f"expected a size such as 2GiB, 512MiB or 'none', got {s!r}")
    base = 1000 if (unit and b and not binary) else 1024  # GB decimal; G, GiB binary
    value = float(num) * base ** power
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"expected a positive size, got {s!r}")
    return int(value)


def format_size(n: float) -> str:
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, p in (("TiB", 4), ("GiB", 3), ("MiB", 2), ("KiB", 1)):
        if n >= 1024 ** p:
            return f"{n / 1024 ** p:.3g} {unit}"
    return f"{int(n)} B"


def _needs(cfg, objects) -> list[tuple[float, str]]:
    return [fam.memory_bytes(cfg, objects or {}) for fam, _ in in_config(cfg)]


def estimate_memory(cfg, objects=None) -> int:
    """Peak bytes one worker needs: an idle worker's footprint plus the largest of the
    families' evaluations (:meth:`~handopt.families.base.Family.memory_bytes`)."""
    need = max((b for b, _ in _needs(cfg, objects)), default=0.0)
    return int(min(float(BASELINE) + need, 2.0 ** 62))


def check_memory(cfg, limit: int | None, objects=None) -> int:
    """:func:`estimate_memory`, or :class:`MemoryLimitError` when it exceeds ``limit``."""
    est = estimate_memory(cfg, objects)
    if limit is not None and est > limit:
        what = max(_needs(cfg, objects), key=lambda n: n[0], default=(0.0, ""))[1]
        raise MemoryLimitError(
            f"the resolution needs about {format_size(est)} per worker ({what}), over the limit of "
            f"{format_size(limit)}; coarsen pose_step, angle_step or commands, or raise --max-memory "
            f"(HANDOPT_MAX_MEMORY)")
    return est
