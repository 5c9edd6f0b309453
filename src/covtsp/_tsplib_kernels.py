"""Compiled text kernels of the TSPLIB reader and writer, for large sections only.

A 5,000-node FULL_MATRIX file holds 25 million numbers; numpy's vectorised parse of
them makes several passes with 8-byte temporaries per number, and Python's ``str``
per number is slower still. These kernels do one pass over the bytes. They are used
only above a size threshold (see :mod:`covtsp.tsplib`), so that reading a small file
never imports numba; the disk cache (``cache=True``) keeps compilation out of every
run after the first on a machine.
"""

from __future__ import annotations

import numpy as np
from numba import njit

NOT_PLAIN = -1
"""Returned when the text holds anything but whitespace-separated ``[+-]digits`` tokens
of at most 15 digits (a decimal point, an exponent, a letter, a sign not opening a
token, 16+ digits); the general parser then reads or reports it."""
TOO_MANY = -2
"""Returned by :func:`parse_plain_integers` when ``out`` is too small."""


@njit(cache=True, nogil=True)
def _is_space(c: int) -> bool:
    return c == 32 or 9 <= c <= 13


@njit(cache=True, nogil=True)
def count_plain_integers(buf: np.ndarray) -> int:
    """The number of plain integer tokens in ASCII bytes, or NOT_PLAIN."""
    size = buf.shape[0]
    count = 0
    i = 0
    while i < size:
        c = buf[i]
        if _is_space(c):
            i += 1
            continue
        if c == 43 or c == 45:  # a sign must be followed by a digit
            i += 1
        digits = 0
        while i < size and 48 <= buf[i] <= 57:
            digits += 1
            i += 1
        if digits == 0 or digits > 15 or (i < size and not _is_space(buf[i])):
            return NOT_PLAIN
        count += 1
    return count


@njit(cache=True, nogil=True)
def parse_plain_integers(buf: np.ndarray, out: np.ndarray) -> int:
    """Parse plain integer tokens from ASCII bytes into ``out`` (float64, exact).

    Returns how many there were, NOT_PLAIN, or TOO_MANY when ``out`` cannot hold
    them. Every value is below 10**15, so its float64 is exact; ``-0`` gives -0.0,
    as ``float("-0")`` does.
    """
    size = buf.shape[0]
    room = out.shape[0]
    k = 0
    i = 0
    while i < size:
        c = buf[i]
        if _is_space(c):
            i += 1
            continue
        negative = c == 45
        if c == 43 or c == 45:
            i += 1
        v = 0
        digits = 0
        while i < size:
            d = int(buf[i]) - 48  # int: a uint8 difference would wrap in Python (numba widens)
            if d < 0 or d > 9:
                break
            v = v * 10 + d
            digits += 1
            i += 1
        if digits == 0 or digits > 15 or (i < size and not _is_space(buf[i])):
            return NOT_PLAIN
        if k >= room:
            return TOO_MANY
        x = float(v)
        out[k] = -x if negative else x
        k += 1
    return k


@njit(cache=True, nogil=True)
def integral_for_text(a: np.ndarray) -> bool:
    """True when every entry is an integer below 2**53 in magnitude and none is -0.0.

    Those are the matrices written as plain integers; they read back identically.
    """
    limit = 2.0**53
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            v = a[i, j]
            if not (abs(v) < limit) or v != np.floor(v):
                return False
            if v == 0.0 and np.signbit(v):
                return False
    return True


@njit(cache=True, nogil=True)
def _digits(v: int | np.integer) -> int:
    d = 1
    while v >= 10:
        v //= 10
        d += 1
    return d


@njit(cache=True, nogil=True)
def format_integer_rows(a: np.ndarray) -> np.ndarray:
    """The rows of an integral float matrix as ASCII: numbers joined by blanks, one row a line.

    ``a`` must satisfy :func:`integral_for_text`.
    """
    rows, cols = a.shape
    total = 0
    for i in range(rows):
        for j in range(cols):
            v = np.int64(a[i, j])
            if v < 0:
                total += 1 + _digits(-v)
            else:
                total += _digits(v)
        total += max(cols - 1, 0) + 1  # blanks and the newline
    out = np.empty(total, dtype=np.uint8)
    p = 0
    for i in range(rows):
        for j in range(cols):
            if j:
                out[p] = 32
                p += 1
            v = np.int64(a[i, j])
            if v < 0:
                out[p] = 45
                p += 1
                v = -v
            d = _digits(v)
            q = p + d - 1
            while True:
                out[q] = 48 + v % 10
                v //= 10
                if v == 0:
                    break
                q -= 1
            p += d
        out[p] = 10
        p += 1
    return out


#: coordinate metrics :func:`metric_rows` computes (the others stay with numpy, see covtsp.tsplib)
EUC_2D, CEIL_2D, MAN_2D, MAX_2D, ATT = 0, 1, 2, 3, 4


@njit(cache=True, nogil=True)
def metric_value(kind: int, xi: float, yi: float, xj: float, yj: float) -> float:
    """One cost of a TSPLIB coordinate metric (``kind`` one of the codes above): the same
    floating-point operations, in the same order, as the numpy code of :mod:`covtsp.tsplib`.

    The one definition of these costs in compiled code: :func:`metric_rows` builds the
    reader's matrix from it, and :mod:`covtsp._held_karp_kernels` its 1-trees without a
    matrix, so that a bound computed from the coordinates is a bound on the file's matrix.
    """
    dx = xi - xj
    dy = yi - yj
    if kind == EUC_2D:
        return np.floor(np.sqrt(dx * dx + dy * dy) + 0.5)
    if kind == CEIL_2D:
        return np.ceil(np.sqrt(dx * dx + dy * dy))
    if kind == MAN_2D:
        return np.floor(abs(dx) + abs(dy) + 0.5)
    if kind == MAX_2D:
        return np.floor(max(abs(dx), abs(dy)) + 0.5)
    r = np.sqrt((dx * dx + dy * dy) / 10.0)
    t = np.floor(r + 0.5)
    return t + 1.0 if t < r else t


@njit(cache=True, nogil=True)
def metric_rows(kind: int, x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """The ``n x n`` matrix of a TSPLIB coordinate metric into ``out`` (:func:`metric_value`).

    ``sqrt``, ``floor``, ``ceil`` and the arithmetic are correctly rounded both here and
    in numpy, so both give the identical matrix; one pass and no temporaries (numpy's
    blocks make several 8-byte temporaries per entry). GEO's trigonometry is left to
    numpy, whose ``cos`` / ``arccos`` may differ from libm's in the last bit.
    """
    n = x.shape[0]
    for i in range(n):
        xi = x[i]
        yi = y[i]
        for j in range(n):
            out[i, j] = metric_value(kind, xi, yi, x[j], y[j])
