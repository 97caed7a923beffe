"""The reference evaluator's model: geometry (shapely and a separate ellipse method), the
finger's grid, admissibility, open configuration and settling sources, with plain loops.

Used by :mod:`handopt.testing.reference` (the metrics) and
:mod:`handopt.testing.reference_gradients` (the exact gradients). Requires shapely.
"""
from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize_scalar
from shapely.geometry import LineString, Point, Polygon

from handopt.config import Constants
from handopt.families.serial.design import PALM_CLEARANCE_ANGLE, SerialDesign

__all__ = ["TIE_ENERGY", "ReferenceGeometry", "Source", "finger_pose", "to_object"]


_ELL_T = np.linspace(0.0, 2 * np.pi, 2001)

#: Sources whose energies differ by at most this (J) tie; the lowest source index wins.
#: Float sums of the same U in another order differ in the last bits (~1e-16 J), so an
#: exact comparison would let summation order pick the source of a tie.
TIE_ENERGY = 1e-12


def _seg_point_dist(px, py, p0, p1):
    d = p1 - p0
    dd = float(d @ d)
    t = np.clip(((px - p0[0]) * d[0] + (py - p0[1]) * d[1]) / dd, 0.0, 1.0) if dd > 0 else 0.0 * px
    return np.hypot(p0[0] + t * d[0] - px, p0[1] + t * d[1] - py)


def _ellipse_newton(u, a, b, p0, p1, span):
    """Polish the boundary parameter u of the ellipse point nearest the segment p0–p1.

    Brent's tolerance in u is √ε relative, which left up to 4e-15 m in the distance
    (measured on 1691 random segments): 4e-9 of a unit derivative in a 1e-6 central
    difference of the clearance (reference_gradients), more at smaller steps.
    Newton on φ(u) = ½|E(u) − S(u)|², S the segment point nearest E(u) (the foot of the
    perpendicular, or an end), converges to the last bit; it is kept only while it stays
    within ``span`` of the start (the scan's bracket).
    """
    d = p1 - p0
    dd = float(d @ d)
    nrm = np.array([-d[1], d[0]]) / math.sqrt(dd)
    u0 = u
    for _ in range(30):
        e = np.array([a * math.cos(u), b * math.sin(u)])
        e1 = np.array([-a * math.sin(u), b * math.cos(u)])  # E'(u); E''(u) = −E(u)
        t = float((e - p0) @ d) / dd
        if 0.0 < t < 1.0:
            r = float((e - p0) @ nrm)
            grad, hess = r * float(e1 @ nrm), float(e1 @ nrm) ** 2 - r * float(e @ nrm)
        else:
            v = e - (p0 if t <= 0.0 else p1)
            grad, hess = float(v @ e1), float(e1 @ e1) - float(v @ e)
        if hess <= 0.0:
            break
        step = grad / hess
        u -= step
        if abs(u - u0) > span:
            return u0
        if abs(step) <= 1e-16 * (1.0 + abs(u)):
            break
    return u


class ReferenceGeometry:
    """Segment-to-object distances for a :class:`Shape` (object frame)."""

    def __init__(self, shape):
        self.circles = [(Point(c[0], c[1]), c[2]) for c in np.asarray(shape.circles)]
        self.capsules = [(LineString([(k[0], k[1]), (k[2], k[3])]), k[4]) for k in np.asarray(shape.capsules)]
        verts = np.asarray(shape.poly_vertices)
        offs = np.asarray(shape.poly_offsets)
        self.polys = [Polygon(verts[offs[i]:offs[i + 1]]) for i in range(len(offs) - 1)]
        self.ellipses = [tuple(e) for e in np.asarray(shape.ellipses)]

    def _ellipse_dist(self, a0, a1, e, polish=True):
        """Segment–ellipse distance: minimise over the ellipse's boundary parameter
        (``polish``: to the last bit, see :func:`_ellipse_newton`)."""
        cx, cy, a, b, ang = e
        c, s = math.cos(ang), math.sin(ang)

        def to(p):
            return np.array([c * (p[0] - cx) + s * (p[1] - cy), -s * (p[0] - cx) + c * (p[1] - cy)])

        p0, p1 = to(a0), to(a1)
        # the segment meets the ellipse iff its image meets the unit disc (a quadratic in t)
        q0, dq = p0 / (a, b), (p1 - p0) / (a, b)
        dd = float(dq @ dq)
        t = min(1.0, max(0.0, -float(q0 @ dq) / dd)) if dd > 0 else 0.0
        if float((q0 + t * dq) @ (q0 + t * dq)) <= 1.0:
            return 0.0

        def f(u):
            return float(_seg_point_dist(a * math.cos(u), b * math.sin(u), p0, p1))

        vals = _seg_point_dist(a * np.cos(_ELL_T), b * np.sin(_ELL_T), p0, p1)
        i = int(np.argmin(vals))
        h = _ELL_T[1] - _ELL_T[0]
        r = minimize_scalar(f, bounds=(_ELL_T[i] - h, _ELL_T[i] + h), method="bounded",
                            options={"xatol": 1e-13})
        if not polish:
            return min(r.fun, float(vals[i]))
        # every candidate is the distance of an actual pair of points: the least is best
        return min(r.fun, float(vals[i]), f(_ellipse_newton(r.x, a, b, p0, p1, h)))

    def distance(self, a0, a1, below=math.inf, polish=True) -> float:
        """Distance from the segment a0–a1 to the object (0 where they meet).

        An ellipse whose bounding disc is ``below`` or farther is not solved for: it then
        counts with that disc's distance, a lower bound at least ``below`` (what
        :meth:`penetrates` needs). ``polish``: ellipse distances to the last bit.
        """
        seg = LineString([a0, a1]) if a0 != a1 else Point(a0)
        best = math.inf
        for p, R in self.circles:
            best = min(best, max(0.0, seg.distance(p) - R))
        for ls, r in self.capsules:
            best = min(best, max(0.0, seg.distance(ls) - r))
        for poly in self.polys:
            best = min(best, seg.distance(poly))
        for e in self.ellipses:
            bound = seg.distance(Point(e[0], e[1])) - max(e[2], e[3])
            best = min(best, bound if bound >= below else self._ellipse_dist(a0, a1, e, polish))
        return best

    def penetrates(self, a0, a1, r) -> bool:
        """Does the capsule a0–a1 of radius r come closer than r to the object?"""
        # unpolished ellipses: a crossing off by 4e-15 m moves no boundary point measurably
        return self.distance(a0, a1, below=r, polish=False) < r


def _fk(design, th):
    pts = [(0.0, 0.0)]
    alpha = math.pi / 2
    for j, kind in enumerate(design.topology):
        if kind == "R":
            alpha += design.phi[j] + th[j]
            ln = design.d[j]
        else:
            alpha += design.phi[j]
            ln = design.d[j] + th[j]
        x, y = pts[-1]
        pts.append((x + ln * math.cos(alpha), y + ln * math.sin(alpha)))
    return [(pts[j], pts[j + 1]) for j in range(len(design.topology))]


def to_object(pose):
    """The map of finger-frame points into the frame of the object at finger-frame ``pose``."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return lambda p: (c * (p[0] - x) + s * (p[1] - y), -s * (p[0] - x) + c * (p[1] - y))


def finger_pose(design: SerialDesign, pose_world, right: bool) -> tuple:
    """The world object pose as the finger sees it (docs/model.md §3): the left finger's
    base is at (−p/2, 0); the right finger sees the mirrored object at (−x + p/2, y, −θ)."""
    x, y, th = (float(v) for v in pose_world)
    return (-x + design.palm / 2, y, -th) if right else (x + design.palm / 2, y, th)


class Source(NamedTuple):
    """A configuration a finger can settle on (docs/model.md §3–§4).

    ``index`` is its place in the enumeration (the tie order); ``kind`` is ``"free"``
    (a free grid node of θ_open's component, ``node``) or ``"boundary"`` (the crossing on
    the edge from component node ``node`` along joint ``axis`` in direction ``dirn`` (±1)
    toward a penetrating admissible neighbour, at joint value ``value``); ``config`` is
    the full joint vector.
    """

    index: int
    kind: str
    node: tuple
    axis: int | None
    dirn: int | None
    value: float | None
    config: tuple


class _Finger:
    def __init__(self, design: SerialDesign, constants: Constants, n: int):
        self.design = design
        self.c = constants
        self.k = len(design.topology)
        self.n = n
        self.vals = []
        self.w = []
        for kind in design.topology:
            if kind == "R":
                span = constants.theta_max - constants.theta_min
                self.vals.append([constants.theta_min + span * i / (n - 1) for i in range(n)])
                self.w.append(constants.torque * constants.transmission)
            else:
                self.vals.append([constants.stroke * i / (n - 1) for i in range(n)])
                self.w.append(constants.force * constants.transmission)
        self.nodes = list(np.ndindex(*(n,) * self.k))
        palm = LineString([(0, 0), (design.palm, 0)])
        self.adm = {}
        for idx in self.nodes:
            segs = _fk(design, self.config(idx))
            (x0, y0), (x1, y1) = segs[0]
            ang = math.atan2(y1 - y0, x1 - x0)
            ok = math.cos(ang) <= math.cos(PALM_CLEARANCE_ANGLE) + 1e-12
            for s in segs[1:]:
                ok = ok and LineString(s).distance(palm) >= 2 * constants.r_link
            self.adm[idx] = ok
        nominal = [0.0 if kind == "P" else constants.theta_max for kind in design.topology]
        best, self.open = math.inf, None
        for idx in self.nodes:  # C-order: the first minimum is the lowest flat index
            if not self.adm[idx]:
                continue
            u = sum(w * abs(v - c) for w, v, c in zip(self.w, self.config(idx), nominal))
            if self.open is None or u < best - 1e-12 * max(1.0, best):
                best, self.open = u, idx

    def config(self, idx):
        return [self.vals[j][i] for j, i in enumerate(idx)]

    def neighbours(self, i):
        """(axis, direction, node) of the grid neighbours of node ``i``: axis by axis,
        direction −1 before +1 (the tie order of :meth:`sources`)."""
        for a in range(self.k):
            for dn in (-1, 1):
                if 0 <= i[a] + dn < self.n:
                    yield a, dn, i[:a] + (i[a] + dn,) + i[a + 1:]

    def penetrates(self, geom: ReferenceGeometry, pose, segs) -> bool:
        """Does any of the finger-frame segments ``segs`` penetrate the object at ``pose``?"""
        to_obj = to_object(pose)
        return any(geom.penetrates(to_obj(a), to_obj(b), self.c.r_link) for a, b in segs)

    def sources(self, geom: ReferenceGeometry, pose, iters):
        """Every configuration the finger can settle on with the object at finger-frame
        ``pose``, in the tie order: the free nodes of θ_open's component in C order, then
        the boundary points, by component node in C order, then joint axis, then
        direction −1 before +1. None when the pose is infeasible for this finger."""
        if self.penetrates(geom, pose, [((0.0, 0.0), (self.design.palm, 0.0))]):
            return None
        col = {idx: self.penetrates(geom, pose, _fk(self.design, self.config(idx))) for idx in self.nodes}
        free = {idx for idx in self.nodes if self.adm[idx] and not col[idx]}
        if self.open not in free:
            return None
        comp = {self.open}
        dq = deque([self.open])
        while dq:
            for _, _, j in self.neighbours(dq.popleft()):
                if j in free and j not in comp:
                    comp.add(j)
                    dq.append(j)
        order = sorted(comp)  # tuples sort as C-order flat indices
        out = [Source(s, "free", i, None, None, None, tuple(self.config(i))) for s, i in enumerate(order)]
        for i in order:
            for a, dn, j in self.neighbours(i):
                if not self.adm[j] or not col[j]:
                    continue
                th_ = self.config(i)
                base, step = self.vals[a][i[a]], self.vals[a][j[a]] - self.vals[a][i[a]]
                lo, hi = 0.0, 1.0
                for _ in range(iters):
                    mid = 0.5 * (lo + hi)
                    th_[a] = base + mid * step
                    # links before a do not move along this edge (and are clear at i)
                    if self.penetrates(geom, pose, _fk(self.design, th_)[a:]):
                        hi = mid
                    else:
                        lo = mid
                th_[a] = base + lo * step
                out.append(Source(len(out), "boundary", i, a, dn, th_[a], tuple(th_)))
        return out

    def energies(self, geom: ReferenceGeometry, pose, cmd_nodes, iters, return_sources=False):
        """Settled energies with the object at finger-frame ``pose``.

        Returns ``(E list over cmd_nodes, feasible)`` (``(None, False)`` when infeasible);
        with ``return_sources`` also the argmin :class:`Source` of each command: the
        lowest-index source within :data:`TIE_ENERGY` of the minimum (the order of
        :meth:`sources`). E itself is the exact minimum.
        """
        srcs = self.sources(geom, pose, iters)
        if srcs is None:
            return (None, False, None) if return_sources else (None, False)
        out, arg = [], []
        for node in cmd_nodes:
            cmd = self.config(np.unravel_index(node, (self.n,) * self.k))
            u = [sum(w * abs(sv - cv) for w, sv, cv in zip(self.w, s.config, cmd)) for s in srcs]
            e = min(u)
            out.append(e)
            arg.append(next(s for s, v in zip(srcs, u) if v <= e + TIE_ENERGY))
        return (out, True, arg) if return_sources else (out, True)


def _mirror_shape(shape):
    from types import SimpleNamespace

    verts = np.asarray(shape.poly_vertices, float).copy()
    offs = np.asarray(shape.poly_offsets)
    verts[:, 0] *= -1
    for i in range(len(offs) - 1):
        verts[offs[i]:offs[i + 1]] = verts[offs[i]:offs[i + 1]][::-1].copy()
    circ = np.asarray(shape.circles, float).copy()
    circ[:, 0] *= -1
    ell = np.asarray(shape.ellipses, float).copy()
    ell[:, 0] *= -1
    ell[:, 4] *= -1
    cap = np.asarray(shape.capsules, float).copy()
    cap[:, [0, 2]] *= -1
    return SimpleNamespace(circles=circ, ellipses=ell, capsules=cap, poly_vertices=verts, poly_offsets=offs)
