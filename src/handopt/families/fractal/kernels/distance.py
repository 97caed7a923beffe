"""Compiled signed distance, gradient and Hessian of a packed shape at many points.

:func:`sdf2_kernel` is one pass over a shape's primitive arrays (circles, ellipses,
capsules, polygons; packed by :mod:`handopt.families.fractal.distance`) giving all three
in closed form: the Hessian of the distance to a curve of curvature κ at signed distance
s is κ/(1 + κ s)·t tᵀ, t the tangent (polygon vertices and capsule ends are κ = ∞).
Conventions as in :mod:`handopt.objects`: the minimum over the primitives, the outward
gradient. The public wrapper is :func:`handopt.families.fractal.distance.object_sdf2`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.jit import kernel

__all__: list[str] = []  # kernels only: the public wrapper is handopt.families.fractal.distance


@kernel
def _ell_closest(y0, y1, e0, e1):
    # Eberly, "Distance from a point to an ellipse" (2013); y ≥ 0, e0 ≥ e1 > 0
    if y1 > 0.0:
        if y0 > 0.0:
            z0, z1 = y0 / e0, y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g == 0.0:
                return y0, y1
            r0 = (e0 / e1) ** 2
            n0 = r0 * z0
            s0 = z1 - 1.0
            s1 = 0.0 if g < 0.0 else math.hypot(n0, z1) - 1.0
            s = 0.5 * (s0 + s1)
            for _ in range(200):
                s = 0.5 * (s0 + s1)
                if s == s0 or s == s1:
                    break
                gg = (n0 / (s + r0)) ** 2 + (z1 / (s + 1.0)) ** 2 - 1.0
                if gg > 0.0:
                    s0 = s
                elif gg < 0.0:
                    s1 = s
                else:
                    break
            return r0 * y0 / (s + r0), y1 / (s + 1.0)
        return 0.0, e1
    num, den = e0 * y0, e0 * e0 - e1 * e1
    if num < den:
        x = num / den
        return e0 * x, e1 * math.sqrt(max(1.0 - x * x, 0.0))
    return e0, 0.0


@kernel
def _seg(px, py, ax, ay, bx, by):
    # distance to a segment, closest point, and whether the closest point is an end
    ex, ey = bx - ax, by - ay
    l2 = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / l2 if l2 > 0.0 else 0.0
    end = t <= 0.0 or t >= 1.0
    t = min(max(t, 0.0), 1.0)
    qx, qy = ax + t * ex, ay + t * ey
    return math.hypot(px - qx, py - qy), qx, qy, end


@kernel
def sdf2_kernel(P, C, E, K, V, offs, out_s, out_g, out_S):
    for i in range(P.shape[0]):
        px, py = P[i, 0], P[i, 1]
        best = np.inf
        gx, gy = 1.0, 0.0
        curv = 0.0  # Hessian = curv · t tᵀ, t ⊥ g
        for c in range(C.shape[0]):
            dx, dy = px - C[c, 0], py - C[c, 1]
            r = math.hypot(dx, dy)
            s = r - C[c, 2]
            if s < best:
                best = s
                if r > 0.0:
                    gx, gy, curv = dx / r, dy / r, 1.0 / r
                else:
                    gx, gy, curv = 1.0, 0.0, 0.0
        for e in range(E.shape[0]):
            ca, sa = math.cos(E[e, 4]), math.sin(E[e, 4])
            dx, dy = px - E[e, 0], py - E[e, 1]
            ux, uy = ca * dx + sa * dy, -sa * dx + ca * dy
            a, b = E[e, 2], E[e, 3]
            if a >= b:
                qx, qy = _ell_closest(abs(ux), abs(uy), a, b)
            else:
                qy, qx = _ell_closest(abs(uy), abs(ux), b, a)
            qx, qy = math.copysign(qx, ux), math.copysign(qy, uy)
            d = math.hypot(ux - qx, uy - qy)
            inside = (ux / a) ** 2 + (uy / b) ** 2 < 1.0
            s = -d if inside else d
            if s < best:
                best = s
                nx, ny = qx / (a * a), qy / (b * b)
                nn = math.hypot(nx, ny)
                nx, ny = nx / nn, ny / nn
                kap = a * b / ((a * a * qy * qy / (b * b) + b * b * qx * qx / (a * a)) ** 1.5)
                den = 1.0 + kap * s
                curv = kap / den if den > 1e-9 else 0.0
                gx, gy = ca * nx - sa * ny, sa * nx + ca * ny
        for k in range(K.shape[0]):
            d, qx, qy, end = _seg(px, py, K[k, 0], K[k, 1], K[k, 2], K[k, 3])
            s = d - K[k, 4]
            if s < best:
                best = s
                if d > 0.0:
                    gx, gy = (px - qx) / d, (py - qy) / d
                    curv = 1.0 / d if end else 0.0
                else:
                    ex, ey = K[k, 2] - K[k, 0], K[k, 3] - K[k, 1]
                    le = math.hypot(ex, ey)
                    gx, gy, curv = (-ey / le, ex / le, 0.0) if le > 0.0 else (1.0, 0.0, 0.0)
        for p_ in range(offs.shape[0] - 1):
            o0, o1 = offs[p_], offs[p_ + 1]
            dmin = np.inf
            bx_ = by_ = 0.0
            bend = False
            bnx = bny = 0.0
            inside = False
            for j in range(o0, o1):
                jn = j + 1 if j + 1 < o1 else o0
                ax, ay, cx, cy = V[j, 0], V[j, 1], V[jn, 0], V[jn, 1]
                d, qx, qy, end = _seg(px, py, ax, ay, cx, cy)
                if d < dmin:
                    dmin, bx_, by_, bend = d, qx, qy, end
                    le = math.hypot(cx - ax, cy - ay)
                    bnx, bny = (cy - ay) / le, -(cx - ax) / le
                if (ay > py) != (cy > py):
                    if px < ax + (py - ay) * (cx - ax) / (cy - ay):
                        inside = not inside
            sg = -1.0 if inside else 1.0
            s = sg * dmin
            if s < best:
                best = s
                if dmin > 0.0:
                    gx, gy = sg * (px - bx_) / dmin, sg * (py - by_) / dmin
                    curv = sg / dmin if bend else 0.0
                else:
                    gx, gy, curv = bnx, bny, 0.0
        out_s[i] = best
        out_g[i, 0], out_g[i, 1] = gx, gy
        out_S[i, 0, 0] = curv * gy * gy
        out_S[i, 0, 1] = out_S[i, 1, 0] = -curv * gx * gy
        out_S[i, 1, 1] = curv * gx * gx
