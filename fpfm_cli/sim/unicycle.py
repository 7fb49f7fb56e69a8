"""Unicycle kinematics of a differential-drive robot, integrated exactly over a step."""

from __future__ import annotations

import numpy as np

STRAIGHT_OMEGA = 1e-9  # below this |omega| [rad/s] a step is integrated as a straight line


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def saturate(
    v: np.ndarray, omega: np.ndarray, v_max: float, omega_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Clip |v| <= v_max and |omega| <= omega_max (TurtleBot3 Burger limits by default)."""
    return np.minimum(np.maximum(v, -v_max), v_max), np.minimum(
        np.maximum(omega, -omega_max), omega_max
    )


def saturate_wheels(
    v: np.ndarray, omega: np.ndarray, wheel_max: float, wheel_separation: float
) -> tuple[np.ndarray, np.ndarray]:
    """Scale (v, omega) so that both wheels' speeds |v +- omega L/2| stay within ``wheel_max``."""
    fastest = np.abs(v) + np.abs(omega) * (wheel_separation / 2)
    over = fastest > wheel_max
    scale = np.where(over, wheel_max / np.where(over, fastest, 1.0), 1.0)
    return v * scale, omega * scale


def integrate(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Pose (N, 3) after ``dt`` at constant (v, omega): the exact arc, a line when omega ~ 0."""
    x, y, theta = pose.T
    turn = omega * dt
    arc = np.abs(omega) > STRAIGHT_OMEGA
    safe = np.where(arc, omega, 1.0)
    theta_new = theta + turn
    dx = np.where(arc, v / safe * (np.sin(theta_new) - np.sin(theta)), v * dt * np.cos(theta))
    dy = np.where(arc, -v / safe * (np.cos(theta_new) - np.cos(theta)), v * dt * np.sin(theta))
    return np.column_stack([x + dx, y + dy, wrap_angle(theta_new)])
