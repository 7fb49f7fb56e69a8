"""A run's value of each per-run statistic, with its label, unit, decimals and better side
(what sweeps and the store's tables show)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fpfm_cli.analysis import compare
from fpfm_cli.results.metrics import RUN_VALUE, run_value


@dataclass(frozen=True)
class Statistic:
    """How a per-run statistic is labelled and rounded, and which way is better."""

    label: str
    unit: str
    decimals: int
    higher_is_better: bool = False

    @property
    def heading(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label


STATISTICS = {
    "success": Statistic("arrived", "fraction of robots", 2, True),
    "collided": Statistic("runs with a contact", "fraction of runs", 2),
    "stall": Statistic(f"runs with a stall > {compare.STALL:g} s", "fraction of runs", 2),
    "avg_E_t": Statistic("avg E_t", "m", 4),
    "max_E_t": Statistic("max E_t", "m", 4),
    "accuracy_t": Statistic("tracking accuracy", "%", 2, True),
    "avg_E_f": Statistic("avg E_f", "m", 4),
    "min_E_f": Statistic("min E_f", "m", 4),
    "max_E_f": Statistic("max E_f", "m", 4),
    "accuracy_f": Statistic("formation accuracy", "%", 2, True),
    "min_clearance": Statistic("min clearance", "m", 3, True),
    "min_robot_distance": Statistic("min robot–robot distance", "m", 3, True),
    "collision_steps": Statistic("steps in contact", "robot-steps", 0),
    "stuck_time": Statistic("stuck time", "s", 1),
    "longest_stuck": Statistic("longest stuck episode", "s", 1),
    "omega_reversals_per_s": Statistic("ω reversals", "1/s", 3),
    "dheading_near_obstacles": Statistic("|Δθ| per step near obstacles", "rad", 4),
    "passed_gates": Statistic("through every gate", "fraction of robots", 2, True),
    "arrival_time": Statistic("arrival of the last robot", "s", 1),
}
BINARY = ("collided", "stall")  # 0/1 per run: Wilson intervals


def run_statistics(run: dict[str, Any]) -> dict[str, float]:
    """A run's value of every statistic of :data:`STATISTICS` (NaN where undefined)."""
    value = {name: run_value(run["robots"], name) for name in RUN_VALUE}
    value["stall"] = float(value["longest_stuck"] > compare.STALL)  # NaN (no robot): 0
    return {name: value[name] for name in STATISTICS}
