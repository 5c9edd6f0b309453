"""Compiled kernel of :meth:`covtsp.slam.ekf.EKFSLAM.predict_many`: a log's odometry steps between
two observation epochs (about 20 per epoch on MRCLAM, 98,000 in all), each a few scalar products
that numpy would spend microseconds of call overhead on. The disk cache (``cache=True``) keeps
compilation out of every run after the first on a machine."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def predict_steps(
    pose: np.ndarray,
    P: np.ndarray,
    mv: float,
    mw: float,
    u: np.ndarray,
    dt: np.ndarray,
    scale: np.ndarray,
    out: np.ndarray,
) -> tuple[float, float]:
    """Propagate ``pose`` (3) and the robot block ``P`` (3x3) in place over ``len(dt)`` unicycle
    Euler steps (``dt <= 0``: no change); ``out[i]`` = pose and covariance diagonal after step
    ``i``. Returns ``(A, B)``: the product of the steps' ``F`` is ``[[1, 0, A], [0, 1, B], [0, 0, 1]]``."""
    px, py, th = pose[0], pose[1], pose[2]
    a, b, c = P[0, 0], P[0, 1], P[0, 2]
    d, e, f = P[1, 1], P[1, 2], P[2, 2]
    A = 0.0
    B = 0.0
    two_pi = 2.0 * math.pi
    for i in range(dt.size):
        h = dt[i]
        if h > 0.0:
            v, w = u[i, 0], u[i, 1]
            co, si = math.cos(th), math.sin(th)
            al, be = -v * h * si, v * h * co
            hh = h * h * scale[i]
            # F P F^T + F_u M F_u^T with F = I + al e0 e2^T + be e1 e2^T
            c2 = c + al * f
            e2 = e + be * f
            a = a + al * c + al * c2 + hh * mv * co * co
            b = b + al * e + be * c2 + hh * mv * co * si
            d = d + be * e + be * e2 + hh * mv * si * si
            c, e = c2, e2
            f = f + hh * mw
            A += al
            B += be
            px += v * h * co
            py += v * h * si
            th = (th + w * h + math.pi) % two_pi - math.pi
        out[i, 0], out[i, 1], out[i, 2] = px, py, th
        out[i, 3], out[i, 4], out[i, 5] = a, d, f
    pose[0], pose[1], pose[2] = px, py, th
    P[0, 0], P[0, 1], P[0, 2] = a, b, c
    P[1, 0], P[1, 1], P[1, 2] = b, d, e
    P[2, 0], P[2, 1], P[2, 2] = c, e, f
    return A, B


@njit(cache=True, nogil=True)
def gated_update(
    x: np.ndarray,
    P: np.ndarray,
    slots: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
    gate: float,
    ok: np.ndarray,
    nis: np.ndarray,
) -> bool:
    """The stacked, NIS-gated EKF update of :meth:`covtsp.slam.ekf.EKFSLAM.update_gated`, in place
    on ``x`` (n) and ``P`` (n x n, C order). Fills ``ok`` and ``nis`` (k). Returns False, with
    ``x`` and ``P`` untouched, when the innovation covariance of the accepted measurements is
    not numerically positive definite (the caller then takes the eigenvalue-floored path)."""
    n = x.size
    k = slots.size
    m = 3 + 2 * k
    idx = np.empty(m, dtype=np.int64)
    idx[0], idx[1], idx[2] = 0, 1, 2
    Hc = np.zeros((2 * k, m))
    nu = np.empty(2 * k)
    for a in range(k):
        c = 3 + 2 * slots[a]
        idx[3 + 2 * a], idx[4 + 2 * a] = c, c + 1
        dx, dy = x[c] - x[0], x[c + 1] - x[1]
        q = dx * dx + dy * dy
        r = math.sqrt(q)
        Hc[2 * a, 0], Hc[2 * a, 1] = -dx / r, -dy / r
        Hc[2 * a + 1, 0], Hc[2 * a + 1, 1], Hc[2 * a + 1, 2] = dy / q, -dx / q, -1.0
        Hc[2 * a, 3 + 2 * a], Hc[2 * a, 4 + 2 * a] = dx / r, dy / r
        Hc[2 * a + 1, 3 + 2 * a], Hc[2 * a + 1, 4 + 2 * a] = -dy / q, dx / q
        nu[2 * a] = z[a, 0] - r
        nu[2 * a + 1] = (z[a, 1] - (math.atan2(dy, dx) - x[2]) + math.pi) % (2.0 * math.pi) - math.pi
    PHt = np.zeros((n, 2 * k))  # P[:, idx] Hc^T
    for i in range(n):
        for j in range(2 * k):
            s = 0.0
            for t in range(m):
                s += P[i, idx[t]] * Hc[j, t]
            PHt[i, j] = s
    S = np.empty((2 * k, 2 * k))
    for i in range(2 * k):
        for j in range(2 * k):
            s = 0.0
            for t in range(m):
                s += Hc[i, t] * PHt[idx[t], j]
            S[i, j] = s
    for a in range(k):
        for p in range(2):
            for q2 in range(2):
                S[2 * a + p, 2 * a + q2] += R[p, q2]
    keep = np.empty(2 * k, dtype=np.int64)
    kk = 0
    for a in range(k):
        s00, s01, s11 = (
            S[2 * a, 2 * a],
            0.5 * (S[2 * a, 2 * a + 1] + S[2 * a + 1, 2 * a]),
            S[2 * a + 1, 2 * a + 1],
        )
        n0, n1 = nu[2 * a], nu[2 * a + 1]
        nis[a] = (s11 * n0 * n0 - 2.0 * s01 * n0 * n1 + s00 * n1 * n1) / (s00 * s11 - s01 * s01)
        ok[a] = nis[a] <= gate
        if ok[a]:
            keep[kk], keep[kk + 1] = 2 * a, 2 * a + 1
            kk += 2
    if kk == 0:
        return True
    return _apply_update(x, P, PHt, S, nu, keep[:kk])


@njit(cache=True, nogil=True)
def _apply_update(
    x: np.ndarray, P: np.ndarray, PHt: np.ndarray, S: np.ndarray, nu: np.ndarray, keep: np.ndarray
) -> bool:
    """``x += K nu``, ``P -= K S K^T`` over the rows ``keep`` of the stack, through the Cholesky
    factor of their innovation covariance; False (nothing changed) when it is not positive definite."""
    n = x.size
    kk = keep.size
    # Cholesky S_kept = L L^T (symmetrised)
    L = np.zeros((kk, kk))
    for i in range(kk):
        for j in range(i + 1):
            s = 0.5 * (S[keep[i], keep[j]] + S[keep[j], keep[i]])
            for t in range(j):
                s -= L[i, t] * L[j, t]
            if i == j:
                if s <= 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    # G^T = L^-1 (P H^T)^T and w = L^-1 nu by forward substitution
    Gt = np.empty((kk, n))
    w = np.empty(kk)
    for i in range(kk):
        wi = nu[keep[i]]
        for t in range(i):
            wi -= L[i, t] * w[t]
        w[i] = wi / L[i, i]
        for c in range(n):
            s = PHt[c, keep[i]]
            for t in range(i):
                s -= L[i, t] * Gt[t, c]
            Gt[i, c] = s / L[i, i]
    for c in range(n):
        s = 0.0
        for t in range(kk):
            s += Gt[t, c] * w[t]
        x[c] += s
    x[2] = (x[2] + math.pi) % (2.0 * math.pi) - math.pi
    for i in range(n):
        for j in range(n):
            s = 0.0
            for t in range(kk):
                s += Gt[t, i] * Gt[t, j]
            P[i, j] -= s
    return True


@njit(cache=True, nogil=True)
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's sum of ``a[lo:lo + n]`` for ``n <= 128``: a plain loop below 8, else eight
    accumulators combined pairwise, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    acc = a[lo : lo + 8].copy()
    i = 8
    whole = n - n % 8
    while i < whole:
        for j in range(8):
            acc[j] += a[lo + i + j]
        i += 8
    res = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def pairwise_sum(a: np.ndarray) -> float:
    """``a.sum()`` in numpy's order, bit for bit (blocks of at most 128 summed by
    :func:`_block_sum`; longer runs halved, at a multiple of 8, and the halves' sums added).
    The halving runs on an explicit stack: numba's disk cache cannot load a recursive kernel."""
    if a.size <= 128:
        return _block_sum(a, int(0), a.size)
    todo = np.empty((192, 3), dtype=np.int64)  # (lo, n, both halves done); depth <= 64
    vals = np.empty(96)
    top = 1
    todo[0, 0], todo[0, 1], todo[0, 2] = 0, a.size, 0
    nv = 0
    while top > 0:
        top -= 1
        lo, n, done = todo[top, 0], todo[top, 1], todo[top, 2]
        if n <= 128:
            vals[nv] = _block_sum(a, lo, n)
            nv += 1
        elif done:
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
        else:
            half = n // 2
            half -= half % 8
            todo[top, 0], todo[top, 1], todo[top, 2] = lo, n, 1
            todo[top + 1, 0], todo[top + 1, 1], todo[top + 1, 2] = lo + half, n - half, 0
            todo[top + 2, 0], todo[top + 2, 1], todo[top + 2, 2] = lo, half, 0
            top += 3
    return vals[0]


@njit(cache=True, nogil=True)
def _nees(P: np.ndarray, e: np.ndarray) -> float:
    """``e^T P[:3, :3]^-1 e`` by Gaussian elimination with partial pivoting (NaN when singular)."""
    m = np.empty((3, 4))
    for i in range(3):
        for j in range(3):
            m[i, j] = P[i, j]
        m[i, 3] = e[i]
    for k in range(3):
        p = k
        for i in range(k + 1, 3):
            if abs(m[i, k]) > abs(m[p, k]):
                p = i
        if m[p, k] == 0.0:
            return math.nan
        if p != k:
            for j in range(4):
                m[k, j], m[p, j] = m[p, j], m[k, j]
        for i in range(k + 1, 3):
            f = m[i, k] / m[k, k]
            for j in range(k, 4):
                m[i, j] -= f * m[k, j]
    sol = np.empty(3)
    for i in range(2, -1, -1):
        s = m[i, 3]
        for j in range(i + 1, 3):
            s -= m[i, j] * sol[j]
        sol[i] = s / m[i, i]
    return e[0] * sol[0] + e[1] * sol[1] + e[2] * sol[2]


@njit(cache=True, nogil=True)
def history_stats(
    P: np.ndarray, x: np.ndarray, true_pose: np.ndarray, tracked: np.ndarray, with_tracked: bool
) -> tuple[float, float, float, float, float]:
    """The covariance figures of one :class:`~covtsp.slam.simulate.History` row: robot trace,
    robot position trace, the largest landmark trace, the trace sum of the ``tracked`` landmark
    slots (NaN without ``with_tracked``) and the robot NEES (NaN while ``P[0, 0] <= 0``). The
    sums are numpy's, in its order (``x``: the filter's mean, flat)."""
    n_lm = (P.shape[0] - 3) // 2
    robot = (P[0, 0] + P[1, 1]) + P[2, 2]
    pos = P[0, 0] + P[1, 1]
    largest = 0.0
    for k in range(n_lm):
        t = P[3 + 2 * k, 3 + 2 * k] + P[4 + 2 * k, 4 + 2 * k]
        if math.isnan(t):  # numpy's max propagates NaN
            largest = t
            break
        if k == 0 or t > largest:
            largest = t
    total = math.nan
    if with_tracked:
        picked = np.empty(tracked.size)
        for i in range(tracked.size):
            k = tracked[i]
            picked[i] = P[3 + 2 * k, 3 + 2 * k] + P[4 + 2 * k, 4 + 2 * k]
        total = pairwise_sum(picked)
    nees = math.nan
    if P[0, 0] > 0.0:
        e = np.empty(3)
        for i in range(3):
            e[i] = x[i] - true_pose[i]
        e[2] = (e[2] + math.pi) % (2.0 * math.pi) - math.pi
        nees = _nees(P, e)
    return robot, pos, largest, total, nees
