"""The controller of Eq. (4): u = k_tar f^T + k_obs sum f^O + k_form sum f^F, then (v, omega).

The gains come from the FIS of Section 3.2 (``FisGains``) or are constant (``FixedGains``,
the paper's "traditional PFM"). Each robot's command depends only on its own row of the
observation: its pose, its scan, its target and the broadcasts it received.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.forces import control_input_runs
from fpfm_cli.control.perception import Obstacles, perceive
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.runtime.kernels import kernel


@dataclass(frozen=True)
class ControllerParams:
    """Everything a robot's controller is configured with (no simulator state)."""

    r_tar: float
    r_obs: float
    pairs: np.ndarray  # (P, 3) formation neighbours [i, j, r^F_ij], i, j rows of the observation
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


@kernel()
def fis_inputs(
    pose: np.ndarray, target: np.ndarray, view: np.ndarray, d_obs: np.ndarray
) -> np.ndarray:
    """The FIS inputs (N, 4) [d_tar, d_obs, d_neb1, d_neb2]; d_neb1 <= d_neb2 are each robot's
    two nearest neighbours by received position (inf when missing)."""
    n = len(pose)
    if target.shape != (n, 2) or view.shape != (n, n, 2) or d_obs.shape != (n,):
        raise ValueError("fis_inputs: expected target (N, 2), view (N, N, 2), d_obs (N,)")
    out = np.empty((n, 4))
    for i in range(n):
        out[i, 0] = math.hypot(pose[i, 0] - target[i, 0], pose[i, 1] - target[i, 1])
        out[i, 1] = d_obs[i]
        first = second = np.inf
        for j in range(n):
            if j != i:
                d = math.hypot(view[i, j, 0] - pose[i, 0], view[i, j, 1] - pose[i, 1])
                if d < first:
                    first, second = d, first
                elif d < second:
                    second = d
        out[i, 2], out[i, 3] = first, second
    return out


@kernel()
def fis_inputs_runs(
    pose: np.ndarray, target: np.ndarray, view: np.ndarray, d_obs: np.ndarray
) -> np.ndarray:
    """:func:`fis_inputs` of each of R independent runs: (R, N, 4)."""
    out = np.empty((*target.shape[:2], 4))
    for r in range(len(pose)):
        out[r] = fis_inputs(pose[r], target[r], view[r], d_obs[r])
    return out


@kernel()
def to_velocity(
    u: np.ndarray, theta: np.ndarray, k_v: float, k_omega: float, v_max: float, omega_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """u (N, 2) -> (v, omega): heading error ``e = wrap(atan2 u - theta)``,
    ``omega = sat(k_omega e)``, forward-only ``v = min(k_v |u|, v_max) max(cos e, 0)``."""
    n = len(u)
    if theta.shape != (n,):
        raise ValueError("to_velocity: expected u (N, 2) and theta (N,)")
    v, omega = np.empty(n), np.empty(n)
    for i in range(n):
        norm = math.hypot(u[i, 0], u[i, 1])
        heading = math.atan2(u[i, 1], u[i, 0])
        e = (heading - theta[i] + math.pi) % (2 * math.pi) - math.pi if norm > 0 else 0.0
        omega[i] = min(max(k_omega * e, -omega_max), omega_max)
        v[i] = min(k_v * norm, v_max) * max(math.cos(e), 0.0)  # NaN-first: NaN stays NaN
    return v, omega


class PotentialFieldController:
    """The potential-field controller of every robot of a team, batched over robots, and
    over independent runs (:meth:`batch`)."""

    def __init__(self, params: ControllerParams, gains: GainSchedule) -> None:
        self.params = params
        self.gains = gains

    def obstacles(self, obs: Observation) -> Obstacles:
        """The obstacles of Eq. (2) each robot perceives in ``obs`` (its scan, its model);
        with a leading run axis, those of every run (:attr:`Obstacles.starts`)."""
        p = self.params
        return perceive(
            obs.pose,
            obs.scan_pose,
            obs.scan,
            obs.scan_angles,
            obs.range_min,
            obs.neighbours,
            model=p.perception,
            jump=p.jump,
            reach=p.neighbour_reach,
            r_obs=p.r_obs,
        )

    def __call__(self, obs: Observation) -> Command:
        runs = Observation(
            obs.t,
            obs.pose[None],
            obs.scan[None],
            obs.scan_pose[None],
            obs.scan_angles,
            obs.range_min,
            obs.target[None],
            obs.neighbours[None],
        )
        cmd = self.batch(runs)
        return Command(cmd.v[0], cmd.omega[0], {k: v[0] for k, v in cmd.diagnostics.items()})

    def batch(self, obs: Observation) -> Command:
        """Commands (R, N) of R independent runs (observation arrays with a leading run axis),
        each run's computed from its own rows only."""
        p = self.params
        pose = np.ascontiguousarray(obs.pose)
        pos = np.ascontiguousarray(pose[..., :2])
        target = np.ascontiguousarray(obs.target)
        view = np.ascontiguousarray(obs.neighbours)
        obstacles = self.obstacles(obs)
        assert obstacles.starts is not None
        distances = fis_inputs_runs(pose, target, view, obstacles.d_obs)
        shape = distances.shape[:2]
        k = np.ascontiguousarray(self.gains(distances.reshape(-1, 4))).reshape(*shape, 3)
        u = control_input_runs(
            k,
            pos,
            target,
            view,
            p.pairs,
            obstacles.robot,
            obstacles.distance,
            obstacles.away,
            obstacles.starts,
            p.r_tar,
            p.r_obs,
            p.epsilon,
            p.force_clip,
            p.blend,
        )
        theta = np.ascontiguousarray(pose[..., 2]).ravel()
        v, omega = to_velocity(u.reshape(-1, 2), theta, p.k_v, p.k_omega, p.v_max, p.omega_max)
        diagnostics = {
            "d_tar": distances[..., 0],
            "d_obs": distances[..., 1],
            "d_neb1": distances[..., 2],
            "d_neb2": distances[..., 3],
            "k_tar": k[..., 0],
            "k_obs": k[..., 1],
            "k_form": k[..., 2],
        }
        return Command(v.reshape(shape), omega.reshape(shape), diagnostics)
