"""Vectorised geometry kernels for the primitives of a :class:`~handopt.objects.Shape`.

Array conventions (metres, radians, float64): circles ``(n_c, 3) [cx, cy, R]``; ellipses
``(n_e, 5) [cx, cy, a, b, angle]`` with SEMI-axes; capsules ``(n_k, 5) [x0, y0, x1, y1, r]``;
polygons as concatenated CCW vertices ``(M, 2)`` plus int64 offsets ``(n_p + 1,)``.
Query points are ``(n, 2)``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

MAX_SIZE = 10.0  # m: anything larger is a units mistake (mm read as m), not a hand object
FIELDS = ("circles", "ellipses", "capsules", "poly_vertices", "poly_offsets")
_CHUNK = 1 << 20  # elements of an (n, E) temporary; bounds memory for big batches


class Prims(NamedTuple):
    circles: np.ndarray
    ellipses: np.ndarray
    capsules: np.ndarray
    poly_vertices: np.ndarray
    poly_offsets: np.ndarray


def _arr(a, ncol: int, what: str) -> np.ndarray:
    if a is None:
        return np.empty((0, ncol))
    a = np.asarray(a, dtype=np.float64)
    if a.size == 0:
        return np.empty((0, ncol))
    if a.ndim == 1 and a.shape[0] == ncol:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != ncol:
        raise ValueError(f"{what} must have shape (n, {ncol}), got {a.shape}")
    return np.ascontiguousarray(a)


def normalise(circles, ellipses, capsules, verts, offsets) -> Prims:
    """Coerce inputs to C-contiguous float64 arrays of the documented 2-D shapes."""
    V = _arr(verts, 2, "poly_vertices")
    if offsets is None or np.size(offsets) == 0:
        offs = np.array([0, len(V)] if len(V) else [0], dtype=np.int64)
    else:
        offs = np.ascontiguousarray(np.asarray(offsets).astype(np.int64).ravel())
    if offs[0] != 0 or offs[-1] != len(V) or np.any(np.diff(offs) < 0):
        raise ValueError(f"poly_offsets {offs.tolist()} do not partition {len(V)} vertices")
    return Prims(_arr(circles, 3, "circles"), _arr(ellipses, 5, "ellipses"),
                 _arr(capsules, 5, "capsules"), V, offs)


def polygons(p: Prims) -> list[np.ndarray]:
    o = p.poly_offsets
    return [p.poly_vertices[o[i]:o[i + 1]] for i in range(len(o) - 1)]


def cross2(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _segments_meet(a0, a1, b0, b1, scale) -> bool:
    """Whether closed segments a0a1 and b0b1 share a point (tolerance ~1e-12 * scale)."""
    eps = 1e-12 * scale * scale
    o1, o2 = cross2(a1 - a0, b0 - a0), cross2(a1 - a0, b1 - a0)
    o3, o4 = cross2(b1 - b0, a0 - b0), cross2(b1 - b0, a1 - b0)
    if ((o1 > eps and o2 < -eps) or (o1 < -eps and o2 > eps)) and \
       ((o3 > eps and o4 < -eps) or (o3 < -eps and o4 > eps)):
        return True
    d = min(point_segment(np.array([q]), np.array([s0]), np.array([s1]))[0][0]
            for q, s0, s1 in ((a0, b0, b1), (a1, b0, b1), (b0, a0, a1), (b1, a0, a1)))
    return d <= 1e-12 * scale


def validate_polygon(V: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``V`` (m, 2) is a finite, simple, CCW polygon."""
    V = np.asarray(V, dtype=np.float64)
    m = len(V)
    if m < 3:
        raise ValueError(f"a polygon needs at least 3 vertices, got {m}")
    if not np.all(np.isfinite(V)):
        raise ValueError("vertices must be finite numbers (found NaN or inf)")
    if np.max(np.abs(V)) > MAX_SIZE:
        raise ValueError(f"vertex coordinates must be within ±{MAX_SIZE:g} m, "
                         f"found {np.max(np.abs(V)):g} m (a units mistake?)")
    _, idx, cnt = np.unique(V, axis=0, return_index=True, return_counts=True)
    if np.any(cnt > 1):
        i = int(idx[np.argmax(cnt > 1)])
        raise ValueError(f"vertex {i} {V[i].tolist()} is repeated")
    scale = float(np.max(np.ptp(V, axis=0)))
    signed = 0.5 * float(np.sum(cross2(V, np.roll(V, -1, axis=0))))
    E0, E1 = V, np.roll(V, -1, axis=0)
    for i in range(m):
        # adjacent edges may only share their common vertex: reject fold-backs
        j = (i + 1) % m
        u, w = E1[i] - E0[i], E1[j] - E0[j]
        if abs(cross2(u, w)) <= 1e-12 * scale * scale and np.dot(u, w) < 0:
            raise ValueError(f"polygon is self-intersecting: edges {i} and {j} fold back")
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue
            if _segments_meet(E0[i], E1[i], E0[j], E1[j], scale):
                raise ValueError(f"polygon is self-intersecting: edge {i} "
                                 f"{E0[i].tolist()}→{E1[i].tolist()} meets edge {j} "
                                 f"{E0[j].tolist()}→{E1[j].tolist()}")
    if abs(signed) <= 1e-12 * scale * scale:
        raise ValueError("polygon has zero area (collinear vertices)")
    if signed < 0:
        raise ValueError("vertices are clockwise; list them counter-clockwise")


def validate(p: Prims) -> None:
    """Raise ``ValueError`` on an empty union, non-finite or non-positive sizes, sizes over
    ``MAX_SIZE`` or invalid polygons."""
    if len(p.circles) + len(p.ellipses) + len(p.capsules) + len(p.poly_offsets) - 1 == 0:
        raise ValueError("a shape needs at least one primitive")
    for what, arr, cols, names in (("circle", p.circles, [2], "radius"),
                                   ("ellipse", p.ellipses, [2, 3], "semi-axes"),
                                   ("capsule", p.capsules, [4], "radius")):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} values must be finite numbers (found NaN or inf)")
        for i, row in enumerate(arr):
            if np.any(row[cols] <= 0):
                raise ValueError(f"{what} {i}: {names} must be positive, got {row[cols].tolist()}")
            if np.any(np.abs(row[:-1] if what == "ellipse" else row) > MAX_SIZE):
                raise ValueError(f"{what} {i}: sizes/coordinates must be within {MAX_SIZE:g} m, "
                                 f"got {row.tolist()} (a units mistake?)")
    for i, V in enumerate(polygons(p)):
        try:
            validate_polygon(V)
        except ValueError as exc:
            raise ValueError(f"polygon {i}: {exc}") from None


def transform(p: Prims, x: float, y: float, theta: float) -> Prims:
    """Rotate every primitive by ``theta`` about the origin, then translate by (x, y)."""
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    t = np.array([x, y])

    def mv(P):
        return P @ R.T + t if theta != 0.0 else P + t

    C = p.circles.copy()
    C[:, :2] = mv(C[:, :2])
    Ee = p.ellipses.copy()
    Ee[:, :2] = mv(Ee[:, :2])
    Ee[:, 4] += theta
    K = p.capsules.copy()
    K[:, :2] = mv(K[:, :2])
    K[:, 2:4] = mv(K[:, 2:4])
    return Prims(C, Ee, K, np.ascontiguousarray(mv(p.poly_vertices)), p.poly_offsets.copy())


# ---------------------------------------------------------------- point/segment kernels
def point_segment(P, A, B):
    """Distance (…,) from P to segment A→B and the closest point (…, 2); broadcasting."""
    AB = B - A
    L2 = np.sum(AB * AB, axis=-1)
    t = np.sum((P - A) * AB, axis=-1) / np.where(L2 > 0, L2, 1.0)
    Q = A + np.clip(t, 0.0, 1.0)[..., None] * AB
    D = P - Q
    return np.hypot(D[..., 0], D[..., 1]), Q


def segment_segment(a0, a1, b0, b1) -> np.ndarray:
    """Exact distance between segments a0a1 and b0b1 (broadcast over leading axes)."""
    d = np.minimum(np.minimum(point_segment(a0, b0, b1)[0], point_segment(a1, b0, b1)[0]),
                   np.minimum(point_segment(b0, a0, a1)[0], point_segment(b1, a0, a1)[0]))
    ua, ub = a1 - a0, b1 - b0
    o1, o2 = cross2(ua, b0 - a0), cross2(ua, b1 - a0)
    o3, o4 = cross2(ub, a0 - b0), cross2(ub, a1 - b0)
    return np.where((o1 * o2 < 0) & (o3 * o4 < 0), 0.0, d)


def _unit(D, d, fallback):
    """D / d row-wise, with ``fallback`` (…, 2) where d == 0."""
    safe = np.where(d > 0, d, 1.0)[..., None]
    return np.where((d > 0)[..., None], D / safe, fallback)


def circle_sdf(P, c, R):
    D = P - c[:2]
    r = np.hypot(D[:, 0], D[:, 1])
    return r - R, _unit(D, r, np.array([1.0, 0.0]))


def capsule_sdf(P, k):
    a, b, rad = k[:2], k[2:4], k[4]
    d, Q = point_segment(P, a, b)
    ab = b - a
    n = np.array([-ab[1], ab[0]]) / np.hypot(*ab) if np.any(ab) else np.array([1.0, 0.0])
    return d - rad, _unit(P - Q, d, n)


def ellipse_closest(y0, y1, e0, e1):
    """Closest ellipse point (x0, x1) to query (y0, y1), all (n,), y ≥ 0, e0 ≥ e1 > 0.

    Eberly's robust method ("Distance from a point to an ellipse", 2013): the root of the
    monotone secular function is bracketed and solved to machine precision (bisection,
    accelerated by one-sided Newton steps).
    """
    x0, x1 = np.empty_like(y0), np.empty_like(y1)
    A = (y0 > 0) & (y1 > 0)
    if np.any(A):
        z0, z1 = y0[A] / e0, y1[A] / e1
        g = z0 * z0 + z1 * z1 - 1.0
        r0 = (e0 / e1) ** 2
        n0 = r0 * z0
        # Solve in u = s + 1 (Eberly's s shifted) so that u = z1 stays exact for z1 ≪ 1.
        rm1 = r0 - 1.0
        u0 = np.where(g == 0, 1.0, z1)
        u1 = np.where(g < 0, 1.0, np.hypot(n0, z1))
        u1 = np.where(g == 0, 1.0, u1)
        # The secular function G(u) is convex and decreasing on the bracket, so a Newton
        # step from the left end and a secant step from the bracket never pass the root:
        # both ends converge superlinearly; a midpoint evaluation guarantees at least
        # bisection speed.

        def G(u, k):
            a0, a1 = n0[k] / (u + rm1), z1[k] / u
            return a0 * a0 + a1 * a1 - 1.0, -2.0 * (a0 * a0 / (u + rm1) + a1 * a1 / u)

        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            k = np.flatnonzero(g != 0)  # still-iterating elements (compacted each pass)
            for _ in range(200):
                if not len(k):
                    break
                a, b = u0[k], u1[k]
                ga, da = G(a, k)
                gb, _ = G(b, k)
                un = a - ga / da
                un = np.clip(np.where(np.isfinite(un), un, a), a, b)
                us = a + ga * ((b - a) / (ga - gb))
                us = np.clip(np.where(np.isfinite(us), us, b), un, b)
                na, nb = a, b
                for uc in (un, 0.5 * (un + us), us):
                    gc, _ = G(uc, k)
                    na = np.where(gc >= 0, np.maximum(na, uc), na)
                    nb = np.where(gc <= 0, np.minimum(nb, uc), nb)
                nb = np.maximum(nb, na)
                u0[k], u1[k] = na, nb
                # 1e-13 relative in u is ≲1e-15 m in distance; near the root rounding in G
                # can stall the bracket a few ulps wide, so also stop when it stops moving
                gk, _ = G(na, k)
                k = k[(nb - na > 1e-13 * nb) & (gk != 0) & ((na != a) | (nb != b))]
            # a Newton step landing on the root can round to G < 0 and freeze the left
            # end: the bracket end with the smaller |G| is the root either way
            allk = np.arange(len(u0))
            u0 = np.where(np.abs(G(u0, allk)[0]) <= np.abs(G(u1, allk)[0]), u0, u1)
        x0[A] = r0 * y0[A] / (u0 + rm1)
        x1[A] = y1[A] / u0
    B = (y0 == 0) & (y1 > 0)
    x0[B], x1[B] = 0.0, e1
    C = y1 == 0
    if np.any(C):
        num, den = e0 * y0[C], e0 * e0 - e1 * e1
        inner = num < den
        xde = np.where(inner, num / (den if den > 0 else 1.0), 1.0)
        x0[C] = np.where(inner, e0 * xde, e0)
        x1[C] = np.where(inner, e1 * np.sqrt(np.maximum(1.0 - xde * xde, 0.0)), 0.0)
    return x0, x1


def _ellipse_local(P, e):
    c, s = math.cos(e[4]), math.sin(e[4])
    D = P - e[:2]
    return np.stack([c * D[:, 0] + s * D[:, 1], -s * D[:, 0] + c * D[:, 1]], axis=1), c, s


def ellipse_sdf(P, e):
    a, b = e[2], e[3]
    U, c, s = _ellipse_local(P, e)
    sx, sy = np.where(U[:, 0] < 0, -1.0, 1.0), np.where(U[:, 1] < 0, -1.0, 1.0)
    ax, ay = np.abs(U[:, 0]), np.abs(U[:, 1])
    if a >= b:
        qx, qy = ellipse_closest(ax, ay, a, b)
    else:
        qy, qx = ellipse_closest(ay, ax, b, a)
    Q = np.stack([sx * qx, sy * qy], axis=1)
    D = U - Q
    d = np.hypot(D[:, 0], D[:, 1])
    inside = (U[:, 0] / a) ** 2 + (U[:, 1] / b) ** 2 < 1.0
    sign = np.where(inside, -1.0, 1.0)
    N = np.stack([Q[:, 0] / (a * a), Q[:, 1] / (b * b)], axis=1)
    N /= np.hypot(N[:, 0], N[:, 1])[:, None]
    G = _unit(D, d, N) * sign[:, None]
    G = np.stack([c * G[:, 0] - s * G[:, 1], s * G[:, 0] + c * G[:, 1]], axis=1)
    return sign * d, G


def _point_in_polygon(P, V):
    """Crossing-number test, (n,) bool; chunked over points to bound memory."""
    A, B = V, np.roll(V, -1, axis=0)
    out = np.empty(len(P), dtype=bool)
    step = max(1, _CHUNK // len(V))
    dy = np.where(B[:, 1] != A[:, 1], B[:, 1] - A[:, 1], 1.0)
    for i in range(0, len(P), step):
        px, py = P[i:i + step, 0:1], P[i:i + step, 1:2]
        cond = (A[:, 1] > py) != (B[:, 1] > py)
        xint = A[:, 0] + (py - A[:, 1]) * (B[:, 0] - A[:, 0]) / dy
        out[i:i + step] = (np.count_nonzero(cond & (px < xint), axis=1) % 2) == 1
    return out


def polygon_sdf(P, V):
    A, B = V, np.roll(V, -1, axis=0)
    AB = B - A
    normals = np.stack([AB[:, 1], -AB[:, 0]], axis=1) / np.hypot(AB[:, 0], AB[:, 1])[:, None]
    d = np.empty(len(P))
    G = np.empty((len(P), 2))
    step = max(1, _CHUNK // len(V))
    for i in range(0, len(P), step):
        Pc = P[i:i + step]
        dist, Q = point_segment(Pc[:, None, :], A[None], B[None])
        k = np.argmin(dist, axis=1)
        r = np.arange(len(Pc))
        d[i:i + step] = dist[r, k]
        G[i:i + step] = _unit(Pc - Q[r, k], dist[r, k], normals[k])
    sign = np.where(_point_in_polygon(P, V), -1.0, 1.0)
    return sign * d, G * sign[:, None]


def union_sdf(p: Prims, P: np.ndarray, grad: bool = False):
    """Min over primitives of their signed distances (n,), and optionally the gradient
    (n, 2) of the active primitive."""
    best = np.full(len(P), np.inf)
    G = np.zeros((len(P), 2)) if grad else None
    parts = ([(circle_sdf, (c, c[2])) for c in p.circles]
             + [(ellipse_sdf, (e,)) for e in p.ellipses]
             + [(capsule_sdf, (k,)) for k in p.capsules]
             + [(polygon_sdf, (V,)) for V in polygons(p)])
    for fn, args in parts:
        d, g = fn(P, *args)
        if grad:
            better = d < best
            G[better] = g[better]
        best = np.minimum(best, d)
    return best, G


def _ellipse_segment_distance(P0, P1, e):
    a, b = e[2], e[3]
    U0, U1 = _ellipse_local(P0, e)[0], _ellipse_local(P1, e)[0]
    # In the frame scaled by (1/a, 1/b) the ellipse is the unit disc, so "the segment
    # enters it" is a 1-D quadratic minimisation along the segment.
    sc = np.array([1.0 / a, 1.0 / b])
    W0, dW = U0 * sc, (U1 - U0) * sc
    dd = np.sum(dW * dW, axis=1)
    t = np.clip(-np.sum(W0 * dW, axis=1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    W = W0 + t[:, None] * dW
    hit = np.sum(W * W, axis=1) <= 1.0
    unsigned = lambda d: np.abs(d)  # noqa: E731
    best = np.minimum(unsigned(ellipse_sdf(P0, e)[0]), unsigned(ellipse_sdf(P1, e)[0]))
    # The interior minimum lies where the ellipse tangent is parallel to the segment.
    dU = U1 - U0
    L2 = np.sum(dU * dU, axis=1)
    ok = L2 > 0
    tt = np.arctan2(-b * dU[:, 0], a * dU[:, 1])
    T = np.stack([a * np.cos(tt), b * np.sin(tt)], axis=1)
    for E in (T, -T):
        R = E - U0
        s = np.sum(R * dU, axis=1) / np.where(ok, L2, 1.0)
        perp = np.abs(cross2(dU, R)) / np.sqrt(np.where(ok, L2, 1.0))
        best = np.where(ok & (s >= 0) & (s <= 1), np.minimum(best, perp), best)
    return np.where(hit, 0.0, best)


def _polygon_segment_distance(P0, P1, V):
    A, B = V, np.roll(V, -1, axis=0)
    out = np.empty(len(P0))
    step = max(1, _CHUNK // len(V))
    for i in range(0, len(P0), step):
        out[i:i + step] = segment_segment(P0[i:i + step, None], P1[i:i + step, None],
                                          A[None], B[None]).min(axis=1)
    return np.where(_point_in_polygon(P0, V), 0.0, out)


def union_segment_distance(p: Prims, P0, P1) -> np.ndarray:
    """Exact min distance (n,) between segments P0[i]→P1[i] and the union (0 if meeting)."""
    best = np.full(len(P0), np.inf)
    for c in p.circles:
        best = np.minimum(best, point_segment(c[:2], P0, P1)[0] - c[2])
    for k in p.capsules:
        best = np.minimum(best, segment_segment(P0, P1, k[:2], k[2:4]) - k[4])
    for e in p.ellipses:
        best = np.minimum(best, _ellipse_segment_distance(P0, P1, e))
    for V in polygons(p):
        best = np.minimum(best, _polygon_segment_distance(P0, P1, V))
    return np.maximum(best, 0.0)
