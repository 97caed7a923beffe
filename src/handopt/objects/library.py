"""The ten built-in test objects T1–T10 (docs/model.md §2), in metres, centroid at origin."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from handopt.objects.shapes import Shape

__all__ = ["BUILTIN_IDS", "BUILTIN_NAMES", "builtin"]

MM = 1e-3

BUILTIN_IDS = tuple(f"T{i}" for i in range(1, 11))
BUILTIN_NAMES = {
    "T1": "disk-25", "T2": "disk-40", "T3": "square-50", "T4": "rect-70x35",
    "T5": "triangle-60", "T6": "hexagon-50", "T7": "ellipse-70x40",
    "T8": "stadium-80x30", "T9": "ell-60", "T10": "tee-60",
}
_BY_NAME = {v.lower(): k for k, v in BUILTIN_NAMES.items()}


def _rect(w, h):
    return [[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]]


def _make(i: str) -> Shape:
    n = BUILTIN_NAMES[i]
    if i in ("T1", "T2"):
        return Shape.union(i, n, circles=[[0, 0, (25 if i == "T1" else 40) * MM]])
    if i == "T3":
        return Shape.union(i, n, polygons=[np.array(_rect(50, 50)) * MM])
    if i == "T4":
        return Shape.union(i, n, polygons=[np.array(_rect(70, 35)) * MM])
    if i == "T5":
        tri = [[0, 0], [60, 0], [30, 30 * math.sqrt(3)]]
        return Shape.union(i, n, polygons=[np.array(tri) * MM])
    if i == "T6":
        t = np.arange(6) * (np.pi / 3)
        hexa = 25 * MM * np.stack([np.cos(t), np.sin(t)], axis=1)
        return Shape.union(i, n, polygons=[hexa])
    if i == "T7":
        return Shape.union(i, n, ellipses=[[0, 0, 35 * MM, 20 * MM, 0.0]])
    if i == "T8":
        return Shape.union(i, n, capsules=[[-25 * MM, 0, 25 * MM, 0, 15 * MM]])
    if i == "T9":
        ell = [[0, 0], [60, 0], [60, 25], [25, 25], [25, 60], [0, 60]]
        return Shape.union(i, n, polygons=[np.array(ell, float) * MM])
    tee = [[20, 0], [40, 0], [40, 40], [60, 40], [60, 60], [0, 60], [0, 40], [20, 40]]
    return Shape.union(i, n, polygons=[np.array(tee, float) * MM])


@lru_cache(maxsize=None)
def _cached(i: str) -> Shape:
    return _make(i)  # Shapes are immutable, so one instance per id can be shared


def builtin(key: str) -> Shape:
    """Built-in object by id (``"T3"``, case-insensitive) or name (``"square-50"``).

    Raises
    ------
    KeyError
        For an unknown key; the message lists the valid ids and names.
    """
    k = str(key).strip()
    i = k.upper() if k.upper() in BUILTIN_IDS else _BY_NAME.get(k.lower())
    if i is None:
        valid = ", ".join(f"{j} ({BUILTIN_NAMES[j]})" for j in BUILTIN_IDS)
        raise KeyError(f"unknown built-in object {key!r}; valid ids: {valid}")
    return _cached(i)
