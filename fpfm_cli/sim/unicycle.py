"""Unicycle kinematics of a differential-drive robot, integrated exactly over a step.

numba kernels, looping over robots.
"""

from __future__ import annotations

import numpy as np

from fpfm_cli.runtime.kernels import kernel

# below this |omega| [rad/s] a step is integrated as a straight line (compiled into integrate)
STRAIGHT_OMEGA = 1e-9


@kernel()
def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


@kernel()
def saturate(
    v: np.ndarray, omega: np.ndarray, v_max: float, omega_max: float, wheel_separation: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Clip |v| <= v_max and |omega| <= omega_max (TurtleBot3 Burger limits by default); with
    a ``wheel_separation`` L > 0, then scale (v, omega) together (the curvature is kept) so
    that both wheels' speeds |v +- omega L/2| stay within v_max."""
    v_out, omega_out = np.empty(len(v)), np.empty(len(v))
    for i in range(len(v)):
        v_i = min(max(v[i], -v_max), v_max)
        omega_i = min(max(omega[i], -omega_max), omega_max)
        fastest = abs(v_i) + abs(omega_i) * (wheel_separation / 2)  # |v_i| <= v_max if L = 0
        scale = v_max / fastest if fastest > v_max else 1.0
        v_out[i], omega_out[i] = v_i * scale, omega_i * scale
    return v_out, omega_out


@kernel()
def integrate(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Pose (N, 3) after ``dt`` at constant (v, omega): the exact arc, a line when omega ~ 0."""
    out = np.empty((len(pose), 3))
    for i in range(len(pose)):
        x, y, theta = pose[i, 0], pose[i, 1], pose[i, 2]
        theta_new = theta + omega[i] * dt
        if abs(omega[i]) > STRAIGHT_OMEGA:
            dx = v[i] / omega[i] * (np.sin(theta_new) - np.sin(theta))
            dy = -v[i] / omega[i] * (np.cos(theta_new) - np.cos(theta))
        else:
            dx, dy = v[i] * dt * np.cos(theta), v[i] * dt * np.sin(theta)
        out[i, 0], out[i, 1], out[i, 2] = x + dx, y + dy, wrap_angle(theta_new)
    return out
