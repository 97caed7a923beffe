"""Reference evaluator: the same discrete model with plain loops and independent geometry.

Used only by tests and benchmarks to check the fast kernels (docs/model.md §9). Geometry
comes from shapely (polygons, circles, capsules: exact segment distances) and a separate
numerical method for ellipses; graph searches are plain Python (BFS, Dijkstra with a
heap); the energy minimum is a brute-force loop over free nodes and boundary points.
Requires shapely (the ``test`` extra).
"""
from __future__ import annotations

import heapq
import math
from collections import deque

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import LineString, Point, Polygon

from handopt.config import Constants, Resolution
from handopt.families.serial.design import PALM_CLEARANCE_ANGLE, SerialDesign
from handopt.families.serial.grids import command_seed, pose_grid, sample_commands

__all__ = ["reference_evaluate", "ReferenceGeometry"]


_ELL_T = np.linspace(0.0, 2 * np.pi, 2001)


def _seg_point_dist(px, py, p0, p1):
    d = p1 - p0
    dd = float(d @ d)
    t = np.clip(((px - p0[0]) * d[0] + (py - p0[1]) * d[1]) / dd, 0.0, 1.0) if dd > 0 else 0.0 * px
    return np.hypot(p0[0] + t * d[0] - px, p0[1] + t * d[1] - py)


class ReferenceGeometry:
    """Segment-to-object distances for a :class:`Shape` (object frame)."""

    def __init__(self, shape):
        self.circles = [(Point(c[0], c[1]), c[2]) for c in np.asarray(shape.circles)]
        self.capsules = [(LineString([(k[0], k[1]), (k[2], k[3])]), k[4]) for k in np.asarray(shape.capsules)]
        verts = np.asarray(shape.poly_vertices)
        offs = np.asarray(shape.poly_offsets)
        self.polys = [Polygon(verts[offs[i]:offs[i + 1]]) for i in range(len(offs) - 1)]
        self.ellipses = [tuple(e) for e in np.asarray(shape.ellipses)]

    def _ellipse_dist(self, a0, a1, e):
        """Segment–ellipse distance: minimise over the ellipse's boundary parameter."""
        cx, cy, a, b, ang = e
        c, s = math.cos(ang), math.sin(ang)
        to = lambda p: np.array([c * (p[0] - cx) + s * (p[1] - cy), -s * (p[0] - cx) + c * (p[1] - cy)])
        p0, p1 = to(a0), to(a1)
        # the segment meets the ellipse iff its image meets the unit disc (a quadratic in t)
        q0, dq = p0 / (a, b), (p1 - p0) / (a, b)
        dd = float(dq @ dq)
        t = min(1.0, max(0.0, -float(q0 @ dq) / dd)) if dd > 0 else 0.0
        if float((q0 + t * dq) @ (q0 + t * dq)) <= 1.0:
            return 0.0
        f = lambda u: float(_seg_point_dist(a * math.cos(u), b * math.sin(u), p0, p1))
        vals = _seg_point_dist(a * np.cos(_ELL_T), b * np.sin(_ELL_T), p0, p1)
        i = int(np.argmin(vals))
        h = _ELL_T[1] - _ELL_T[0]
        r = minimize_scalar(f, bounds=(_ELL_T[i] - h, _ELL_T[i] + h), method="bounded",
                            options={"xatol": 1e-13})
        return min(r.fun, float(vals[i]))

    def distance(self, a0, a1) -> float:
        seg = LineString([a0, a1]) if a0 != a1 else Point(a0)
        best = math.inf
        for p, R in self.circles:
            best = min(best, max(0.0, seg.distance(p) - R))
        for ls, r in self.capsules:
            best = min(best, max(0.0, seg.distance(ls) - r))
        for poly in self.polys:
            best = min(best, seg.distance(poly))
        for e in self.ellipses:
            best = min(best, self._ellipse_dist(a0, a1, e))
        return best

    def penetrates(self, a0, a1, r) -> bool:
        """Does the capsule a0–a1 of radius r come closer than r to the object?"""
        seg = LineString([a0, a1]) if a0 != a1 else Point(a0)
        for p, R in self.circles:
            if seg.distance(p) - R < r:
                return True
        for ls, rr in self.capsules:
            if seg.distance(ls) - rr < r:
                return True
        for poly in self.polys:
            if seg.distance(poly) < r:
                return True
        for e in self.ellipses:
            # bounding disc first: the exact distance is only needed near the ellipse
            if seg.distance(Point(e[0], e[1])) - max(e[2], e[3]) < r and self._ellipse_dist(a0, a1, e) < r:
                return True
        return False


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
                self.vals.append([constants.theta_min + (constants.theta_max - constants.theta_min) * i / (n - 1) for i in range(n)])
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

    def flat(self, idx):
        f = 0
        for i in idx:
            f = f * self.n + i
        return f

    def energies(self, geom: ReferenceGeometry, pose, cmd_nodes, iters):
        """(E list over cmd_nodes, feasible) with the object at finger-frame pose."""
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        to_obj = lambda p: (c * (p[0] - x) + s * (p[1] - y), -s * (p[0] - x) + c * (p[1] - y))
        r = self.c.r_link

        def penetrates(segs):
            return any(geom.penetrates(to_obj(a), to_obj(b), r) for a, b in segs)

        if penetrates([((0.0, 0.0), (self.design.palm, 0.0))]):
            return None, False
        col = {idx: penetrates(_fk(self.design, self.config(idx))) for idx in self.nodes}
        free = {idx for idx in self.nodes if self.adm[idx] and not col[idx]}
        if self.open not in free:
            return None, False
        comp = {self.open}
        dq = deque([self.open])
        while dq:
            i = dq.popleft()
            for a in range(self.k):
                for dn in (-1, 1):
                    j = list(i)
                    j[a] += dn
                    j = tuple(j)
                    if 0 <= j[a] < self.n and j in free and j not in comp:
                        comp.add(j)
                        dq.append(j)
        sources = [self.config(i) for i in comp]
        for i in comp:
            for a in range(self.k):
                for dn in (-1, 1):
                    j = list(i)
                    j[a] += dn
                    j = tuple(j)
                    if not (0 <= j[a] < self.n) or not self.adm[j] or not col[j]:
                        continue
                    th_ = self.config(i)
                    base, step = self.vals[a][i[a]], self.vals[a][j[a]] - self.vals[a][i[a]]
                    lo, hi = 0.0, 1.0
                    for _ in range(iters):
                        mid = 0.5 * (lo + hi)
                        th_[a] = base + mid * step
                        if penetrates(_fk(self.design, th_)[a:]):
                            hi = mid
                        else:
                            lo = mid
                    th_[a] = base + lo * step
                    sources.append(list(th_))
        out = []
        for node in cmd_nodes:
            cmd = self.config(np.unravel_index(node, (self.n,) * self.k))
            out.append(min(sum(w * abs(sv - cv) for w, sv, cv in zip(self.w, src, cmd)) for src in sources))
        return out, True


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


def _ball_radius(points):
    pts = [tuple(p) for p in points if not any(math.isnan(v) for v in p)]
    pts = np.array(sorted(set(pts)))
    if len(pts) == 0:
        return 0.0
    D = pts.shape[1]
    if len(pts) < D + 1 or np.linalg.matrix_rank(pts - pts.mean(0), tol=1e-7 * np.sqrt(len(pts)) * max(1e-300, np.abs(pts).max())) < D:
        return 0.0
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return 0.0
    centre = pts[hull.vertices].mean(0)
    best = math.inf
    for simplex in hull.simplices:
        P = pts[simplex]
        # facet normal from the null space of the edge vectors
        normal = np.linalg.svd(P[1:] - P[0])[2][-1]
        if normal @ (centre - P[0]) > 0:
            normal = -normal
        best = min(best, float(normal @ P[0]))  # distance of origin to the plane (signed)
    return best if best > 1e-7 * np.abs(pts).max() else 0.0


def reference_evaluate(design: SerialDesign, shape, res: Resolution, constants: Constants,
                       seed: int = 0, design_id: str = "") -> dict:
    """Metrics plus the full energy/wrench/caged arrays, computed the slow way."""
    fing = _Finger(design, constants, res.joint_samples)
    grid = pose_grid(res, shape.symmetry_order)
    nx, ny, nt = grid.shape
    if fing.open is None:
        return {"valid": False}
    prism = [k == "P" for k in design.topology]
    cmds = sample_commands(prism, res.joint_samples, res.commands, res.symmetric_fraction,
                           command_seed(seed, design_id))
    C = len(cmds)
    geoms = (ReferenceGeometry(shape), ReferenceGeometry(_mirror_shape(shape)))
    E = np.full((C, nx, ny, nt), np.inf)
    feas = np.zeros((nx, ny, nt), bool)
    for i, x in enumerate(grid.xs):
        for j, y in enumerate(grid.ys):
            for t, th in enumerate(grid.thetas):
                el, fl = fing.energies(geoms[0], (x + design.palm / 2, y, th), cmds[:, 0], res.boundary_iterations)
                er, fr = fing.energies(geoms[1], (-x + design.palm / 2, y, -th), cmds[:, 1], res.boundary_iterations)
                if fl and fr:
                    feas[i, j, t] = True
                    E[:, i, j, t] = np.array(el) + np.array(er)
    hx, hy, ht = grid.steps
    two_d = shape.symmetry_order == 0
    D = 2 if two_d else 3
    W = np.full((C, nx, ny, nt, D), np.nan)
    for i in range(nx):
        for j in range(ny):
            for t in range(nt):
                if not feas[i, j, t]:
                    continue
                nbrs = [((i - 1, j, t), (i + 1, j, t), hx), ((i, j - 1, t), (i, j + 1, t), hy)]
                if not two_d:
                    nbrs.append(((i, j, (t - 1) % nt), (i, j, (t + 1) % nt), ht))
                for c in range(C):
                    w = []
                    for (m, p, h) in nbrs:
                        ok = lambda q: 0 <= q[0] < nx and 0 <= q[1] < ny and feas[q]
                        if ok(m) and ok(p):
                            g = (E[(c,) + p] - E[(c,) + m]) / (2 * h)
                        elif ok(p):
                            g = (E[(c,) + p] - E[c, i, j, t]) / h
                        elif ok(m):
                            g = (E[c, i, j, t] - E[(c,) + m]) / h
                        else:
                            g = None
                        w.append(g)
                    if all(g is not None for g in w):
                        vec = [-w[0], -w[1]] + ([] if two_d else [-w[2] / shape.L])
                        W[c, i, j, t] = vec
    # minimax barrier: Dijkstra from the border with cost = max energy along the path
    B = np.full((C, nx, ny, nt), np.inf)
    for c in range(C):
        heap = []
        for i in range(nx):
            for j in range(ny):
                for t in range(nt):
                    if feas[i, j, t] and (i in (0, nx - 1) or j in (0, ny - 1)):
                        heap.append((E[c, i, j, t], (i, j, t)))
        heapq.heapify(heap)
        done = set()
        while heap:
            b, q = heapq.heappop(heap)
            if q in done:
                continue
            done.add(q)
            B[(c,) + q] = b
            i, j, t = q
            nb = [(i - 1, j, t), (i + 1, j, t), (i, j - 1, t), (i, j + 1, t)]
            if nt >= 2:
                nb.append((i, j, (t - 1) % nt))
            if nt >= 3:
                nb.append((i, j, (t + 1) % nt))
            for r in nb:
                if 0 <= r[0] < nx and 0 <= r[1] < ny and feas[r] and r not in done:
                    heapq.heappush(heap, (max(b, E[(c,) + r]), r))
    caged = np.zeros((C, nx, ny, nt), bool)
    for idx in np.ndindex(C, nx, ny, nt):
        if feas[idx[1:]] and B[idx] - E[idx] >= constants.eps_cage:
            caged[idx] = True
    radii, radii_c, cage_flags, feas_flags = [], [], [], []
    for i in range(nx):
        for j in range(ny):
            if not grid.test[i, j]:
                continue
            for t in range(nt):
                f = bool(feas[i, j, t])
                cg = f and bool(caged[:, i, j, t].any())
                r = _ball_radius(W[:, i, j, t]) if f else 0.0
                rc = _ball_radius(W[caged[:, i, j, t], i, j, t]) if cg else 0.0
                radii.append(r)
                radii_c.append(rc)
                cage_flags.append(cg)
                feas_flags.append(f)
    radii, radii_c = np.array(radii), np.array(radii_c)
    cage_flags, feas_flags = np.array(cage_flags), np.array(feas_flags)
    held = np.where(cage_flags, radii, 0.0)
    return {
        "valid": True,
        "E": E, "feasible": feas, "W": W, "B": B, "caged": caged,
        "manipulability": float(held.mean()),
        "manipulability_free": float(radii.mean()),
        "manipulability_caged": float(radii_c.mean()),
        "cageable_fraction": float(cage_flags.mean()),
        "feasible_fraction": float(feas_flags.mean()),
        "max_radius": float(held.max()),
    }
