"""Planar rigid transforms between the world frame and a robot's odom frame."""

from __future__ import annotations

import numpy as np


def in_frame(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World poses (..., 3) expressed in the frame whose world pose is ``origin`` (3,)."""
    c, s = np.cos(origin[2]), np.sin(origin[2])
    dx, dy = poses[..., 0] - origin[0], poses[..., 1] - origin[1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, poses[..., 2] - origin[2]], axis=-1)


def to_world(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Poses (..., 3) in the frame whose world pose is ``origin`` (3,), in the world frame."""
    c, s = np.cos(origin[2]), np.sin(origin[2])
    x, y = poses[..., 0], poses[..., 1]
    return np.stack(
        [origin[0] + c * x - s * y, origin[1] + s * x + c * y, poses[..., 2] + origin[2]], axis=-1
    )


def frame_origin(world: np.ndarray, local: np.ndarray) -> np.ndarray:
    """The world pose (3,) of the frame in which the world pose ``world`` reads ``local``."""
    theta = world[2] - local[2]
    c, s = np.cos(theta), np.sin(theta)
    return np.array(
        [world[0] - (c * local[0] - s * local[1]), world[1] - (s * local[0] + c * local[1]), theta]
    )
