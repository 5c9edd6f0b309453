"""The backtracking baseline: revisit points every 2 m back along the past trajectory."""

from __future__ import annotations

import numpy as np


def backtracking_waypoints(trajectory: np.ndarray, spacing: float = 2.0) -> np.ndarray:
    """Points every ``spacing`` metres of arc length back along ``trajectory`` to its start.

    Parameters
    ----------
    trajectory
        ``T x 2`` past positions in time order (the robot's recorded estimates); the
        last row is the current position, the first the start.
    spacing
        Arc length between revisit points (the paper: 2 m).

    Returns
    -------
    numpy.ndarray
        ``K x 2`` waypoints from the current position backwards; the last is the start.
    """
    pts = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)[::-1]
    if pts.shape[0] < 2:
        return pts[-1:].copy()
    seg = np.hypot(*np.diff(pts, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1]
    marks = np.arange(spacing, total, spacing)
    out = np.column_stack([np.interp(marks, arc, pts[:, 0]), np.interp(marks, arc, pts[:, 1])])
    # finish exactly at the start (drop a mark that falls within a few cm of it)
    if out.shape[0] and total - marks[-1] < 1e-6:
        out = out[:-1]
    return np.vstack([out, pts[-1]])
