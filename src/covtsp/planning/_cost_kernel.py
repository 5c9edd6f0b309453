"""Numba kernel of the robot-only leg simulation (imported lazily by costs.py).

One pass per ordered pair: the waypoint controller drives the noise-free robot from
its start heading to the target (turning at the controller's turn rate, then straight),
the 3x3 robot covariance is propagated every control step and updated with the
predicted observations every ``observe_every`` steps. All scalar 3x3 arithmetic; the
same maths as the numpy reference :func:`covtsp.planning.costs.simulate_leg` (tests
compare them), several hundred times faster.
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
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _candidates(
    means: np.ndarray, sx: float, sy: float, tx: float, ty: float, rc2: float, cand: np.ndarray
) -> int:
    """Landmarks near the straight segment into ``cand``; returns their count (the
    controller's path stays within a turning radius of it; cand_radius includes that margin)."""
    ux, uy = tx - sx, ty - sy
    L = math.sqrt(ux * ux + uy * uy)
    if L > 0.0:
        ux /= L
        uy /= L
    nc = 0
    for m in range(means.shape[0]):
        rx = means[m, 0] - sx
        ry = means[m, 1] - sy
        along = rx * ux + ry * uy
        if along < 0.0:
            along = 0.0
        elif along > L:
            along = L
        px = rx - along * ux
        py = ry - along * uy
        if px * px + py * py < rc2:
            cand[nc] = m
            nc += 1
    return nc


@njit(cache=True)
def _predict(
    P: np.ndarray, T: np.ndarray, v: float, dt: float, c: float, s: float, sv2dt2: float, q22: float
) -> None:
    """P <- F P F^T + Q, F = I + f02 e0 e2^T + f12 e1 e2^T, Q = Fu diag(sv^2, sw^2) Fu^T."""
    f02 = -v * dt * s
    f12 = v * dt * c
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
    P[0, 0] += sv2dt2 * c * c
    P[0, 1] += sv2dt2 * c * s
    P[1, 0] += sv2dt2 * c * s
    P[1, 1] += sv2dt2 * s * s
    P[2, 2] += q22


@njit(cache=True)
def _add_landmark(
    J: np.ndarray, ddx: float, ddy: float, q: float, blocks: np.ndarray, m: int, sr2: float, sb2: float
) -> None:
    """J += Hx^T (R + Hm Pm Hm^T)^-1 Hx for one observed landmark ``m`` at offset (ddx, ddy)."""
    r = math.sqrt(q)
    h00 = ddx / r
    h01 = ddy / r
    h10 = -ddy / q
    h11 = ddx / q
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


@njit(cache=True)
def _information(
    J: np.ndarray,
    cand: np.ndarray,
    nc: int,
    means: np.ndarray,
    blocks: np.ndarray,
    x: float,
    y: float,
    th: float,
    view: tuple[float, bool, float, float, float],
) -> int:
    """The information J of the candidates seen from (x, y, th); returns how many were seen.
    ``view`` is (r2max, limited, fov, sr2, sb2): the squared range, whether the field of view
    is limited, its width, the range and bearing noise variances."""
    r2max, limited, fov, sr2, sb2 = view
    for a in range(3):
        for b in range(3):
            J[a, b] = 0.0
    seen = 0
    for t in range(nc):
        m = cand[t]
        ddx = means[m, 0] - x
        ddy = means[m, 1] - y
        q = ddx * ddx + ddy * ddy
        if q >= r2max or q <= 0.0:
            continue
        if limited:
            bb = _wrap(math.atan2(ddy, ddx) - th)
            if abs(bb) > 0.5 * fov:
                continue
        seen += 1
        _add_landmark(J, ddx, ddy, q, blocks, m, sr2, sb2)
    return seen


@njit(cache=True)
def _update(P: np.ndarray, J: np.ndarray, A: np.ndarray, Ai: np.ndarray, T: np.ndarray) -> None:
    """P <- (I + P J)^-1 P: the stacked update for a possibly singular P (symmetrised)."""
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


@njit(cache=True)
def _control(
    dx: float, dy: float, th: float, gain: float, max_turn_rate: float, speed: float
) -> tuple[float, float]:
    """The waypoint controller (WaypointController.control): speed and turn rate towards (dx, dy)."""
    err = _wrap(math.atan2(dy, dx) - th)
    w = gain * err
    if w > max_turn_rate:
        w = max_turn_rate
    elif w < -max_turn_rate:
        w = -max_turn_rate
    ce = math.cos(err)
    v = speed * ce if ce > 0.0 else 0.0
    return v, w


@njit(cache=True)
def _drive(
    P: np.ndarray,
    work: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    cand: np.ndarray,
    nc: int,
    means: np.ndarray,
    blocks: np.ndarray,
    leg: tuple[float, float, float, float, float, int],
    motion: tuple[float, float, float, float, float, float, float],
    sensor: tuple[int, float, bool, float, float, float],
) -> tuple[float, float, int, float, bool]:
    """One leg from (sx, sy, th0) to (tx, ty): P ends as the arrival covariance; returns
    (trace integral, trace growth, control steps, nominal path length, target reached).

    ``work`` holds the 3x3 scratch matrices (T, J, A, Ai); ``leg`` is (sx, sy, tx, ty, th0,
    guard); ``motion`` (speed, dt, gain, max_turn_rate, tolerance, sv2dt2, q22); ``sensor``
    (observe_every, r2max, limited, fov, sr2, sb2)."""
    T, J, A, Ai = work
    sx, sy, tx, ty, th0, guard_p = leg
    speed, dt, gain, max_turn_rate, tolerance, sv2dt2, q22 = motion
    observe_every, r2max, limited, fov, sr2, sb2 = sensor
    view = (r2max, limited, fov, sr2, sb2)
    for a in range(3):
        for b in range(3):
            P[a, b] = 0.0
    x, y, th = sx, sy, th0
    tr_prev = 0.0
    acc_int = 0.0
    acc_grow = 0.0
    dist = 0.0
    k = 0
    ok = False
    while True:
        dx, dy = tx - x, ty - y
        if math.sqrt(dx * dx + dy * dy) < tolerance:
            ok = True
            break
        if k >= guard_p:
            break
        # the waypoint controller (WaypointController.control)
        v, w = _control(dx, dy, th, gain, max_turn_rate, speed)
        c = math.cos(th)
        s = math.sin(th)
        _predict(P, T, v, dt, c, s, sv2dt2, q22)
        # the nominal pose (motion.move: Euler step with the heading at the step's start)
        x += v * dt * c
        y += v * dt * s
        th = _wrap(th + w * dt)
        dist += v * dt
        k += 1
        if k % observe_every == 0:
            seen = _information(J, cand, nc, means, blocks, x, y, th, view)
            if seen > 0:
                _update(P, J, A, Ai, T)
        tr = P[0, 0] + P[1, 1]
        acc_int += tr * dt
        if tr > tr_prev:
            acc_grow += tr - tr_prev
        tr_prev = tr
    return acc_int, acc_grow, k, dist, ok


@njit(cache=True)
def leg_kernel(
    start: np.ndarray,
    target: np.ndarray,
    heading: np.ndarray,
    guard: np.ndarray,
    means: np.ndarray,
    blocks: np.ndarray,
    motion_in: tuple[float, float, float, float, float, float, float],
    sensor_in: tuple[float, int, float, float, float, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Simulate every leg ``start[p] -> target[p]`` from ``heading[p]``.

    ``motion_in`` is (speed, dt, gain, max_turn_rate, tolerance, sigma_v, sigma_omega), the
    controller and motion noise; ``sensor_in`` (cand_radius, observe_every, r_max, fov, sr2,
    sb2), the landmark search radius around a leg and the sensor.

    Returns
    -------
    (P, integral, growth, steps, driven, reached)
        Arrival covariance ``(pairs, 3, 3)``; the position trace integrated over time
        (m^2 s) and the sum of its increases (m^2); control steps; nominal path length
        (m); whether the controller reached the target within ``guard[p]`` steps.
    """
    speed, dt, gain, max_turn_rate, tolerance, sigma_v, sigma_omega = motion_in
    cand_radius, observe_every, r_max, fov, sr2, sb2 = sensor_in
    npairs = start.shape[0]
    M = means.shape[0]
    out = np.zeros((npairs, 3, 3))
    integral = np.zeros(npairs)
    growth = np.zeros(npairs)
    nsteps = np.zeros(npairs, dtype=np.int64)
    driven = np.zeros(npairs)
    reached = np.zeros(npairs, dtype=np.bool_)
    P = np.zeros((3, 3))
    T = np.zeros((3, 3))
    J = np.zeros((3, 3))
    A = np.zeros((3, 3))
    Ai = np.zeros((3, 3))
    cand = np.empty(M, dtype=np.int64)
    limited = fov < 2.0 * math.pi - 1e-12
    r2max = r_max * r_max
    rc2 = cand_radius * cand_radius
    sv2dt2 = sigma_v * sigma_v * dt * dt
    q22 = dt * dt * sigma_omega * sigma_omega
    work = (T, J, A, Ai)
    motion = (speed, dt, gain, max_turn_rate, tolerance, sv2dt2, q22)
    sensor = (observe_every, r2max, limited, fov, sr2, sb2)
    for p in range(npairs):
        sx, sy = start[p, 0], start[p, 1]
        tx, ty = target[p, 0], target[p, 1]
        nc = _candidates(means, sx, sy, tx, ty, rc2, cand)
        leg = (sx, sy, tx, ty, heading[p], guard[p])
        acc_int, acc_grow, k, dist, ok = _drive(P, work, cand, nc, means, blocks, leg, motion, sensor)
        for a in range(3):
            for b in range(3):
                out[p, a, b] = P[a, b]
        integral[p] = acc_int
        growth[p] = acc_grow
        nsteps[p] = k
        driven[p] = dist
        reached[p] = ok
    return out, integral, growth, nsteps, driven, reached
