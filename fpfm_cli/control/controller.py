"""The controller of Eq. (4): u = k_tar f^T + k_obs sum f^O + k_form sum f^F, then (v, omega).

The gains come from the FIS of Section 3.2 (``FisGains``) or are constant (``FixedGains``,
the paper's "traditional PFM"). Each robot's command depends only on its own row of the
observation: its pose, its scan, its target and the broadcasts it received.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.forces import formation_force, obstacle_force, target_force
from fpfm_cli.control.perception import perceive
from fpfm_cli.interfaces import Command, Observation


@dataclass(frozen=True)
class ControllerParams:
    """Everything a robot's controller is configured with (no simulator state)."""

    r_tar: float
    r_obs: float
    pairs: np.ndarray  # (P, 3) formation neighbours [i, j, r^F_ij] the robots agreed on
    k_v: float
    k_omega: float
    v_max: float
    omega_max: float
    epsilon: float
    force_clip: float
    blend: float
    perception: str
    jump: float
    neighbour_reach: float  # body radius + margin: beams this close to a neighbour are dropped


class GainSchedule(Protocol):
    """Gains (N, 3) [k_tar, k_obs, k_form] from the FIS inputs (N, 4)."""

    def __call__(self, distances: np.ndarray) -> np.ndarray: ...


class FisGains:
    """Gains tuned every step by the Mamdani FIS (Section 3.2, Figure 4)."""

    def __init__(self, fis: FastFis) -> None:
        self.fis = fis

    def __call__(self, distances: np.ndarray) -> np.ndarray:
        return self.fis.evaluate(distances)


class FixedGains:
    """Constant gains: the traditional potential-field method."""

    def __init__(self, k_tar: float, k_obs: float, k_form: float) -> None:
        self.gains = np.array([k_tar, k_obs, k_form], dtype=float)

    def __call__(self, distances: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.gains, (len(distances), 3))


def nearest_two(pose: np.ndarray, view: np.ndarray) -> np.ndarray:
    """d_neb1, d_neb2 (N, 2): each robot's two nearest neighbours by received position."""
    n = len(pose)
    rel = view - pose[:, None, :2]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    dist[np.arange(n), np.arange(n)] = np.inf
    if n < 3:
        dist = np.concatenate([dist, np.full((n, 3 - n), np.inf)], axis=1)
    return np.sort(np.partition(dist, 1, axis=1)[:, :2], axis=1)


def to_velocity(
    u: np.ndarray, theta: np.ndarray, p: ControllerParams
) -> tuple[np.ndarray, np.ndarray]:
    """u -> (v, omega): heading error e, omega = sat(k_omega e), forward-only v."""
    norm = np.hypot(u[:, 0], u[:, 1])
    e = (np.arctan2(u[:, 1], u[:, 0]) - theta + np.pi) % (2 * np.pi) - np.pi
    e = np.where(norm > 0, e, 0.0)
    omega = np.minimum(np.maximum(p.k_omega * e, -p.omega_max), p.omega_max)
    v = np.minimum(p.v_max, p.k_v * norm) * np.maximum(np.cos(e), 0.0)
    return v, omega


class PotentialFieldController:
    """The potential-field controller of every robot of a team, batched over robots."""

    def __init__(self, params: ControllerParams, gains: GainSchedule) -> None:
        self.params = params
        self.gains = gains

    def __call__(self, obs: Observation) -> Command:
        p = self.params
        pos = obs.pose[:, :2]
        obstacles = perceive(
            obs.pose, obs.scan_pose, obs.scan, obs.scan_angles, obs.range_min, obs.neighbours,
            model=p.perception, jump=p.jump, reach=p.neighbour_reach, r_obs=p.r_obs,
        )  # fmt: skip
        diff = pos - obs.target
        d_tar = np.hypot(diff[:, 0], diff[:, 1])
        d_neb = nearest_two(obs.pose, obs.neighbours)
        distances = np.column_stack([d_tar, obstacles.d_obs, d_neb])
        k = self.gains(distances)
        n = len(pos)
        u = (
            k[:, 0:1] * target_force(pos, obs.target, p.r_tar, p.epsilon)
            + k[:, 1:2] * obstacle_force(
                n, obstacles.robot, obstacles.distance, obstacles.away,
                p.r_obs, p.epsilon, p.force_clip,
            )
            + k[:, 2:3] * formation_force(
                pos, obs.neighbours, p.pairs, p.epsilon, p.force_clip, p.blend
            )
        )  # fmt: skip
        v, omega = to_velocity(u, obs.pose[:, 2], p)
        diagnostics = {
            "d_tar": d_tar, "d_obs": obstacles.d_obs, "d_neb1": d_neb[:, 0], "d_neb2": d_neb[:, 1],
            "k_tar": k[:, 0], "k_obs": k[:, 1], "k_form": k[:, 2],
        }  # fmt: skip
        return Command(v, omega, diagnostics)
