"""Rigid planar object shapes: unions of circles, ellipses, capsules and polygons.

A :class:`Shape` lives in its own frame with the area centroid of the union at the
origin (docs/model.md §1–2). Every query is vectorised over ``(n, 2)`` point arrays in metres.
The per-primitive kernels are in :mod:`handopt.objects.primitives`; mass properties,
characteristic length and symmetry, computed once at construction, are in
:mod:`handopt.objects.properties`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import handopt.objects.primitives as pr
from handopt.objects.properties import boundary_samples, char_length, mass_properties, symmetry_order

__all__ = ["Shape", "MAX_SIZE"]

MAX_SIZE = pr.MAX_SIZE


def _points(points) -> np.ndarray:
    P = np.asarray(points, dtype=np.float64)
    if P.ndim == 1 and P.shape == (2,):
        P = P[None, :]
    if P.ndim != 2 or P.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {P.shape}")
    return P


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Shape:
    """A union of primitives in the object frame, re-centred on its area centroid.

    Parameters
    ----------
    id, name : str
        Identifier (e.g. ``"T3"``) and human-readable name (e.g. ``"square-50"``).
    circles : array_like, shape (n_c, 3)
        ``[cx, cy, R]`` in metres.
    ellipses : array_like, shape (n_e, 5)
        ``[cx, cy, a, b, angle]``: centre (m), SEMI-axes (m), rotation of the a-axis (rad).
    capsules : array_like, shape (n_k, 5)
        ``[x0, y0, x1, y1, r]``: segment end points and radius (m); a stadium.
    poly_vertices : array_like, shape (M, 2)
        All polygons' vertices (m), each polygon CCW, simple, first vertex not repeated.
    poly_offsets : array_like of int, shape (n_p + 1,)
        Polygon ``i`` is ``poly_vertices[poly_offsets[i]:poly_offsets[i + 1]]``.

    The public constructor validates the primitives (raising ``ValueError``), computes the
    area centroid and translates every primitive so that it is the origin. Derived fields
    (computed once): ``area`` (m²), ``L`` (max distance centroid→boundary, m) and
    ``symmetry_order`` (0 continuous, k for k-fold rotational symmetry, 1 none).

    Notes
    -----
    Area and centroid are exact closed forms when the primitives are pairwise disjoint;
    overlapping (or touching) unions use a smoothed-indicator quadrature whose relative
    error is ≲5e-7 (see :func:`handopt.objects.properties.union_quadrature`).
    """

    id: str
    name: str
    circles: np.ndarray | None = None
    ellipses: np.ndarray | None = None
    capsules: np.ndarray | None = None
    poly_vertices: np.ndarray | None = None
    poly_offsets: np.ndarray | None = None
    area: float = field(init=False)
    L: float = field(init=False)
    symmetry_order: int = field(init=False)
    _centroid: tuple = field(init=False, repr=False)
    _exact: bool = field(init=False, repr=False)

    def __post_init__(self):
        prims = pr.normalise(self.circles, self.ellipses, self.capsules,
                             self.poly_vertices, self.poly_offsets)
        pr.validate(prims)
        area, c, exact = mass_properties(prims)
        prims = pr.transform(prims, -c[0], -c[1], 0.0)
        self._fill(prims, area, exact, (0.0, 0.0))

    # -- private construction path: coordinates kept exactly as given -------------------
    def _fill(self, prims, area, exact, centroid, L=None, sym=None):
        s = object.__setattr__
        s(self, "id", str(self.id))
        s(self, "name", str(self.name))
        for key, arr in zip(pr.FIELDS, prims):
            s(self, key, _frozen(arr))
        s(self, "area", float(area))
        s(self, "_exact", bool(exact))
        s(self, "_centroid", (float(centroid[0]), float(centroid[1])))
        if L is None or sym is None:
            # L and symmetry are about the centroid; evaluate them on a centred copy
            centred = prims if centroid == (0.0, 0.0) else pr.transform(
                prims, -centroid[0], -centroid[1], 0.0)
            L = char_length(centred)
            tol = 1e-9 if exact else 1e-9 + 1e-6 * L
            sym = symmetry_order(centred, tol)
        s(self, "L", float(L))
        s(self, "symmetry_order", int(sym))

    @classmethod
    def _raw(cls, id, name, prims, area, exact, centroid, L=None, sym=None) -> "Shape":
        obj = object.__new__(cls)
        object.__setattr__(obj, "id", id)
        object.__setattr__(obj, "name", name)
        obj._fill(prims, area, exact, tuple(centroid), L, sym)
        return obj

    @classmethod
    def union(cls, id: str, name: str | None = None, *, circles=(), ellipses=(),
              capsules=(), polygons=()) -> "Shape":
        """Convenience constructor taking a list of ``(m_i, 2)`` polygon vertex arrays."""
        polys = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in polygons]
        verts = np.concatenate(polys) if polys else np.empty((0, 2))
        offs = np.cumsum([0] + [len(p) for p in polys]).astype(np.int64)
        return cls(id, name if name is not None else id, circles=circles,
                   ellipses=ellipses, capsules=capsules, poly_vertices=verts,
                   poly_offsets=offs)

    # -- accessors ----------------------------------------------------------------------
    @property
    def _prims(self) -> pr.Prims:
        return pr.Prims(self.circles, self.ellipses, self.capsules,
                        self.poly_vertices, self.poly_offsets)

    @property
    def centroid(self) -> tuple[float, float]:
        """Area centroid (m): ``(0, 0)`` in the object frame, ``(x, y)`` after ``moved``."""
        return self._centroid

    @property
    def polygons(self) -> list[np.ndarray]:
        """The polygons as a list of ``(m_i, 2)`` read-only views."""
        o = self.poly_offsets
        return [self.poly_vertices[o[i]:o[i + 1]] for i in range(len(o) - 1)]

    @property
    def n_primitives(self) -> int:
        return len(self.circles) + len(self.ellipses) + len(self.capsules) + len(self.poly_offsets) - 1

    def __repr__(self) -> str:
        return (f"Shape(id={self.id!r}, name={self.name!r}, circles={len(self.circles)}, "
                f"ellipses={len(self.ellipses)}, capsules={len(self.capsules)}, "
                f"polygons={len(self.poly_offsets) - 1}, area={self.area:.6g} m², "
                f"L={self.L:.6g} m, symmetry_order={self.symmetry_order})")

    # -- queries ------------------------------------------------------------------------
    def sdf(self, points) -> np.ndarray:
        """Signed distance (m) of ``points`` (n, 2) to the union; negative inside; (n,).

        The min over primitives: exact outside, correct sign (and a lower bound of the
        depth) inside.
        """
        return pr.union_sdf(self._prims, _points(points))[0]

    def sdf_grad(self, points) -> np.ndarray:
        """Gradient (n, 2) of :meth:`sdf`: the active primitive's unit outward direction."""
        return pr.union_sdf(self._prims, _points(points), grad=True)[1]

    def contains(self, points) -> np.ndarray:
        """``sdf(points) < 0`` as an (n,) bool array."""
        return self.sdf(points) < 0.0

    def segment_distance(self, p0, p1) -> np.ndarray:
        """Minimum distance (m) between segments ``p0[i] → p1[i]`` (each (n, 2)) and the
        shape; 0 when a segment touches or enters it. Shape (n,)."""
        P0, P1 = _points(p0), _points(p1)
        P0, P1 = np.broadcast_arrays(P0, P1)
        return pr.union_segment_distance(self._prims, np.ascontiguousarray(P0),
                                         np.ascontiguousarray(P1))

    def capsule_collides(self, p0, p1, r) -> np.ndarray:
        """Whether capsules (segment ``p0[i] → p1[i]`` ⊕ disc of radius ``r``, m; r scalar
        or (n,)) penetrate the shape; touching is not penetrating. Shape (n,) bool."""
        return self.segment_distance(p0, p1) < np.asarray(r, dtype=np.float64)

    def moved(self, x: float, y: float, theta: float) -> "Shape":
        """The shape rotated by ``theta`` (rad) about its centroid, then translated so the
        centroid is at ``(x, y)`` (m). Area, L and symmetry order are carried over."""
        cx, cy = self._centroid
        centred = self._prims if (cx, cy) == (0.0, 0.0) else pr.transform(self._prims, -cx, -cy, 0.0)
        prims = pr.transform(centred, float(x), float(y), float(theta))
        return Shape._raw(self.id, self.name, prims, self.area, self._exact,
                          (float(x), float(y)), self.L, self.symmetry_order)

    def boundary(self, n_per_unit: float = 4000.0) -> list[np.ndarray]:
        """Closed polylines (first point repeated at the end), one (m, 2) array per
        primitive, sampled about every ``1 / n_per_unit`` metres (at least 32 points;
        polygon vertices are always included). For plotting."""
        return [np.vstack([b, b[:1]]) for b in boundary_samples(self._prims, 1.0 / n_per_unit)]

    def to_dict(self) -> dict:
        """Canonical plain-dict description (JSON-able). :func:`shape_from_dict` inverts it.

        Geometry keys (``circles``, ``ellipses``, ``capsules``, ``polygons``, ``centroid``)
        define the shape; ``area``, ``L`` and ``symmetry_order`` are derived and
        informative only.
        """
        return {
            "id": self.id,
            "name": self.name,
            "circles": self.circles.tolist(),
            "ellipses": self.ellipses.tolist(),
            "capsules": self.capsules.tolist(),
            "polygons": [p.tolist() for p in self.polygons],
            "centroid": list(self._centroid),
            "area": self.area,
            "L": self.L,
            "symmetry_order": self.symmetry_order,
        }


def shape_from_canonical(d: dict) -> Shape:
    """Rebuild a :class:`Shape` from :meth:`Shape.to_dict` output, keeping coordinates
    exactly (no re-centring). Derived fields are recomputed; stated ``area``/``L``/
    ``symmetry_order`` are kept (so the round trip is exact) only if they agree."""
    polys = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in d.get("polygons", [])]
    verts = np.concatenate(polys) if polys else np.empty((0, 2))
    offs = np.cumsum([0] + [len(p) for p in polys]).astype(np.int64)
    prims = pr.normalise(d.get("circles"), d.get("ellipses"), d.get("capsules"), verts, offs)
    pr.validate(prims)
    centroid = tuple(float(v) for v in d.get("centroid", (0.0, 0.0)))
    if len(centroid) != 2 or not all(math.isfinite(v) for v in centroid):
        raise ValueError(f"centroid must be two finite numbers, got {d.get('centroid')!r}")
    area, c, exact = mass_properties(prims)
    centred = pr.transform(prims, -centroid[0], -centroid[1], 0.0)
    L = char_length(centred)
    if math.hypot(c[0] - centroid[0], c[1] - centroid[1]) > (1e-9 if exact else 1e-5 * L):
        raise ValueError(f"stated centroid {list(centroid)} is not the area centroid "
                         f"{c.tolist()} of the primitives")
    sym = symmetry_order(centred, 1e-9 if exact else 1e-9 + 1e-6 * L)
    rel = 1e-12 if exact else 1e-5  # quadrature on shifted coordinates differs slightly
    for key, ours in (("area", area), ("L", L)):
        if key in d:
            if not abs(float(d[key]) - ours) <= rel * ours:
                raise ValueError(f"stated {key} {d[key]!r} disagrees with the geometry ({ours!r})")
    if "symmetry_order" in d and int(d["symmetry_order"]) != sym:
        raise ValueError(f"stated symmetry_order {d['symmetry_order']!r} disagrees with "
                         f"the geometry ({sym})")
    return Shape._raw(str(d["id"]), str(d.get("name", d["id"])), prims,
                      float(d.get("area", area)), exact, centroid,
                      float(d.get("L", L)), int(d.get("symmetry_order", sym)))
