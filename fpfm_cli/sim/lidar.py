"""The ROBOTIS LDS-01 360° laser distance sensor of the TurtleBot3 Burger, emulated in 2D.

Beam k points at k·2π/B in the robot frame (counter-clockwise, 0 = heading), as the LDS-01
ROS driver publishes it (angle_min 0, angle_increment 1°). Ranges follow ROS REP 117: a
reading below ``range_min`` is -inf, a reading above ``range_max`` or no return is +inf.

Noise models (zero-mean Gaussian, added to the true range before REP 117 is applied):

- ``"none"``: exact ranges.
- ``"gaussian"``: constant σ = ``sigma`` (ROBOTIS' own Gazebo model: σ = 0.01 m).
- ``"lds01"``: the datasheet's *precision* read as one standard deviation: σ = 0.010 m for a
  true range below 0.5 m, σ = 0.035 · r from 0.5 m on (the datasheet's ±10 mm for 120–499 mm
  and ±3.5 % for 500–3500 mm). Its accuracy figures (±15 mm, ±5 %) describe a bias that varies
  from unit to unit; it is not modelled.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from fpfm_cli.runtime.kernels import kernel
from fpfm_cli.sim.geometry import Worlds, ray_cast, world_spans

NoiseModel = Literal["none", "gaussian", "lds01"]
NOISE_MODELS: tuple[str, ...] = ("none", "gaussian", "lds01")
LDS01_NEAR = 0.5  # [m] the datasheet's boundary between absolute and relative precision
LDS01_SIGMA_NEAR = 0.010  # [m]
LDS01_SIGMA_RELATIVE = 0.035
NOISE_REACH = 6.0  # noisy scans look this many σ beyond range_max


@dataclass(frozen=True)
class LidarModel:
    """Beam layout, range limits and noise of a 2D scanning LiDAR (LDS-01 defaults)."""

    beams: int = 360
    range_min: float = 0.12  # [m]
    range_max: float = 3.5  # [m]
    noise: NoiseModel = "gaussian"
    sigma: float = 0.01  # [m] standard deviation of the "gaussian" model

    def __post_init__(self) -> None:
        if not (isinstance(self.beams, int | np.integer) and self.beams >= 1):
            raise ValueError(f"beams must be a positive integer, found {self.beams!r}")
        if not 0 <= self.range_min < self.range_max < np.inf:
            raise ValueError(
                f"expected 0 <= range_min < range_max < inf, found {self.range_min}, "
                f"{self.range_max}"
            )
        if self.noise not in NOISE_MODELS:
            raise ValueError(f"noise must be one of {NOISE_MODELS}, found {self.noise!r}")
        if not 0 <= self.sigma < np.inf:
            raise ValueError(f"sigma must be >= 0, found {self.sigma}")

    @cached_property
    def angles(self) -> np.ndarray:
        """(B,) beam angles in the robot frame [rad]: k·2π/B, counter-clockwise from heading."""
        angles = np.arange(self.beams) * (2.0 * np.pi / self.beams)
        angles.setflags(write=False)
        return angles

    def sigma_at(self, ranges: ArrayLike) -> np.ndarray:
        """Noise standard deviation [m] at the given true (finite) ranges."""
        ranges = np.asarray(ranges, dtype=np.float64)
        if self.noise == "none":
            return np.zeros_like(ranges)
        if self.noise == "gaussian":
            return np.full_like(ranges, self.sigma)
        return np.where(ranges < LDS01_NEAR, LDS01_SIGMA_NEAR, LDS01_SIGMA_RELATIVE * ranges)

    def scan(
        self,
        poses: ArrayLike,
        shapes: Worlds,
        radius: float | ArrayLike,
        rng: np.random.Generator | Sequence[np.random.Generator | None] | None,
        noisy: bool = True,
    ) -> np.ndarray:
        """(N, B) ranges seen from each robot centre (poses (N, 3) [x, y, theta]); for a
        batch of R independent runs, poses (R, N, 3) and one ``rng`` per run give (R, N, B).

        Each robot sees ``shapes`` (one :class:`Shapes`, or run r's at ``shapes[r]``) and the
        bodies of the other robots of its run (circles of ``radius``, a float or (N,), at
        their positions), never its own. With noise, exactly
        one ``rng.standard_normal((N, B))`` is drawn per call and run whatever the scene, so
        the random stream does not depend on what was hit, nor a run's scan on the batch it
        is in; without noise (``noise="none"`` or ``noisy=False``) nothing is drawn and
        ``rng`` may be None. A noisy scan casts up to :attr:`reach`, so a true range just
        beyond range_max can still read within range.
        """
        poses = np.asarray(poses, dtype=np.float64)
        batched = poses.ndim == 3
        runs = poses if batched else poses[None]
        if runs.ndim != 3 or runs.shape[2] != 3:
            raise ValueError(f"poses: expected shape (N, 3) or (R, N, 3), found {poses.shape}")
        rngs = list(rng) if batched and rng is not None else [rng] * len(runs)  # type: ignore[arg-type]
        noisy = noisy and self.noise != "none"
        if noisy and (len(rngs) != len(runs) or any(g is None for g in rngs)):
            raise ValueError("a noisy scan needs an rng per run (or noisy=False)")
        n_runs, n = runs.shape[:2]
        bodies = np.empty((n_runs, n, n, 3))  # [r, i, j]: run r's robot j as its robot i sees it
        bodies[..., :2] = runs[:, None, :, :2]
        bodies[..., 2] = radius
        own = np.arange(n)
        bodies[:, own, own, 2] = 0.0  # a robot does not see itself
        flat = runs.reshape(-1, 3)
        angles = flat[:, 2:] + self.angles
        seen = bodies.reshape(-1, n, 3)
        ranges = np.empty((n_runs * n, self.beams))
        reach = self.reach if noisy else self.range_max
        for world, span in world_spans(shapes, n_runs):
            rows = slice(span.start * n, span.stop * n)
            ranges[rows] = ray_cast(flat[rows, :2], angles[rows], world, seen[rows], reach)
        noise = np.empty((n_runs * n if noisy else 0, self.beams))
        for r, g in enumerate(rngs if noisy else ()):
            g.standard_normal(out=noise[r * n : (r + 1) * n])  # type: ignore[union-attr]
        lds01 = self.noise == "lds01"
        limits = (self.reach, self.range_min, self.range_max)
        ranges = measured(ranges, noise, lds01, self.sigma, *limits)
        ranges = ranges.reshape(n_runs, n, self.beams)
        return ranges if batched else ranges[0]

    @cached_property
    def reach(self) -> float:
        """[m] how far a noisy scan looks: range_max + 6σ can still be read within range."""
        return self.range_max + NOISE_REACH * float(self.sigma_at(np.array(self.range_max)))


@kernel()
def measured(
    ranges: np.ndarray,
    noise: np.ndarray,
    lds01: bool,
    sigma: float,
    reach: float,
    range_min: float,
    range_max: float,
) -> np.ndarray:
    """True ranges (M, B) → measured REP 117 ranges, in place: plus ``noise`` (M, B) standard
    normals times σ at the true range capped at ``reach`` (finite where nothing is hit): the
    constant ``sigma``, or the LDS-01 model's (:meth:`LidarModel.sigma_at`); then
    REP 117: +inf above ``range_max``, -inf below ``range_min``. ``noise`` of size 0: none."""
    noisy = noise.size > 0
    if noisy and noise.shape != ranges.shape:
        raise ValueError("measured: noise and ranges differ in shape")
    for i in range(ranges.shape[0]):
        for k in range(ranges.shape[1]):
            r = ranges[i, k]
            if noisy:
                true = min(r, reach)
                if not lds01:
                    s = sigma
                elif true < LDS01_NEAR:
                    s = LDS01_SIGMA_NEAR
                else:
                    s = LDS01_SIGMA_RELATIVE * true
                r += noise[i, k] * s
            if r > range_max:
                r = np.inf
            if r < range_min:
                r = -np.inf
            ranges[i, k] = r
    return ranges
