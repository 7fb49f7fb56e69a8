"""A pose estimate from wheel encoders and a gyro with seeded drift, as a TurtleBot3 Burger
dead-reckons (docs/reconstruction.md, "Odometry"). Not wired into the simulator yet.

Per step of ``dt`` with the realised ``(v, ω)`` of each robot (no wheel slip):

- the wheels turn by ``(v ∓ ω L/2) dt / r``; each encoder counts whole ticks of
  ``2π / ticks_per_rev`` of its wheel's absolute angle, and the distance driven is
  ``Δs = r (Δφ̂_left + Δφ̂_right) / 2`` from the tick differences;
- the gyro reads ``ω + b + n``: ``b`` a bias drawn once per robot from
  ``N(0, gyro_bias²)`` (what start-up calibration leaves), ``n`` white noise of density
  ``gyro_noise`` (per sample ``N(0, gyro_noise² / dt)``); the heading estimate integrates it,
  ``θ̂ += (ω + b + n) dt`` (the TurtleBot3 node's odometry takes its heading from the IMU);
- the position advances by ``Δs`` along the midpoint heading ``θ̂ + Δθ̂ / 2``.

On a straight drive at speed v the heading error is a random walk (plus ``b t``), so the
lateral error ``y_n = v dt Σ_i η_i (n − i + ½)`` has variance
``v² gyro_noise² dt³ (n³/3 − n/12) → v² gyro_noise² t³ / 3`` (tests/sim/test_odometry.py).
Cosines and sines are libm's (``math``), element by element: the same bits on any CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEG = math.pi / 180


@dataclass(frozen=True)
class OdometryModel:
    """TurtleBot3 Burger's dead-reckoning sensors.

    ``ticks_per_rev`` is the DYNAMIXEL XL430-W250-T's 4096 pulses per revolution (ROBOTIS
    e-Manual; the paper names the actuator and its contact-less absolute encoder),
    ``wheel_radius`` 0.033 m and ``wheel_separation`` 0.160 m the Burger's (e-Manual). The gyro
    figures are fpfm's choice for the OpenCR's IMU (MPU9250 data sheet): noise density
    0.01 °/s/√Hz, and a residual bias of 0.01 °/s (1 σ, 36 °/h: a consumer MEMS gyro's in-run
    bias instability) after the start-up calibration.
    """

    ticks_per_rev: int = 4096
    wheel_radius: float = 0.033  # m
    wheel_separation: float = 0.160  # m
    gyro_noise: float = 0.01 * DEG  # rad/s/√Hz
    gyro_bias: float = 0.01 * DEG  # rad/s, standard deviation of the per-robot bias


def _cos_sin(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    values = angle.tolist()
    return np.array([math.cos(a) for a in values]), np.array([math.sin(a) for a in values])


class Odometry:
    """Dead-reckoned poses ``(N, 3)`` [x, y, θ] of N robots from their start poses, drawing
    the gyro's bias and noise from ``rng`` (a run's own stream)."""

    def __init__(self, model: OdometryModel, start: np.ndarray, rng: np.random.Generator):
        self.model = model
        self.pose = np.array(start, dtype=float).reshape(-1, 3)
        n = len(self.pose)
        self.bias = rng.normal(0.0, model.gyro_bias, n) if model.gyro_bias > 0 else np.zeros(n)
        self._rng = rng
        self._wheel = np.zeros((n, 2))  # true wheel angles (left, right) [rad]
        self._ticks = np.zeros((n, 2))  # encoder counts

    def step(self, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        """Advance by one step of the realised speeds ``v``, ``omega`` ``(N,)``; the estimate."""
        m = self.model
        v, omega = np.asarray(v, dtype=float), np.asarray(omega, dtype=float)
        half = omega * (m.wheel_separation / 2)
        self._wheel += np.column_stack([v - half, v + half]) * (dt / m.wheel_radius)
        ticks = np.floor(self._wheel * (m.ticks_per_rev / (2 * math.pi)))
        turned = (ticks - self._ticks) * (2 * math.pi / m.ticks_per_rev)
        self._ticks = ticks
        distance = m.wheel_radius * turned.mean(axis=1)
        noise = self._rng.normal(0.0, m.gyro_noise / math.sqrt(dt), len(v))
        dtheta = (omega + self.bias + noise) * dt
        cos, sin = _cos_sin(self.pose[:, 2] + dtheta / 2)
        self.pose[:, 0] += distance * cos
        self.pose[:, 1] += distance * sin
        self.pose[:, 2] += dtheta
        return self.pose.copy()
