"""The simulator's per-step record kernel (covtsp.slam._ekf_kernels.history_stats) gives numpy's
figures: its sums bit for bit (the histories of the revisit experiments do not change when the
kernel replaces numpy), the NEES to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from covtsp.slam._ekf_kernels import history_stats, pairwise_sum
from covtsp.slam.motion import wrap_angle


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 15, 16, 127, 128, 129, 136, 255, 256, 1000, 4097])
def test_pairwise_sum_is_numpys_sum_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.random(n) * 10.0 ** rng.uniform(-6, 6, n)  # spread magnitudes: rounding shows
        assert pairwise_sum(a) == a.sum()


def _numpy_row(P, x, true_pose, tracked):
    d = np.diagonal(P)
    lm = d[3:].reshape(-1, 2).sum(axis=1)
    e = x[:3] - true_pose
    e[2] = wrap_angle(e[2])
    nees = float(e @ np.linalg.solve(P[:3, :3], e))
    total = float(lm[tracked].sum()) if tracked is not None else float("nan")
    return float(d[:3].sum()), float(d[:2].sum()), float(lm.max()) if lm.size else 0.0, total, nees


@pytest.mark.parametrize("landmarks", [0, 3, 200])
def test_history_stats_match_numpy(landmarks):
    rng = np.random.default_rng(landmarks)
    n = 3 + 2 * landmarks
    B = rng.normal(size=(n, n))
    P = B @ B.T + np.eye(n)
    x = rng.uniform(-5, 5, n)
    true_pose = x[:3] + np.array([0.3, -0.2, 6.0])  # a heading error that wraps
    tracked = rng.permutation(landmarks)[: max(0, landmarks - 1)].astype(np.int64)
    got = history_stats(P, x, true_pose, tracked, True)
    want = _numpy_row(P, x, true_pose, tracked)
    assert got[:4] == want[:4]  # the same floats
    assert got[4] == pytest.approx(want[4], rel=1e-12)
    none = history_stats(P, x, true_pose, tracked[:0], False)
    assert np.isnan(none[3]) and none[:3] == got[:3]


def test_history_stats_nan_cases():
    P = np.zeros((5, 5))
    x = np.zeros(5)
    got = history_stats(P, x, np.zeros(3), np.zeros(0, dtype=np.int64), True)
    assert got[:4] == (0.0, 0.0, 0.0, 0.0) and np.isnan(got[4])  # no pose variance: no NEES
    P = np.eye(5)
    P[3, 3] = np.nan
    got = history_stats(P, x, np.zeros(3), np.zeros(0, dtype=np.int64), True)
    assert np.isnan(got[2])  # numpy's max propagates NaN, so does the kernel
    P = np.eye(5)
    P[:3, :3] = [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # singular robot block
    assert np.isnan(history_stats(P, x, np.array([1.0, 0.0, 0.0]), np.zeros(0, dtype=np.int64), True)[4])
