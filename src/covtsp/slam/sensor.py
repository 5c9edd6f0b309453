"""Range-bearing sensor: measurement model, Jacobians, inverse model, visibility.

A measurement of landmark ``m = (m_x, m_y)`` from pose ``(x, y, theta)`` is
``z = (r, b)`` with ``r = |m - p|`` and ``b = atan2(m_y - y, m_x - x) - theta``
(wrapped), corrupted by ``N(0, diag(sigma_r^2, sigma_b^2))``. A landmark is visible
when ``r < r_max`` and ``|b| <= fov / 2`` (``fov = 2 pi``: a 360 degree sensor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RangeBearingSensor:
    """Sensor parameters.

    Parameters
    ----------
    r_max
        Maximum range (m); the paper's laser has 7 m.
    sigma_r
        Range noise standard deviation (m).
    sigma_b
        Bearing noise standard deviation (rad).
    fov
        Field of view (rad); ``2 pi`` is the paper's 360 degree sensor, smaller values
        give a fan centred on the heading.
    """

    r_max: float = 7.0
    sigma_r: float = 0.1
    sigma_b: float = float(np.deg2rad(1.0))
    fov: float = float(2.0 * np.pi)

    @property
    def R(self) -> np.ndarray:
        """2x2 measurement noise covariance of one landmark."""
        return np.diag([self.sigma_r**2, self.sigma_b**2])

    def visible(self, pose: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
        """Boolean mask of the landmarks (``k x 2``) within range and field of view."""
        d = landmarks - pose[:2]
        r = np.hypot(d[:, 0], d[:, 1])
        ok = r < self.r_max
        if self.fov < 2.0 * np.pi - 1e-12:
            b = (np.arctan2(d[:, 1], d[:, 0]) - pose[2] + np.pi) % (2.0 * np.pi) - np.pi
            ok &= np.abs(b) <= 0.5 * self.fov
        return ok


def observe(pose: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """Noise-free measurements ``(k x 2)`` of ``landmarks`` (``k x 2``) from ``pose``."""
    d = np.atleast_2d(landmarks) - pose[:2]
    r = np.hypot(d[:, 0], d[:, 1])
    b = (np.arctan2(d[:, 1], d[:, 0]) - pose[2] + np.pi) % (2.0 * np.pi) - np.pi
    return np.column_stack([r, b])


def observation_jacobians(pose: np.ndarray, landmarks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`observe` for ``k`` landmarks.

    Returns
    -------
    H_x, H_m
        ``(k, 2, 3)`` with respect to the pose and ``(k, 2, 2)`` with respect to the
        landmark position.
    """
    d = np.atleast_2d(landmarks) - pose[:2]
    dx, dy = d[:, 0], d[:, 1]
    q = dx * dx + dy * dy
    r = np.sqrt(q)
    k = d.shape[0]
    H_m = np.empty((k, 2, 2))
    H_m[:, 0, 0] = dx / r
    H_m[:, 0, 1] = dy / r
    H_m[:, 1, 0] = -dy / q
    H_m[:, 1, 1] = dx / q
    H_x = np.zeros((k, 2, 3))
    H_x[:, :, :2] = -H_m
    H_x[:, 1, 2] = -1.0
    return H_x, H_m


def inverse_observe(pose: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Landmark positions ``(k x 2)`` that produce measurements ``z`` (``k x 2``) from ``pose``."""
    z = np.atleast_2d(z)
    a = pose[2] + z[:, 1]
    return np.column_stack([pose[0] + z[:, 0] * np.cos(a), pose[1] + z[:, 0] * np.sin(a)])


def inverse_jacobians(pose: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`inverse_observe`: ``G_x (k, 2, 3)`` and ``G_z (k, 2, 2)``."""
    z = np.atleast_2d(z)
    a = pose[2] + z[:, 1]
    c, s = np.cos(a), np.sin(a)
    r = z[:, 0]
    k = z.shape[0]
    G_x = np.zeros((k, 2, 3))
    G_x[:, 0, 0] = 1.0
    G_x[:, 1, 1] = 1.0
    G_x[:, 0, 2] = -r * s
    G_x[:, 1, 2] = r * c
    G_z = np.empty((k, 2, 2))
    G_z[:, 0, 0] = c
    G_z[:, 0, 1] = -r * s
    G_z[:, 1, 0] = s
    G_z[:, 1, 1] = r * c
    return G_x, G_z
