"""Differential-drive (unicycle) motion model, its Jacobians, and a waypoint follower.

The robot state is the pose ``(x, y, theta)``; the control is ``u = (v, omega)``
(forward speed, turn rate) held for one control step ``dt``. Odometry measures the
control with additive Gaussian noise of standard deviations ``(sigma_v, sigma_omega)``;
the EKF predicts with the measured control and the process noise that this control
noise induces, ``Q = F_u diag(sigma_v^2, sigma_omega^2) F_u^T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to ``[-pi, pi)``."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def move(pose: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Apply one Euler step of the unicycle model.

    Parameters
    ----------
    pose
        ``(x, y, theta)``.
    u
        ``(v, omega)``.
    dt
        Step length in seconds.

    Returns
    -------
    numpy.ndarray
        The new pose (heading wrapped to ``[-pi, pi)``).
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    v, w = float(u[0]), float(u[1])
    # Euler step with the heading at the start of the step: the same model the EKF
    # linearises, so the filter's prediction is unbiased for the simulated truth
    return np.array([x + v * dt * np.cos(th), y + v * dt * np.sin(th), wrap_angle(th + w * dt)])


def motion_jacobians(pose: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`move` with respect to the pose (3x3) and the control (3x2)."""
    th = float(pose[2])
    v = float(u[0])
    c, s = np.cos(th), np.sin(th)
    F_x = np.array([[1.0, 0.0, -v * dt * s], [0.0, 1.0, v * dt * c], [0.0, 0.0, 1.0]])
    F_u = np.array([[dt * c, 0.0], [dt * s, 0.0], [0.0, dt]])
    return F_x, F_u


def process_noise(
    pose: np.ndarray, u: np.ndarray, dt: float, sigma_v: float, sigma_omega: float
) -> np.ndarray:
    """Process noise ``Q = F_u M F_u^T`` induced by odometry noise ``M = diag(sigma_v^2, sigma_omega^2)``."""
    _, F_u = motion_jacobians(pose, u, dt)
    M = np.diag([sigma_v**2, sigma_omega**2])
    return F_u @ M @ F_u.T


@dataclass(frozen=True)
class WaypointController:
    """Waypoint follower: proportional turn rate, speed V scaled by the cosine of the heading error.

    Parameters
    ----------
    speed
        Forward speed V (m/s).
    gain
        Turn-rate gain on the heading error (1/s).
    max_turn_rate
        Saturation of the turn rate (rad/s).
    tolerance
        A waypoint counts as reached within this distance (m).
    """

    speed: float = 1.0
    gain: float = 5.0
    max_turn_rate: float = 1.5
    tolerance: float = 0.2

    def control(self, pose: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Control ``(v, omega)`` that steers ``pose`` toward ``target``."""
        dx, dy = float(target[0] - pose[0]), float(target[1] - pose[1])
        err = wrap_angle(np.arctan2(dy, dx) - float(pose[2]))
        w = min(max(float(self.gain * err), -self.max_turn_rate), self.max_turn_rate)  # np.clip's value
        # slow down while facing away (turn on the spot at 90 degrees or more): a robot
        # driving at full speed could orbit a target inside its turning circle forever
        v = self.speed * max(0.0, float(np.cos(err)))
        return np.array([v, w])

    def reached(self, pose: np.ndarray, target: np.ndarray) -> bool:
        """True when ``pose`` is within :attr:`tolerance` of ``target``."""
        return bool(np.hypot(target[0] - pose[0], target[1] - pose[1]) < self.tolerance)
