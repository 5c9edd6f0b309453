"""Numba kernel of the robot-only covariance cost model (imported lazily by costs.py).

One pass per ordered pair, all scalar 3x3 arithmetic, so the 1,560 pairs of a
40-position instance take well under a second; the same maths as the numpy batch
version in :func:`covtsp.planning.costs.robot_covariance_costs_numpy` (tests compare them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _inv3(A: np.ndarray, out: np.ndarray) -> None:
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co0 = e * i - f * h
    co1 = f * g - d * i
    co2 = d * h - e * g
    det = a * co0 + b * co1 + c * co2
    inv = 1.0 / det
    out[0, 0] = co0 * inv
    out[1, 0] = co1 * inv
    out[2, 0] = co2 * inv
    out[0, 1] = (c * h - b * i) * inv
    out[1, 1] = (a * i - c * g) * inv
    out[2, 1] = (b * g - a * h) * inv
    out[0, 2] = (b * f - c * e) * inv
    out[1, 2] = (c * d - a * f) * inv
    out[2, 2] = (a * e - b * d) * inv


@njit(cache=True)
def robot_cov_kernel(
    start: np.ndarray,
    theta: np.ndarray,
    steps: np.ndarray,
    cand_ptr: np.ndarray,
    cand_idx: np.ndarray,
    means: np.ndarray,
    blocks: np.ndarray,
    sigma_v: float,
    sigma_omega: float,
    dt: float,
    vdt: float,
    observe_every: int,
    r_max: float,
    fov: float,
    sr2: float,
    sb2: float,
) -> np.ndarray:
    npairs = theta.shape[0]
    out = np.zeros((npairs, 3, 3))
    P = np.zeros((3, 3))
    T = np.zeros((3, 3))
    J = np.zeros((3, 3))
    A = np.zeros((3, 3))
    Ai = np.zeros((3, 3))
    limited = fov < 2.0 * math.pi - 1e-12
    r2max = r_max * r_max
    for p in range(npairs):
        c = math.cos(theta[p])
        s = math.sin(theta[p])
        f02 = -vdt * s
        f12 = vdt * c
        # Q = Fu diag(sv^2, sw^2) Fu^T
        q00 = dt * dt * c * c * sigma_v * sigma_v
        q01 = dt * dt * c * s * sigma_v * sigma_v
        q11 = dt * dt * s * s * sigma_v * sigma_v
        q22 = dt * dt * sigma_omega * sigma_omega
        for a in range(3):
            for b in range(3):
                P[a, b] = 0.0
        for k in range(1, steps[p] + 1):
            # P <- F P F^T + Q with F = I + f02 e0 e2^T + f12 e1 e2^T
            for a in range(3):
                for b in range(3):
                    T[a, b] = P[a, b]
            for b in range(3):
                T[0, b] = P[0, b] + f02 * P[2, b]
                T[1, b] = P[1, b] + f12 * P[2, b]
            for a in range(3):
                P[a, 0] = T[a, 0] + f02 * T[a, 2]
                P[a, 1] = T[a, 1] + f12 * T[a, 2]
                P[a, 2] = T[a, 2]
            P[0, 0] += q00
            P[0, 1] += q01
            P[1, 0] += q01
            P[1, 1] += q11
            P[2, 2] += q22
            if k % observe_every != 0:
                continue
            x = start[p, 0] + k * vdt * c
            y = start[p, 1] + k * vdt * s
            for a in range(3):
                for b in range(3):
                    J[a, b] = 0.0
            seen = 0
            for t in range(cand_ptr[p], cand_ptr[p + 1]):
                m = cand_idx[t]
                dx = means[m, 0] - x
                dy = means[m, 1] - y
                q = dx * dx + dy * dy
                if q >= r2max or q <= 0.0:
                    continue
                if limited:
                    bb = math.atan2(dy, dx) - theta[p]
                    bb = (bb + math.pi) % (2.0 * math.pi) - math.pi
                    if abs(bb) > 0.5 * fov:
                        continue
                seen += 1
                r = math.sqrt(q)
                h00 = dx / r
                h01 = dy / r
                h10 = -dy / q
                h11 = dx / q
                # Reff = R + Hm Pm Hm^T
                p00, p01, p10, p11 = blocks[m, 0, 0], blocks[m, 0, 1], blocks[m, 1, 0], blocks[m, 1, 1]
                t00 = h00 * p00 + h01 * p10
                t01 = h00 * p01 + h01 * p11
                t10 = h10 * p00 + h11 * p10
                t11 = h10 * p01 + h11 * p11
                r00 = sr2 + t00 * h00 + t01 * h01
                r01 = t00 * h10 + t01 * h11
                r10 = t10 * h00 + t11 * h01
                r11 = sb2 + t10 * h10 + t11 * h11
                det = r00 * r11 - r01 * r10
                i00 = r11 / det
                i01 = -r01 / det
                i10 = -r10 / det
                i11 = r00 / det
                # Hx = [[-h00, -h01, 0], [-h10, -h11, -1]]; J += Hx^T Ri Hx
                hx0 = (-h00, -h01, 0.0)
                hx1 = (-h10, -h11, -1.0)
                for a in range(3):
                    ua = hx0[a] * i00 + hx1[a] * i10
                    va = hx0[a] * i01 + hx1[a] * i11
                    for b in range(3):
                        J[a, b] += ua * hx0[b] + va * hx1[b]
            if seen == 0:
                continue
            # P <- (I + P J)^-1 P
            for a in range(3):
                for b in range(3):
                    acc = 1.0 if a == b else 0.0
                    for e in range(3):
                        acc += P[a, e] * J[e, b]
                    A[a, b] = acc
            _inv3(A, Ai)
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for e in range(3):
                        acc += Ai[a, e] * P[e, b]
                    T[a, b] = acc
            for a in range(3):
                for b in range(3):
                    P[a, b] = 0.5 * (T[a, b] + T[b, a])
        for a in range(3):
            for b in range(3):
                out[p, a, b] = P[a, b]
    return out
