"""A pose estimate from wheel encoders and a gyro with seeded drift, as a TurtleBot3 Burger
dead-reckons (docs/reconstruction.md, "Odometry"). With an experiment's ``odometry:``, the
simulator hands it to the controller and the broadcasts in place of the true pose.

Per step of ``dt`` with the applied ``(v, ω)`` of each robot (the trace's ``v``, ``omega``):

- the wheels turn by ``(v ∓ ω L/2) dt / r`` (the applied command: where contact stops or
  deflects a body, its wheels slip); each encoder counts whole ticks of
  ``2π / ticks_per_rev`` of its wheel's absolute angle, and the distance driven is
  ``Δs = r (Δφ̂_left + Δφ̂_right) / 2`` from the tick differences;
- the gyro reads ``ω + b + n``: ``b`` a bias drawn once per robot from
  ``N(0, gyro_bias²)`` (what start-up calibration leaves), ``n`` white noise of density
  ``gyro_noise`` (per sample ``N(0, gyro_noise² / dt)``); the heading estimate integrates it,
  ``θ̂ += (ω + b + n) dt`` (the TurtleBot3 node's odometry takes its heading from the IMU);
- the position advances by ``Δs`` along the midpoint heading ``θ̂ + Δθ̂ / 2`` (the TurtleBot3
  node's rule; the simulator's true pose follows the exact arc, whose chord is shorter by
  ``v dt − 2 (v/ω) sin(ω dt / 2) ≤ v dt (ω dt)² / 24``: the only difference left without
  noise, bias and ticks, tests/sim/test_odometry_sim.py).

On a straight drive at speed v the heading error is a random walk (plus ``b t``), so the
lateral error ``y_n = v dt Σ_i η_i (n − i + ½)`` has variance
``v² gyro_noise² dt³ (n³/3 − n/12) → v² gyro_noise² t³ / 3`` (tests/sim/test_odometry.py).
Cosines and sines are libm's (``math``), element by element: the same bits on any CPU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OdometryModel:
    """A robot's dead-reckoning sensors: encoder ticks per wheel revolution, wheel radius and
    separation [m], the gyro's white-noise density [rad/s/√Hz] and the standard deviation of
    its per-robot bias [rad/s] (the TurtleBot3 Burger's figures are the defaults of
    :class:`fpfm_cli.config.odometry.Odometry`)."""

    ticks_per_rev: int
    wheel_radius: float
    wheel_separation: float
    gyro_noise: float
    gyro_bias: float


def _cos_sin(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    values = angle.ravel().tolist()
    cos = np.array([math.cos(a) for a in values]).reshape(angle.shape)
    return cos, np.array([math.sin(a) for a in values]).reshape(angle.shape)


class Odometry:
    """Dead-reckoned poses [x, y, θ] of N robots from their start poses ``(N, 3)``, drawing the
    gyro's bias and noise from ``rng`` (a run's own stream); or of R independent runs from
    ``(R, N, 3)`` with one generator per run, each run drawing from its own as if alone.
    The heading is not wrapped."""

    def __init__(
        self,
        model: OdometryModel,
        start: np.ndarray,
        rng: np.random.Generator | Sequence[np.random.Generator],
    ):
        self.model = model
        self.pose = np.array(start, dtype=float)
        self._rngs = list(rng) if isinstance(rng, Sequence) else [rng]
        self._n = self.pose.shape[-2]
        if self.pose.shape[-1] != 3 or self.pose.size != 3 * self._n * len(self._rngs):
            raise ValueError(
                f"Odometry: expected start poses (N, 3) or (R, N, 3) for R generators, found "
                f"{self.pose.shape} for {len(self._rngs)}"
            )
        shape = self.pose.shape[:-1]
        self.bias = (
            self._draw(model.gyro_bias).reshape(shape) if model.gyro_bias > 0 else np.zeros(shape)
        )
        self._wheel = np.zeros((*shape, 2))  # true wheel angles (left, right) [rad]
        self._ticks = np.zeros((*shape, 2))  # encoder counts

    def _draw(self, sigma: float) -> np.ndarray:
        """N normal values of standard deviation ``sigma`` from each run's generator."""
        return np.concatenate([g.normal(0.0, sigma, self._n) for g in self._rngs])

    def step(self, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        """Advance by one step of the applied speeds ``v``, ``omega`` (the poses' shape without
        the last axis); the estimate, its heading wrapped to [-π, π) as the simulator's."""
        m = self.model
        v, omega = np.asarray(v, dtype=float), np.asarray(omega, dtype=float)
        half = omega * (m.wheel_separation / 2)
        self._wheel[..., 0] += (v - half) * (dt / m.wheel_radius)
        self._wheel[..., 1] += (v + half) * (dt / m.wheel_radius)
        ticks = np.floor(self._wheel * (m.ticks_per_rev / (2 * math.pi)))
        turned = (ticks - self._ticks) * (2 * math.pi / m.ticks_per_rev)
        self._ticks = ticks
        distance = m.wheel_radius * (turned[..., 0] + turned[..., 1]) / 2
        noise = self._draw(m.gyro_noise / math.sqrt(dt)).reshape(omega.shape)
        dtheta = (omega + self.bias + noise) * dt
        cos, sin = _cos_sin(self.pose[..., 2] + dtheta / 2)
        self.pose[..., 0] += distance * cos
        self.pose[..., 1] += distance * sin
        self.pose[..., 2] += dtheta  # unwrapped inside: the integral of the gyro
        estimate = self.pose.copy()
        estimate[..., 2] = (estimate[..., 2] + np.pi) % (2 * np.pi) - np.pi
        return estimate
