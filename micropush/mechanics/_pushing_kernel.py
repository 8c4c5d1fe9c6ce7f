"""Compiled sample loop of the simulated pushing world (numba, no I/O).

Model (see :mod:`micropush.mechanics.pushing` for the documented Python front end):
rigid convex bodies on point supports with Coulomb friction, a compliant pusher tip,
compliant body-body and body-wall contacts. A body is either *stuck* (it holds while
the applied wrench lies inside its static limit surface, whose size grows with the time
stuck: contact ageing) or *slipping* along the limit-surface normal of the applied
wrench, with kinetic friction, its own inertia and a little damping, until its velocity
returns to zero and it sticks again. Stick-slip, break-away peaks, separation and
contact loss all follow from that.

Array layouts (nb bodies, ns supports, nv vertices, nw walls):
    body_f[nb, 10]: x, y, theta, vx, vy, omega, age (s stuck), spare x3
    body_i[nb, 2]:  slipping flag, touching another part or a wall (last sample)
    body_p[nb, 6]:  mass, inertia, L (char. length), 2 zeta sqrt(mass) (the tip damper's
                    coefficient per sqrt(N/m) of contact stiffness), static_ratio0, ageing
    sup_i[ns]: body of each support (body b owns sstart[b] .. sstart[b] + scount[b]);
    sup_f[ns, 4]: px, py (object frame), load (N), mu_k
    verts[nv, 2] (object frame, CCW), vstart[nb], vcount[nb]
    walls[nw, 5]: px, py, nx, ny (unit, free side), mu
    tip_f[4]: s (along the contact edge), prev base x, prev base y, spare
    tip_i[2]: body in contact (-1 none), edge
    field arrays: fk[M, 2] (1/m), fw[M] (rad/s), fphi[M], famp[M] (broad half, then fine
    half); jm[ns] jump factors; fbroad[ns] the broad part's last value;
    ak[ns] current kinetic friction magnitudes (N); qwarm[nb, 3] scaled warm starts
    jumps: jt[J] times, js[J] support, jf[J] factor; counters[2]: sample count, jump ptr
    par: the scalar parameters, by the slots of :data:`PAR`: dt, kx, ky, mu_c, k_obj,
         mu_obj, field_every, nsub (tip only), ageing_time, v_reg, field_norm, v_stick
         (unused), nsub_touch (parts touching each other)

The kernels take these arrays as one :class:`WorldArrays` (read by name) and their work
arrays as one :class:`Scratch`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from micropush.mechanics._kernels import gauge
from micropush.slots import slots

__all__ = ["PAR", "Scratch", "WorldArrays", "make_scratch", "step_block", "world_sample"]

_F = npt.NDArray[np.float64]
_I = npt.NDArray[np.int64]

#: The slots of the world's scalar parameters (``WorldArrays.par``).
PAR = slots(
    "WorldParams",
    "dt kx ky mu_c k_obj mu_obj field_every nsub ageing_time v_reg field_norm v_stick nsub_touch",
)


class WorldArrays(NamedTuple):
    """The world's state and parameter arrays (see the module docstring); the kernels
    update them in place."""

    body_f: _F
    body_i: _I
    body_p: _F
    sup_i: _I
    sstart: _I
    scount: _I
    sup_f: _F
    verts: _F
    vstart: _I
    vcount: _I
    walls: _F
    tip_f: _F
    tip_i: _I
    fk: _F
    fw: _F
    fphi: _F
    famp: _F
    jm: _F
    ak: _F
    fbroad: _F
    qwarm: _F
    jt: _F
    js: _I
    jf: _F
    counters: _I
    par: _F


class Scratch(NamedTuple):
    """The work arrays of :func:`world_sample` (:func:`make_scratch`): the wrench on each
    body, whether each touches another part or a wall, the supports' arms and friction
    magnitudes (stuck, and slipping per body), the slipping bodies' support counts, a
    3-vector."""

    w: _F
    touch: _I
    rx: _F
    ry: _F
    a: _F
    srx: _F
    sry: _F
    sa: _F
    mb: _I
    qtmp: _F


@njit(cache=True, inline="always")
def _update_friction(
    body_f, sup_i, sup_f, fk, fw, fphi, famp, jm, ak, fbroad, t, field_norm, broad_too
):
    """Friction magnitude of every support from the field at its world position.

    The first half of the modes is the broad, drifting component (refreshed only when
    ``broad_too``), the second half the fine static roughness."""
    half = fk.shape[0] // 2
    for i in range(sup_i.shape[0]):
        b = sup_i[i]
        c = math.cos(body_f[b, 2])
        s = math.sin(body_f[b, 2])
        x = body_f[b, 0] + c * sup_f[i, 0] - s * sup_f[i, 1]
        y = body_f[b, 1] + s * sup_f[i, 0] + c * sup_f[i, 1]
        if broad_too:
            acc = 0.0
            for j in range(half):
                acc += famp[j] * math.cos(fk[j, 0] * x + fk[j, 1] * y + fw[j] * t + fphi[j])
            fbroad[i] = acc
        acc = fbroad[i]
        for j in range(half, fk.shape[0]):
            acc += famp[j] * math.cos(fk[j, 0] * x + fk[j, 1] * y + fw[j] * t + fphi[j])
        ak[i] = sup_f[i, 3] * sup_f[i, 2] * jm[i] * math.exp(acc - field_norm)


@njit(cache=True, inline="always")
def _to_body(body_f, b, x, y):
    c = math.cos(body_f[b, 2])
    s = math.sin(body_f[b, 2])
    dx = x - body_f[b, 0]
    dy = y - body_f[b, 1]
    return c * dx + s * dy, -s * dx + c * dy


@njit(cache=True, inline="always")
def _inside_depth(verts, v0, vn, px, py):
    """Penetration depth of body-frame point p into a CCW convex polygon (<=0: outside)."""
    depth = math.inf
    edge = -1
    for e in range(vn):
        ax = verts[v0 + e, 0]
        ay = verts[v0 + e, 1]
        bx = verts[v0 + (e + 1) % vn, 0]
        by = verts[v0 + (e + 1) % vn, 1]
        ex = bx - ax
        ey = by - ay
        ln = math.sqrt(ex * ex + ey * ey)
        # inward distance from edge e
        d = (ex * (py - ay) - ey * (px - ax)) / ln
        if d < depth:
            depth = d
            edge = e
    return depth, edge


@njit(cache=True, inline="always")
def _add_wrench(w, b, body_f, px, py, fx, fy):
    w[b, 0] += fx
    w[b, 1] += fy
    w[b, 2] += (px - body_f[b, 0]) * fy - (py - body_f[b, 1]) * fx


@njit(cache=True, inline="always")
def _tip_force(body_f, body_i, body_p, verts, vstart, vcount, tip_f, tip_i, bx, by, vbx, vby, par):
    """Update the tip contact for base (bx, by) moving at (vbx, vby) m/s.

    Returns the force on the body (N), the contact point (m) and the cantilever's spring
    force (N, what the sensor measures). While the touched part slips, a damper parallel
    to the cantilever's springs acts on the velocity of the base relative to the part's
    contact point (the release of the tip after a slip); it never pulls, and it vanishes
    when the part follows the pusher, so steady pushing is not slowed by it.
    """
    kx = par[PAR.kx]
    ky = par[PAR.ky]
    mu_c = par[PAR.mu_c]
    nb = body_f.shape[0]
    if tip_i[0] < 0:
        pbx = tip_f[1]
        pby = tip_f[2]
        for b in range(nb):
            v0 = vstart[b]
            vn = vcount[b]
            lx, ly = _to_body(body_f, b, bx, by)
            depth, emin = _inside_depth(verts, v0, vn, lx, ly)
            if depth <= 0.0:
                continue
            ox, oy = _to_body(body_f, b, pbx, pby)
            edge = emin
            for e in range(vn):
                ax = verts[v0 + e, 0]
                ay = verts[v0 + e, 1]
                ex = verts[v0 + (e + 1) % vn, 0] - ax
                ey = verts[v0 + (e + 1) % vn, 1] - ay
                if ex * (oy - ay) - ey * (ox - ax) < 0.0:
                    # previous point outside edge e: entered through it if crossing lies on it
                    dx = lx - ox
                    dy = ly - oy
                    den = ex * dy - ey * dx
                    if den != 0.0:
                        u = (ex * (ay - oy) - ey * (ax - ox)) / den
                        sx = ox + u * dx - ax
                        sy = oy + u * dy - ay
                        s_e = (sx * ex + sy * ey) / (ex * ex + ey * ey)
                        if 0.0 <= s_e <= 1.0:
                            edge = e
                            break
            ax = verts[v0 + edge, 0]
            ay = verts[v0 + edge, 1]
            ex = verts[v0 + (edge + 1) % vn, 0] - ax
            ey = verts[v0 + (edge + 1) % vn, 1] - ay
            ln = math.sqrt(ex * ex + ey * ey)
            s = ((lx - ax) * ex + (ly - ay) * ey) / ln
            tip_i[0] = b
            tip_i[1] = edge
            tip_f[0] = min(max(s, 0.0), ln)
            break
    tip_f[1] = bx
    tip_f[2] = by
    b = tip_i[0]
    if b < 0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    edge = tip_i[1]
    v0 = vstart[b]
    vn = vcount[b]
    ax = verts[v0 + edge, 0]
    ay = verts[v0 + edge, 1]
    ex = verts[v0 + (edge + 1) % vn, 0] - ax
    ey = verts[v0 + (edge + 1) % vn, 1] - ay
    ln = math.sqrt(ex * ex + ey * ey)
    c = math.cos(body_f[b, 2])
    sn = math.sin(body_f[b, 2])
    tx = (c * ex - sn * ey) / ln
    ty = (sn * ex + c * ey) / ln
    nx = -ty  # inward normal of a CCW edge
    ny = tx
    slipping = body_i[b, 0] == 1
    damp = body_p[b, 3] if slipping else 0.0
    dvn = 0.0
    dvt = 0.0
    for it in range(3):
        s = tip_f[0]
        cbx = ax + s * ex / ln
        cby = ay + s * ey / ln
        cx = body_f[b, 0] + c * cbx - sn * cby
        cy = body_f[b, 1] + sn * cbx + c * cby
        fx = kx * (bx - cx)
        fy = ky * (by - cy)
        fn = fx * nx + fy * ny
        if fn <= 0.0:
            tip_i[0] = -1
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        if damp > 0.0 and it == 0:
            # the relative velocity at the contact point found first: the slide along
            # the edge below stays a linear solve, exact on the cone
            vpx = body_f[b, 3] - body_f[b, 5] * (cy - body_f[b, 1])
            vpy = body_f[b, 4] + body_f[b, 5] * (cx - body_f[b, 0])
            dx = damp * math.sqrt(kx) * (vbx - vpx)
            dy = damp * math.sqrt(ky) * (vby - vpy)
            dvn = dx * nx + dy * ny
            dvt = dx * tx + dy * ty
        dn = max(dvn, -fn)
        ft = fx * tx + fy * ty + dvt
        if abs(ft) <= mu_c * (fn + dn) * (1.0 + 1e-12):
            return fx + dn * nx + dvt * tx, fy + dn * ny + dvt * ty, cx, cy, fx, fy
        sg = 1.0 if ft > 0.0 else -1.0
        ktt = kx * tx * tx + ky * ty * ty
        knt = kx * nx * tx + ky * ny * ty
        den = ktt - sg * mu_c * knt
        if den <= 0.0:
            den = ktt
        s_new = s + (ft - sg * mu_c * (fn + dn)) / den
        if s_new < 0.0 or s_new > ln:
            tip_i[0] = -1
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        tip_f[0] = s_new
    return fx + dn * nx + dvt * tx, fy + dn * ny + dvt * ty, cx, cy, fx, fy


@njit(cache=True, inline="always")
def _vertex_world(body_f, verts, b, k):
    c = math.cos(body_f[b, 2])
    s = math.sin(body_f[b, 2])
    return (
        body_f[b, 0] + c * verts[k, 0] - s * verts[k, 1],
        body_f[b, 1] + s * verts[k, 0] + c * verts[k, 1],
    )


@njit(cache=True, inline="always")
def _extent(body_f, verts, vstart, vcount, b, nx, ny):
    lo = math.inf
    hi = -math.inf
    for k in range(vstart[b], vstart[b] + vcount[b]):
        px, py = _vertex_world(body_f, verts, b, k)
        d = px * nx + py * ny
        lo = min(lo, d)
        hi = max(hi, d)
    return lo, hi


@njit(cache=True, inline="always")
def _press(body_f, w, touch, src, dst, px, py, nx, ny, depth, k_obj, mu_obj, v_reg):
    """Vertex (px, py) of ``src`` pressed ``depth`` into ``dst``; n points out of dst."""
    fn = k_obj * depth
    vsx = body_f[src, 3] - body_f[src, 5] * (py - body_f[src, 1])
    vsy = body_f[src, 4] + body_f[src, 5] * (px - body_f[src, 0])
    vdx = body_f[dst, 3] - body_f[dst, 5] * (py - body_f[dst, 1])
    vdy = body_f[dst, 4] + body_f[dst, 5] * (px - body_f[dst, 0])
    vt = (vsx - vdx) * -ny + (vsy - vdy) * nx
    ft = -mu_obj * fn * math.tanh(vt / v_reg)
    fx = fn * nx - ft * ny
    fy = fn * ny + ft * nx
    _add_wrench(w, src, body_f, px, py, fx, fy)
    _add_wrench(w, dst, body_f, px, py, -fx, -fy)
    touch[src] = 1
    touch[dst] = 1


@njit(cache=True, inline="always")
def _pair_contact(body_f, verts, vstart, vcount, b, m, k_obj, mu_obj, v_reg, w, touch):
    """Compliant contact of two convex bodies along their axis of least overlap.

    The separating-axis test over both polygons' edge normals finds whether they
    overlap and, if so, the direction that separates them with the least motion; each
    vertex of one body inside the other is pushed out along that axis by a spring.
    """
    best = math.inf
    bnx = 0.0
    bny = 0.0
    for body in (b, m):
        c = math.cos(body_f[body, 2])
        sn = math.sin(body_f[body, 2])
        v0 = vstart[body]
        vn = vcount[body]
        for e in range(vn):
            ex = verts[v0 + (e + 1) % vn, 0] - verts[v0 + e, 0]
            ey = verts[v0 + (e + 1) % vn, 1] - verts[v0 + e, 1]
            ln = math.sqrt(ex * ex + ey * ey)
            nx = (c * ey + sn * ex) / ln
            ny = (sn * ey - c * ex) / ln
            lo_b, hi_b = _extent(body_f, verts, vstart, vcount, b, nx, ny)
            lo_m, hi_m = _extent(body_f, verts, vstart, vcount, m, nx, ny)
            overlap = min(hi_b, hi_m) - max(lo_b, lo_m)
            if overlap <= 0.0:
                return
            if overlap < best:
                best = overlap
                bnx = nx
                bny = ny
    # orient the axis from m towards b
    if (body_f[b, 0] - body_f[m, 0]) * bnx + (body_f[b, 1] - body_f[m, 1]) * bny < 0.0:
        bnx = -bnx
        bny = -bny
    lo_b, hi_b = _extent(body_f, verts, vstart, vcount, b, bnx, bny)
    lo_m, hi_m = _extent(body_f, verts, vstart, vcount, m, bnx, bny)
    for k in range(vstart[b], vstart[b] + vcount[b]):
        px, py = _vertex_world(body_f, verts, b, k)
        lx, ly = _to_body(body_f, m, px, py)
        inside, _ = _inside_depth(verts, vstart[m], vcount[m], lx, ly)
        if inside > 0.0:
            depth = hi_m - (px * bnx + py * bny)
            if depth > 0.0:
                _press(body_f, w, touch, b, m, px, py, bnx, bny, depth, k_obj, mu_obj, v_reg)
    for k in range(vstart[m], vstart[m] + vcount[m]):
        px, py = _vertex_world(body_f, verts, m, k)
        lx, ly = _to_body(body_f, b, px, py)
        inside, _ = _inside_depth(verts, vstart[b], vcount[b], lx, ly)
        if inside > 0.0:
            depth = (px * bnx + py * bny) - lo_b
            if depth > 0.0:
                _press(body_f, w, touch, m, b, px, py, -bnx, -bny, depth, k_obj, mu_obj, v_reg)


@njit(cache=True, inline="always")
def _contacts(
    body_f,
    body_i,
    body_p,
    verts,
    vstart,
    vcount,
    walls,
    tip_f,
    tip_i,
    bx,
    by,
    vbx,
    vby,
    par,
    w,
    touch,
):
    """Total contact wrench on every body (into w); returns the tip's force on the part and
    the cantilever's spring force (N); touch[b] marks a part touching another object or a
    wall."""
    nb = body_f.shape[0]
    k_obj = par[PAR.k_obj]
    mu_obj = par[PAR.mu_obj]
    v_reg = par[PAR.v_reg]
    for b in range(nb):
        w[b, 0] = 0.0
        w[b, 1] = 0.0
        w[b, 2] = 0.0
        touch[b] = 0
    fx, fy, cx, cy, sx, sy = _tip_force(
        body_f, body_i, body_p, verts, vstart, vcount, tip_f, tip_i, bx, by, vbx, vby, par
    )
    if tip_i[0] >= 0:
        _add_wrench(w, tip_i[0], body_f, cx, cy, fx, fy)
    if walls.shape[0] == 0 and nb == 1:
        return fx, fy, sx, sy
    for b in range(nb):
        cb = math.cos(body_f[b, 2])
        sb = math.sin(body_f[b, 2])
        for k in range(vstart[b], vstart[b] + vcount[b]):
            px = body_f[b, 0] + cb * verts[k, 0] - sb * verts[k, 1]
            py = body_f[b, 1] + sb * verts[k, 0] + cb * verts[k, 1]
            for j in range(walls.shape[0]):
                nx = walls[j, 2]
                ny = walls[j, 3]
                d = (walls[j, 0] - px) * nx + (walls[j, 1] - py) * ny
                if d > 0.0:
                    fn = k_obj * d
                    tx = -ny
                    ty = nx
                    # vertex velocity from the body's slip twist
                    vx = body_f[b, 3] - body_f[b, 5] * (py - body_f[b, 1])
                    vy = body_f[b, 4] + body_f[b, 5] * (px - body_f[b, 0])
                    vt = vx * tx + vy * ty
                    ft = -walls[j, 4] * fn * math.tanh(vt / v_reg)
                    _add_wrench(w, b, body_f, px, py, fn * nx + ft * tx, fn * ny + ft * ty)
                    touch[b] = 1
    for b in range(nb):
        for m in range(b + 1, nb):
            _pair_contact(body_f, verts, vstart, vcount, b, m, k_obj, mu_obj, v_reg, w, touch)
    return fx, fy, sx, sy


@njit(cache=True, inline="always")
def _support_arrays(body_f, sstart, scount, sup_f, ak, b, rx, ry, a):
    """World offsets (from the CM) and kinetic magnitudes of body b's supports."""
    c = math.cos(body_f[b, 2])
    s = math.sin(body_f[b, 2])
    n = scount[b]
    i0 = sstart[b]
    for j in range(n):
        i = i0 + j
        rx[j] = c * sup_f[i, 0] - s * sup_f[i, 1]
        ry[j] = s * sup_f[i, 0] + c * sup_f[i, 1]
        a[j] = ak[i]
    return n


@njit(cache=True, inline="always")
def _start_slip(body_f, body_p, b, q_scaled, v_start):
    """Set a tiny initial velocity along the scaled limit-surface normal q_scaled."""
    L = body_p[b, 2]
    vx = q_scaled[0]
    vy = q_scaled[1]
    om = q_scaled[2] / L
    rg2 = body_p[b, 1] / body_p[b, 0]
    nrm = math.sqrt(vx * vx + vy * vy + om * om * rg2)
    body_f[b, 3] = v_start * vx / nrm
    body_f[b, 4] = v_start * vy / nrm
    body_f[b, 5] = v_start * om / nrm


@njit(cache=True, inline="always")
def _prox_objective(rx, ry, a, n, L, mass, it, sx, sy, sw, h, eps2, v0, v1, v2):
    """1/2 |v - v*|_M^2 + h * sum a_i |v_i| in scaled units (see _slip_substep)."""
    f = 0.5 * (mass * ((v0 - sx) ** 2 + (v1 - sy) ** 2) + it * (v2 - sw) ** 2)
    for i in range(n):
        ux = v0 - v2 * ry[i] / L
        uy = v1 + v2 * rx[i] / L
        f += h * a[i] * math.sqrt(ux * ux + uy * uy + eps2)
    return f


@njit(cache=True)
def _slip_substep(body_f, body_p, b, rx, ry, a, n, wx, wy, wt, h, qtmp, iters):
    """One step of a slipping body, implicit in its support friction.

    The contact wrench (wx, wy, wt) acts explicitly; Coulomb friction is the
    proximal step of the friction power: the new velocity minimises
    ``1/2 |v - v*|_M^2 + h * sum a_i |v_i|``, whose minimiser is exactly zero when the
    supports can stop the body within the step (it sticks again). Unconditionally
    stable, and no chatter at pivots. Returns False when the body sticks.
    """
    mass = body_p[b, 0]
    inertia = body_p[b, 1]
    L = body_p[b, 2]
    # velocity without friction, in scaled units (omega~ = L omega, I~ = I / L^2)
    sx = body_f[b, 3] + h * wx / mass
    sy = body_f[b, 4] + h * wy / mass
    sw = (body_f[b, 5] + h * wt / inertia) * L
    it = inertia / (L * L)
    asum = 0.0
    for i in range(n):
        asum += a[i]
    eps2 = (1e-9 * (abs(sx) + abs(sy) + abs(sw)) + 1e-30) ** 2
    # warm start: the velocity before the step (friction changes it little per step)
    v0 = body_f[b, 3]
    v1 = body_f[b, 4]
    v2 = body_f[b, 5] * L

    f0 = _prox_objective(rx, ry, a, n, L, mass, it, sx, sy, sw, h, eps2, v0, v1, v2)
    fscale = h * asum * (abs(sx) + abs(sy) + abs(sw)) + 1e-300
    # from the previous step's velocity Newton is already in its quadratic region:
    # ``iters`` iterations (1 for the soft tip alone, 2 with stiff part-part contacts);
    # a slip that has just started gets up to 8
    warm = v0 * v0 + v1 * v1 + v2 * v2 > 0.0
    for _ in range(iters if warm else 8):
        g0 = mass * (v0 - sx)
        g1 = mass * (v1 - sy)
        g2 = it * (v2 - sw)
        h00 = mass
        h11 = mass
        h22 = it
        h01 = 0.0
        h02 = 0.0
        h12 = 0.0
        for i in range(n):
            px = rx[i] / L
            py = ry[i] / L
            ux = v0 - v2 * py
            uy = v1 + v2 * px
            si = math.sqrt(ux * ux + uy * uy + eps2)
            k = h * a[i]
            ex = ux / si
            ey = uy / si
            g0 += k * ex
            g1 += k * ey
            g2 += k * (-py * ex + px * ey)
            cxx = k * (1.0 - ex * ex) / si
            cxy = -k * ex * ey / si
            cyy = k * (1.0 - ey * ey) / si
            # J = [[1, 0, -py], [0, 1, px]]
            h00 += cxx
            h01 += cxy
            h11 += cyy
            h02 += -py * cxx + px * cxy
            h12 += -py * cxy + px * cyy
            h22 += py * py * cxx - 2.0 * px * py * cxy + px * px * cyy
        # solve H d = -g (3x3, symmetric positive definite)
        m00 = h11 * h22 - h12 * h12
        m01 = h02 * h12 - h01 * h22
        m02 = h01 * h12 - h02 * h11
        det = h00 * m00 + h01 * m01 + h02 * m02
        m11 = h00 * h22 - h02 * h02
        m12 = h01 * h02 - h00 * h12
        m22 = h00 * h11 - h01 * h01
        d0 = -(m00 * g0 + m01 * g1 + m02 * g2) / det
        d1 = -(m01 * g0 + m11 * g1 + m12 * g2) / det
        d2 = -(m02 * g0 + m12 * g1 + m22 * g2) / det
        slope = g0 * d0 + g1 * d1 + g2 * d2
        # Newton decrement: stop once the predicted gain is negligible
        if -slope <= 1e-9 * fscale:
            break
        t = 1.0
        for _ls in range(20):
            f1 = _prox_objective(
                rx,
                ry,
                a,
                n,
                L,
                mass,
                it,
                sx,
                sy,
                sw,
                h,
                eps2,
                v0 + t * d0,
                v1 + t * d1,
                v2 + t * d2,
            )
            if f1 <= f0 + 1e-4 * t * slope:
                break
            t *= 0.5
        v0 += t * d0
        v1 += t * d1
        v2 += t * d2
        f0 = f1
    # near zero the smoothed problem cannot say "stop": decide it exactly, by whether
    # the impulse that stops the body lies inside the kinetic limit surface
    if mass * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2 * it / mass) < 1e-2 * h * asum:
        qtmp[0] = v0
        qtmp[1] = v1
        qtmp[2] = v2
        g = gauge(rx[:n], ry[:n], a[:n], L, mass * sx / h, mass * sy / h, it * sw * L / h, qtmp, 6)
        if g <= 1.0:
            body_f[b, 3] = 0.0
            body_f[b, 4] = 0.0
            body_f[b, 5] = 0.0
            return False
    om = v2 / L
    body_f[b, 3] = v0
    body_f[b, 4] = v1
    body_f[b, 5] = om
    body_f[b, 0] += h * v0
    body_f[b, 1] += h * v1
    body_f[b, 2] += h * om
    return True


@njit(cache=True)
def make_scratch(nb, ns):
    """Work arrays of :func:`world_sample` for nb bodies and ns supports."""
    return Scratch(
        np.zeros((nb, 3)),
        np.zeros(nb, np.int64),
        np.empty(ns),
        np.empty(ns),
        np.empty(ns),
        np.empty((nb, ns)),
        np.empty((nb, ns)),
        np.empty((nb, ns)),
        np.zeros(nb, np.int64),
        np.zeros(3),
    )


@njit(cache=True, inline="always")
def world_sample(world, scratch, sample, b1x, b1y):
    """Advance the world by one sample, the pusher base moving to (b1x, b1y) (m).

    ``world`` is the :class:`WorldArrays` (see the module docstring and
    :meth:`~micropush.mechanics.pushing.PushingWorld.state_arrays`), ``scratch`` the work
    arrays of :func:`make_scratch`, and ``sample`` the number of samples stepped before
    this one, so time is exact whatever the block sizes. Returns the tip's force on the
    part and the cantilever's spring force (N, x and y); poses, contact and slip flags are
    read from the state arrays. It is inlined into the loops that call it.
    """
    body_f, body_i, body_p = world.body_f, world.body_i, world.body_p
    sup_i, sstart, scount, sup_f = world.sup_i, world.sstart, world.scount, world.sup_f
    verts, vstart, vcount, walls = world.verts, world.vstart, world.vcount, world.walls
    tip_f, tip_i = world.tip_f, world.tip_i
    fk, fw, fphi, famp, jm, ak = world.fk, world.fw, world.fphi, world.famp, world.jm, world.ak
    fbroad, qwarm, jt, js, jf = world.fbroad, world.qwarm, world.jt, world.js, world.jf
    counters, par = world.counters, world.par
    w, touch, rx, ry, a = scratch.w, scratch.touch, scratch.rx, scratch.ry, scratch.a
    srx, sry, sa, mb, qtmp = scratch.srx, scratch.sry, scratch.sa, scratch.mb, scratch.qtmp
    nb = body_f.shape[0]
    dt = par[PAR.dt]
    field_every = int(par[PAR.field_every])
    nsub = int(par[PAR.nsub])
    nsub_touch = int(par[PAR.nsub_touch])
    ageing_time = par[PAR.ageing_time]
    field_norm = par[PAR.field_norm]
    v_stick = par[PAR.v_stick]
    t = (sample + 1) * dt
    refresh = counters[0] % field_every == 0
    broad = counters[0] % (8 * field_every) == 0
    while counters[1] < jt.shape[0] and jt[counters[1]] <= t:
        jm[js[counters[1]]] *= jf[counters[1]]
        counters[1] += 1
        refresh = True
    if refresh:
        _update_friction(
            body_f, sup_i, sup_f, fk, fw, fphi, famp, jm, ak, fbroad, t, field_norm, broad
        )
    counters[0] += 1
    b0x = tip_f[1]
    b0y = tip_f[2]
    vbx = (b1x - b0x) / dt
    vby = (b1y - b0y) / dt
    any_slip = False
    for b in range(nb):
        if body_i[b, 0] == 1:
            any_slip = True
    if any_slip:
        for b in range(nb):
            if body_i[b, 0] == 1:
                mb[b] = _support_arrays(body_f, sstart, scount, sup_f, ak, b, srx[b], sry[b], sa[b])
        ns_k = nsub
        for b in range(nb):
            if body_i[b, 1] == 1:
                ns_k = nsub_touch
        h = dt / ns_k
        newton = 1 if ns_k == nsub else 2
        for j in range(ns_k):
            u = j / ns_k
            bx = b0x + u * (b1x - b0x)
            by = b0y + u * (b1y - b0y)
            _contacts(
                body_f,
                body_i,
                body_p,
                verts,
                vstart,
                vcount,
                walls,
                tip_f,
                tip_i,
                bx,
                by,
                vbx,
                vby,
                par,
                w,
                touch,
            )
            still = False
            for b in range(nb):
                if body_i[b, 0] != 1:
                    continue
                if _slip_substep(
                    body_f,
                    body_p,
                    b,
                    srx[b],
                    sry[b],
                    sa[b],
                    mb[b],
                    w[b, 0],
                    w[b, 1],
                    w[b, 2],
                    h,
                    qtmp,
                    newton,
                ):
                    still = True
                else:
                    body_i[b, 0] = 0
                    body_f[b, 6] = 0.0
            if not still:
                break
    fx, fy, sx, sy = _contacts(
        body_f,
        body_i,
        body_p,
        verts,
        vstart,
        vcount,
        walls,
        tip_f,
        tip_i,
        b1x,
        b1y,
        vbx,
        vby,
        par,
        w,
        touch,
    )
    for b in range(nb):
        if body_i[b, 0] == 1:
            continue
        body_f[b, 6] += dt
        if w[b, 0] == 0.0 and w[b, 1] == 0.0 and w[b, 2] == 0.0:
            continue
        m = _support_arrays(body_f, sstart, scount, sup_f, ak, b, rx, ry, a)
        ratio = body_p[b, 4] + body_p[b, 5] * math.log1p(body_f[b, 6] / ageing_time)
        for i in range(m):
            a[i] *= ratio
        L = body_p[b, 2]
        # cheap lower bound of the gauge from the last motion direction; the exact
        # solve runs only near the limit (the wrench changes slowly while stuck)
        d_warm = 0.0
        for i in range(m):
            vx = qwarm[b, 0] - qwarm[b, 2] * ry[i] / L
            vy = qwarm[b, 1] + qwarm[b, 2] * rx[i] / L
            d_warm += a[i] * math.sqrt(vx * vx + vy * vy)
        p_warm = w[b, 0] * qwarm[b, 0] + w[b, 1] * qwarm[b, 1] + w[b, 2] / L * qwarm[b, 2]
        if d_warm > 0.0 and p_warm < 0.97 * d_warm and counters[0] % 16 != 0:
            continue
        for c3 in range(3):
            qtmp[c3] = qwarm[b, c3]
        g = gauge(rx[:m], ry[:m], a[:m], L, w[b, 0], w[b, 1], w[b, 2], qtmp, 4)
        for c3 in range(3):
            qwarm[b, c3] = qtmp[c3]
        if g >= 1.0:
            body_i[b, 0] = 1
            _start_slip(body_f, body_p, b, qtmp, 1e-3 * v_stick)
    for b in range(nb):
        body_i[b, 1] = touch[b]
    return fx, fy, sx, sy


@njit(cache=True)
def step_block(
    base, s0, world, out_force, out_contact_force, out_pose, out_contact, out_touch, out_slip
):
    """Advance the world by base.shape[0] samples; base[k] is the pusher base at sample
    s0 + k (s0: samples already stepped, so time is exact whatever the block sizes)."""
    body_f = world.body_f
    body_i = world.body_i
    tip_i = world.tip_i
    nb = body_f.shape[0]
    scratch = make_scratch(nb, world.sup_i.shape[0])
    touch = scratch.touch
    for k in range(base.shape[0]):
        fx, fy, sx, sy = world_sample(world, scratch, s0 + k, base[k, 0], base[k, 1])
        out_force[k, 0] = sx
        out_force[k, 1] = sy
        out_contact_force[k, 0] = fx
        out_contact_force[k, 1] = fy
        for b in range(nb):
            out_pose[k, b, 0] = body_f[b, 0]
            out_pose[k, b, 1] = body_f[b, 1]
            out_pose[k, b, 2] = body_f[b, 2]
        out_contact[k] = tip_i[0] + 1
        out_touch[k] = touch[0]
        out_slip[k] = body_i[0, 0]
