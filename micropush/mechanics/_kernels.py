"""Compiled inner loops of the quasi-static mechanics (numba, no I/O).

Twists are written at a body's centre of mass in the world frame: ``q = (vx, vy, omega)``;
wrenches the same way: ``w = (Fx, Fy, tau)`` with tau about the centre of mass, so the
power of a wrench on a twist is ``w . q``. The solvers work in scaled units (lengths
divided by a characteristic length ``L``) so the three components are comparable.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

EPS_V = 1e-9  # smoothing of |v| in scaled units: a pivot on a support stays finite


@njit(cache=True)
def dissipation_scaled(
    rho_x: np.ndarray, rho_y: np.ndarray, a: np.ndarray, q0: float, q1: float, q2: float
) -> float:
    """Friction power sum(a_i |v_i|) for the scaled twist q (support offsets rho = r/L)."""
    d = 0.0
    for i in range(a.shape[0]):
        vx = q0 - q2 * rho_y[i]
        vy = q1 + q2 * rho_x[i]
        d += a[i] * math.sqrt(vx * vx + vy * vy + EPS_V * EPS_V)
    return d


@njit(cache=True)
def _grad_hess(rho_x, rho_y, a, q, g, H):
    for r in range(3):
        g[r] = 0.0
        for c in range(3):
            H[r, c] = 0.0
    d = 0.0
    for i in range(a.shape[0]):
        ry = rho_y[i]
        rx = rho_x[i]
        vx = q[0] - q[2] * ry
        vy = q[1] + q[2] * rx
        s = math.sqrt(vx * vx + vy * vy + EPS_V * EPS_V)
        d += a[i] * s
        ux = vx / s
        uy = vy / s
        g[0] += a[i] * ux
        g[1] += a[i] * uy
        g[2] += a[i] * (-ry * ux + rx * uy)
        # Hessian of s in v: (I - u u^T) / s, mapped through J = [[1,0,-ry],[0,1,rx]]
        hxx = (1.0 - ux * ux) / s
        hxy = -ux * uy / s
        hyy = (1.0 - uy * uy) / s
        j0 = (1.0, 0.0)
        j1 = (0.0, 1.0)
        j2 = (-ry, rx)
        cols = (j0, j1, j2)
        for r in range(3):
            ar = cols[r]
            for c in range(3):
                bc = cols[c]
                H[r, c] += a[i] * (
                    ar[0] * (hxx * bc[0] + hxy * bc[1]) + ar[1] * (hxy * bc[0] + hyy * bc[1])
                )
    return d


@njit(cache=True)
def min_power(
    rho_x: np.ndarray,
    rho_y: np.ndarray,
    a: np.ndarray,
    w_hat: np.ndarray,
    q: np.ndarray,
    max_iter: int,
) -> float:
    """Minimise the friction power D(q) subject to w_hat . q = 1 (Mason's minimum power).

    ``w_hat`` is a unit scaled wrench; ``q`` holds a warm start and receives the
    minimiser (scaled twist). Returns D at the minimiser. The smooth optimum is found by
    damped Newton in the plane w_hat . q = 1; rotations about each support (pivoting, a
    kink of D) are tried explicitly when Newton has not converged, and win when lower.
    """
    # orthonormal basis of the constraint plane
    ax = 0
    m = abs(w_hat[0])
    for k in range(1, 3):
        if abs(w_hat[k]) < m:
            m = abs(w_hat[k])
            ax = k
    e = np.zeros(3)
    e[ax] = 1.0
    dot = e[ax] * w_hat[ax]
    n1 = e - dot * w_hat
    n1 /= math.sqrt(n1[0] ** 2 + n1[1] ** 2 + n1[2] ** 2)
    n2 = np.array(
        [
            w_hat[1] * n1[2] - w_hat[2] * n1[1],
            w_hat[2] * n1[0] - w_hat[0] * n1[2],
            w_hat[0] * n1[1] - w_hat[1] * n1[0],
        ]
    )
    z1 = q[0] * n1[0] + q[1] * n1[1] + q[2] * n1[2]
    z2 = q[0] * n2[0] + q[1] * n2[1] + q[2] * n2[2]
    if not (math.isfinite(z1) and math.isfinite(z2)) or abs(z1) > 1e6 or abs(z2) > 1e6:
        z1 = 0.0
        z2 = 0.0
    g = np.zeros(3)
    H = np.zeros((3, 3))
    qc = np.zeros(3)
    for k in range(3):
        qc[k] = w_hat[k] + z1 * n1[k] + z2 * n2[k]
    d = _grad_hess(rho_x, rho_y, a, qc, g, H)
    asum = 0.0
    for i in range(a.shape[0]):
        asum += a[i]
    converged = False
    for _ in range(max_iter):
        g1 = g[0] * n1[0] + g[1] * n1[1] + g[2] * n1[2]
        g2 = g[0] * n2[0] + g[1] * n2[1] + g[2] * n2[2]
        if math.sqrt(g1 * g1 + g2 * g2) < 1e-9 * asum:
            converged = True
            break
        Hn1 = H @ n1
        Hn2 = H @ n2
        h11 = n1 @ Hn1
        h12 = n1 @ Hn2
        h22 = n2 @ Hn2
        reg = 1e-12 * (h11 + h22) + 1e-300
        h11 += reg
        h22 += reg
        det = h11 * h22 - h12 * h12
        if det <= 0.0:
            dz1 = -g1
            dz2 = -g2
        else:
            dz1 = -(h22 * g1 - h12 * g2) / det
            dz2 = -(-h12 * g1 + h11 * g2) / det
        slope = g1 * dz1 + g2 * dz2
        if slope >= 0.0:
            dz1 = -g1
            dz2 = -g2
            slope = -(g1 * g1 + g2 * g2)
        t = 1.0
        accepted = False
        for _ls in range(40):
            y1 = z1 + t * dz1
            y2 = z2 + t * dz2
            d_new = dissipation_scaled(
                rho_x,
                rho_y,
                a,
                w_hat[0] + y1 * n1[0] + y2 * n2[0],
                w_hat[1] + y1 * n1[1] + y2 * n2[1],
                w_hat[2] + y1 * n1[2] + y2 * n2[2],
            )
            if d_new <= d + 1e-4 * t * slope:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            break
        z1 = y1
        z2 = y2
        for k in range(3):
            qc[k] = w_hat[k] + z1 * n1[k] + z2 * n2[k]
        d = _grad_hess(rho_x, rho_y, a, qc, g, H)
    best = d
    for k in range(3):
        q[k] = qc[k]
    if converged:
        # D is convex: a stationary point of the smooth part is the minimum
        return best
    for j in range(a.shape[0]):
        den = w_hat[0] * rho_y[j] - w_hat[1] * rho_x[j] + w_hat[2]
        if abs(den) < 1e-12:
            continue
        om = 1.0 / den
        p0 = om * rho_y[j]
        p1 = -om * rho_x[j]
        dj = dissipation_scaled(rho_x, rho_y, a, p0, p1, om)
        if dj < best:
            best = dj
            q[0] = p0
            q[1] = p1
            q[2] = om
    return best


@njit(cache=True)
def gauge(
    rx: np.ndarray,
    ry: np.ndarray,
    a: np.ndarray,
    L: float,
    wx: float,
    wy: float,
    wt: float,
    q: np.ndarray,
    max_iter: int,
) -> float:
    """Gauge of the wrench (wx, wy, wt) in the limit surface of supports (rx, ry, a).

    Values below 1 lie inside (the supports hold), 1 on the surface, above 1 outside.
    ``q`` (scaled twist) is a warm start and receives the motion direction at the limit.
    """
    wt_s = wt / L
    nrm = math.sqrt(wx * wx + wy * wy + wt_s * wt_s)
    if nrm == 0.0:
        return 0.0
    w_hat = np.array([wx / nrm, wy / nrm, wt_s / nrm])
    n = a.shape[0]
    rho_x = np.empty(n)
    rho_y = np.empty(n)
    for i in range(n):
        rho_x[i] = rx[i] / L
        rho_y[i] = ry[i] / L
    dmin = min_power(rho_x, rho_y, a, w_hat, q, max_iter)
    if dmin <= 0.0:
        return math.inf
    return nrm / dmin
