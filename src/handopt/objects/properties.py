"""Derived geometry of a union of primitives: boundary samples, area and centroid,
characteristic length and rotational symmetry order.

Every function takes a :class:`handopt.objects.primitives.Prims` in metres;
:class:`handopt.objects.shapes.Shape` calls them once, at construction.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.special import erfc

import handopt.objects.primitives as pr

__all__ = ["boundary_samples", "union_quadrature", "mass_properties", "char_length", "symmetry_order"]


def boundary_samples(p: pr.Prims, spacing: float) -> list[np.ndarray]:
    """Open (m, 2) sample loops, one per primitive, about ``spacing`` m apart."""
    out = []

    def arc_n(length):
        return max(32, int(math.ceil(length / spacing)))

    for cx, cy, R in p.circles:
        t = np.linspace(0, 2 * np.pi, arc_n(2 * np.pi * R), endpoint=False)
        out.append(np.stack([cx + R * np.cos(t), cy + R * np.sin(t)], axis=1))
    for cx, cy, a, b, ang in p.ellipses:
        t = np.linspace(0, 2 * np.pi, arc_n(2 * np.pi * max(a, b)), endpoint=False)
        X, Y = a * np.cos(t), b * np.sin(t)
        c, s = math.cos(ang), math.sin(ang)
        out.append(np.stack([cx + c * X - s * Y, cy + s * X + c * Y], axis=1))
    for x0, y0, x1, y1, r in p.capsules:
        a, b = np.array([x0, y0]), np.array([x1, y1])
        phi = math.atan2(y1 - y0, x1 - x0) if (x1, y1) != (x0, y0) else 0.0
        n_arc = arc_n(np.pi * r)
        t1 = np.linspace(phi - np.pi / 2, phi + np.pi / 2, n_arc, endpoint=False)
        t2 = t1 + np.pi
        seg = np.linalg.norm(b - a)
        m = max(1, int(math.ceil(seg / spacing)))
        u = np.linspace(0, 1, m, endpoint=False)[:, None]
        nrm = r * np.array([math.cos(phi + np.pi / 2), math.sin(phi + np.pi / 2)])
        side1 = (b + nrm) + u * (a - b)  # top edge, b→a (CCW)
        side2 = (a - nrm) + u * (b - a)
        arc1 = b + r * np.stack([np.cos(t1), np.sin(t1)], axis=1)
        arc2 = a + r * np.stack([np.cos(t2), np.sin(t2)], axis=1)
        out.append(np.vstack([arc1, side1, arc2, side2]))
    for V in pr.polygons(p):
        pts = []
        for A, B in zip(V, np.roll(V, -1, axis=0)):
            m = max(1, int(math.ceil(np.linalg.norm(B - A) / spacing)))
            pts.append(A + np.linspace(0, 1, m, endpoint=False)[:, None] * (B - A))
        out.append(np.vstack(pts))
    return out


def _bounding_circles(p: pr.Prims):
    out = [((c[0], c[1]), c[2]) for c in p.circles]
    out += [((e[0], e[1]), max(e[2], e[3])) for e in p.ellipses]
    out += [(((k[0] + k[2]) / 2, (k[1] + k[3]) / 2),
             math.hypot(k[2] - k[0], k[3] - k[1]) / 2 + k[4]) for k in p.capsules]
    for V in pr.polygons(p):
        m = V.mean(axis=0)
        out.append(((m[0], m[1]), float(np.max(np.hypot(*(V - m).T)))))
    return out


def _split(p: pr.Prims) -> list[pr.Prims]:
    e2, e5 = np.empty((0, 2)), np.empty((0, 5))
    one = [pr.Prims(c[None], e5, e5, e2, np.zeros(1, np.int64)) for c in p.circles]
    one += [pr.Prims(np.empty((0, 3)), e[None], e5, e2, np.zeros(1, np.int64)) for e in p.ellipses]
    one += [pr.Prims(np.empty((0, 3)), e5, k[None], e2, np.zeros(1, np.int64)) for k in p.capsules]
    one += [pr.Prims(np.empty((0, 3)), e5, e5, V.copy(), np.array([0, len(V)], np.int64))
            for V in pr.polygons(p)]
    return one


def _single_mass(q: pr.Prims):
    if len(q.circles):
        cx, cy, R = q.circles[0]
        return math.pi * R * R, np.array([cx, cy])
    if len(q.ellipses):
        cx, cy, a, b, _ = q.ellipses[0]
        return math.pi * a * b, np.array([cx, cy])
    if len(q.capsules):
        x0, y0, x1, y1, r = q.capsules[0]
        return math.pi * r * r + 2 * r * math.hypot(x1 - x0, y1 - y0), np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    V = q.poly_vertices - q.poly_vertices[0]  # shift for round-off, shoelace is invariant
    W = np.roll(V, -1, axis=0)
    cr = pr.cross2(V, W)
    A = 0.5 * cr.sum()
    c = ((V + W) * cr[:, None]).sum(axis=0) / (6.0 * A)
    return A, c + q.poly_vertices[0]


def _disjoint(qi: pr.Prims, qj: pr.Prims, bi, bj) -> bool:
    (ci, ri), (cj, rj) = bi, bj
    if math.hypot(ci[0] - cj[0], ci[1] - cj[1]) > ri + rj:
        return True
    # sdf is 1-Lipschitz: samples ≥ δ apart all farther than δ from the other primitive
    # means the boundaries do not meet, and neither contains the other's boundary.
    delta = min(ri, rj) / 400.0
    for qa, qb in ((qi, qj), (qj, qi)):
        S = np.vstack(boundary_samples(qa, delta))
        if np.min(pr.union_sdf(qb, S)[0]) <= delta:
            return False
    return True


def union_quadrature(p: pr.Prims, n: int = 2048, block: int = 16):
    """Area (m²) and centroid (2,) of an arbitrary union by quadrature.

    The indicator is smoothed across the boundary, ``f = erfc(sdf / (σ√2)) / 2``, and
    integrated with the midpoint rule on a grid of step h = box/n. The Gaussian profile
    makes the midpoint rule spectrally accurate whatever the grid/edge alignment (for
    σ ≥ h the aliasing error is ~exp(-2π²σ²/h²)); the smoothing bias is exactly O(σ²)
    from curvature and corners, so σ = h and σ = 2h are Richardson-extrapolated.
    1-Lipschitz bounds let ``block × block`` cells far from the boundary be counted whole.
    Measured at n = 2048: relative area error ~1e-8 for a lens of two discs and ≲5e-7
    for polygons with re-entrant corners (a plus sign: midpoint error at the sdf's kinks);
    centroid error ≲1e-9 m for ~50 mm objects.
    """
    samples = np.vstack(boundary_samples(p, 1e-3 * max(r for _, r in _bounding_circles(p))))
    lo, hi = samples.min(axis=0), samples.max(axis=0)
    h = float(np.max(hi - lo)) / n
    sig = (h, 2.0 * h)
    reach_s = 8.5 * sig[1]  # erfc(8.5/√2)/2 ≈ 1e-17: beyond it f is 0 or 1 to float64
    lo, hi = lo - reach_s - 2 * h, hi + reach_s + 2 * h
    H = block * h
    nb = np.ceil((hi - lo) / H).astype(int)
    bx = lo[0] + (np.arange(nb[0]) + 0.5) * H
    by = lo[1] + (np.arange(nb[1]) + 0.5) * H
    BC = np.stack(np.meshgrid(bx, by, indexing="ij"), axis=-1).reshape(-1, 2)
    sb = pr.union_sdf(p, BC)[0]
    reach = H / math.sqrt(2.0) + reach_s
    full = sb < -reach
    area = np.full(2, full.sum() * H * H)
    mom = np.tile(BC[full].sum(axis=0) * H * H, (2, 1))
    edge = BC[np.abs(sb) <= reach]
    off = (np.arange(block) + 0.5) * h - H / 2
    sub = np.stack(np.meshgrid(off, off, indexing="ij"), axis=-1).reshape(-1, 2)
    per = max(1, 200_000 // len(sub))
    for i in range(0, len(edge), per):
        F = (edge[i:i + per, None, :] + sub[None]).reshape(-1, 2)
        s = pr.union_sdf(p, F)[0]
        for j, sg in enumerate(sig):
            f = 0.5 * erfc(s / (sg * math.sqrt(2.0)))
            area[j] += f.sum() * h * h
            mom[j] += (F * f[:, None]).sum(axis=0) * h * h
    a = (4 * area[0] - area[1]) / 3
    m = (4 * mom[0] - mom[1]) / 3
    return float(a), m / a


def mass_properties(p: pr.Prims):
    """(area m², centroid (2,), exact?) of the union: closed forms when the primitives
    are pairwise disjoint (or single), else :func:`union_quadrature`."""
    parts = _split(p)
    bounds = _bounding_circles(p)
    if all(_disjoint(parts[i], parts[j], bounds[i], bounds[j])
           for i in range(len(parts)) for j in range(i + 1, len(parts))):
        masses = [_single_mass(q) for q in parts]
        area = sum(m for m, _ in masses)
        c = sum(m * cc for m, cc in masses) / area
        return float(area), np.asarray(c, dtype=np.float64), True
    area, c = union_quadrature(p)
    return area, c, False


def char_length(p: pr.Prims) -> float:
    """Max distance (m) from the origin to the union's boundary."""
    L = 0.0
    for cx, cy, R in p.circles:
        L = max(L, math.hypot(cx, cy) + R)
    for x0, y0, x1, y1, r in p.capsules:
        L = max(L, max(math.hypot(x0, y0), math.hypot(x1, y1)) + r)
    if len(p.poly_vertices):
        L = max(L, float(np.max(np.hypot(p.poly_vertices[:, 0], p.poly_vertices[:, 1]))))
    for cx, cy, a, b, ang in p.ellipses:
        c, s = math.cos(ang), math.sin(ang)

        def neg_r2(t):
            X, Y = a * np.cos(t), b * np.sin(t)
            return -((cx + c * X - s * Y) ** 2 + (cy + s * X + c * Y) ** 2)

        t = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
        k = int(np.argmin(neg_r2(t)))
        dt = 2 * np.pi / 4096
        res = minimize_scalar(neg_r2, bounds=(t[k] - dt, t[k] + dt), method="bounded",
                              options={"xatol": 1e-14})
        L = max(L, math.sqrt(max(-float(neg_r2(t[k])), -float(res.fun))))
    return L


def symmetry_order(p: pr.Prims, tol: float = 1e-9) -> int:
    """0 for concentric circles at the origin; else the largest k in 2..12 such that the
    union's boundary samples rotated by ±2π/k stay on the boundary (|sdf| < tol); else 1."""
    if len(p.circles) and not (len(p.ellipses) or len(p.capsules) or len(p.poly_offsets) > 1):
        if np.all(np.hypot(p.circles[:, 0], p.circles[:, 1]) < tol):
            return 0
    L = char_length(p)
    S = np.vstack(boundary_samples(p, L / 200.0))
    S = S[np.abs(pr.union_sdf(p, S)[0]) < tol]  # only points on the union's boundary
    for k in range(12, 1, -1):
        ok = True
        for ang in (2 * np.pi / k, -2 * np.pi / k):
            c, s = math.cos(ang), math.sin(ang)
            R = S @ np.array([[c, -s], [s, c]]).T
            if np.max(np.abs(pr.union_sdf(p, R)[0])) >= tol:
                ok = False
                break
        if ok:
            return k
    return 1
