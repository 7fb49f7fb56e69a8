"""How strongly each rule of the FIS fires along a trace (Section 3.2, the rules of Figure 4).

A rule's *firing strength* at one robot-step is what the Mamdani FIS computes from the four
logged inputs ``d_tar``, ``d_obs``, ``d_neb1``, ``d_neb2`` (:mod:`fpfm_cli.config.fis`):
``weight × min`` over its clauses of the clause's membership, each membership the linear
interpolation of its set sampled on ``resolution`` points of the universe, inputs clipped to
the universe (``d_obs = inf``, nothing seen, is the universe's upper end), as
:class:`~fpfm_cli.control.fis.FastFis` and scikit-fuzzy fuzzify.

Per robot (and pooled over robots and runs) an :class:`Activity` gives each rule's mean
strength and the share of steps in which it exceeds :data:`ACTIVE` (0.1), over all steps and
over the steps *near obstacles*, where ``d_obs < r_obs`` (an obstacle inside the detecting
range r^O of Eq. (2)). Rendering is :mod:`fpfm_cli.report.rule_activity_table`'s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from fpfm_cli.config.fis import INPUT_NAMES, FisSpec, FuzzyVariable, dropping
from fpfm_cli.results.folder import load_summary
from fpfm_cli.results.trace import trace_columns
from fpfm_cli.runtime.errors import FpfmError, problem

ACTIVE = 0.1  # a rule "fires" at a step where its strength exceeds this


def memberships(variable: FuzzyVariable, resolution: int, x: np.ndarray) -> dict[str, np.ndarray]:
    """Each set's membership at the points ``x`` (clipped to the universe), interpolated in
    the set's samples on the ``resolution``-point grid as scikit-fuzzy does."""
    grid = variable.grid(resolution)
    x = np.clip(np.asarray(x, dtype=float), *variable.universe)
    return {name: np.interp(x, grid, mf.sample(grid)) for name, mf in variable.sets.items()}


def firing_strengths(spec: FisSpec, x: np.ndarray) -> np.ndarray:
    """Strengths ``(n, rules)`` of the rules of ``spec`` for inputs ``(n, 4)`` [d_tar, d_obs,
    d_neb1, d_neb2]: ``weight × min`` over each rule's clauses, the inputs of the rule groups
    ``spec`` drops held at free space (:attr:`FisSpec.held`), as the controller reads them."""
    x = np.array(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(INPUT_NAMES):
        raise ValueError(f"expected inputs of shape (n, 4), got {x.shape}")
    if np.isnan(x).any():
        raise ValueError("FIS input is NaN")
    for name, value in spec.held.items():  # a dropped group reads its inputs at free space
        x[:, INPUT_NAMES.index(name)] = value
    mu = {
        name: memberships(spec.inputs[name], spec.resolution, x[:, i])
        for i, name in enumerate(INPUT_NAMES)
    }
    strengths = [
        rule.weight * np.min([mu[var][term] for var, term in rule.if_.items()], axis=0)
        for rule in spec.rules
    ]
    return np.stack(strengths, axis=1).reshape(len(x), len(spec.rules))


@dataclass(frozen=True)
class Activity:
    """Sums over robot-steps of each rule's strength and of its steps above :data:`ACTIVE`,
    over all steps and over the steps near obstacles; ``+`` pools two of them."""

    steps: int
    near_steps: int
    strength: np.ndarray  # (rules,) Σ strength
    active: np.ndarray  # (rules,) # steps with strength > ACTIVE
    near_strength: np.ndarray
    near_active: np.ndarray

    def __add__(self, other: Activity) -> Activity:
        return Activity(
            self.steps + other.steps,
            self.near_steps + other.near_steps,
            self.strength + other.strength,
            self.active + other.active,
            self.near_strength + other.near_strength,
            self.near_active + other.near_active,
        )

    @property
    def mean(self) -> np.ndarray:
        """Each rule's mean strength over all steps."""
        return self.strength / self.steps if self.steps else np.full(len(self.strength), math.nan)

    @property
    def share(self) -> np.ndarray:
        """Each rule's share of steps with strength > :data:`ACTIVE`."""
        return self.active / self.steps if self.steps else np.full(len(self.active), math.nan)

    @property
    def near_mean(self) -> np.ndarray:
        """Mean strength over the steps near obstacles (NaN if there are none)."""
        n = self.near_steps
        return self.near_strength / n if n else np.full(len(self.near_strength), math.nan)

    @property
    def near_share(self) -> np.ndarray:
        """Share of the steps near obstacles with strength > :data:`ACTIVE` (NaN if none)."""
        n = self.near_steps
        return self.near_active / n if n else np.full(len(self.near_active), math.nan)


def activity(strengths: np.ndarray, near: np.ndarray) -> Activity:
    """The :class:`Activity` of strengths ``(n, rules)``; ``near`` ``(n,)`` marks the steps
    near obstacles."""
    near = np.asarray(near, dtype=bool)
    active = strengths > ACTIVE
    return Activity(
        len(strengths),
        int(near.sum()),
        strengths.sum(axis=0),
        active.sum(axis=0),
        strengths[near].sum(axis=0),
        active[near].sum(axis=0),
    )


def pooled(activities: Iterable[Activity]) -> Activity:
    """The sum of several :class:`Activity` (robots, runs)."""
    items = list(activities)
    if not items:
        raise ValueError("nothing to pool")
    total = items[0]
    for item in items[1:]:
        total = total + item
    return total


def trace_activity(spec: FisSpec, trace: Mapping[str, Any], r_obs: float) -> dict[int, Activity]:
    """robot → :class:`Activity` of one trace's rows (columns ``robot`` and the FIS inputs;
    a DataFrame or :func:`~fpfm_cli.results.trace.trace_columns`' arrays)."""
    x = np.column_stack([np.asarray(trace[name], dtype=float) for name in INPUT_NAMES])
    robot = np.asarray(trace["robot"]).astype(int)
    strengths = firing_strengths(spec, x)
    near = x[:, 1] < r_obs
    return {int(k): activity(strengths[robot == k], near[robot == k]) for k in np.unique(robot)}


def spec_in_force(spec: FisSpec, controller: str) -> FisSpec:
    """The FIS a run of ``controller`` evaluated: ``spec`` with the rule group of an ablation
    (a :class:`~fpfm_cli.experiment.controllers.FisDropping` entry) dropped as well."""
    from fpfm_cli.experiment.controllers import CONTROLLERS, FisDropping

    entry = CONTROLLERS.get(controller)
    factory = entry.factory if entry is not None else None
    return dropping(spec, factory.group) if isinstance(factory, FisDropping) else spec


@dataclass(frozen=True)
class FolderActivity:
    """The rule activity of a results folder: the FIS in force (summary.json's, before an
    ablation drops a group) and, per (controller, run, robot), an :class:`Activity`."""

    spec: FisSpec
    r_obs: float
    robots: dict[tuple[str, int, int], Activity]

    def of(self, controller: str | None = None) -> Activity:
        """Pooled over every run and robot (of ``controller`` if given)."""
        return pooled(a for (c, _, _), a in self.robots.items() if controller in (None, c))

    @property
    def controllers(self) -> list[str]:
        return list(dict.fromkeys(c for c, _, _ in self.robots))


def folder_activity(folder: Path) -> FolderActivity:
    """Rule activity of every run in ``folder`` whose trace logs the FIS inputs (the fis and
    fixed controllers'; a run whose input columns are all NaN, a ROS 2 controller's, left out),
    with summary.json's FIS and r_obs; :class:`FpfmError` if none does, or if a trace has NaN
    inputs at some steps only."""
    source = Path(folder) / "summary.json"
    summary = load_summary(source)
    try:
        spec = FisSpec.model_validate(summary.get("fis"))
    except ValidationError:
        raise FpfmError(
            problem(str(source), "fis", "the FIS in force (fpfm run writes it)")
        ) from None
    r_obs = summary["settings"].get("controller", {}).get("r_obs")
    if not isinstance(r_obs, int | float) or not r_obs > 0:
        where = "settings.controller.r_obs"
        raise FpfmError(problem(str(source), where, "a distance > 0", r_obs))
    robots = {}
    for run in summary["runs"]:
        declared = run.get("diagnostics")  # None in summaries written before it was recorded
        if declared is not None and not set(INPUT_NAMES) <= set(declared):
            continue
        columns = trace_columns(Path(folder) / run["trace"])
        if not set(INPUT_NAMES) <= set(columns):
            continue
        missing = np.isnan(np.column_stack([columns[name] for name in INPUT_NAMES])).any(axis=1)
        if missing.all():  # the columns are there but empty (a ROS 2 controller's run)
            continue
        if missing.any():
            raise FpfmError(
                f"{Path(folder) / run['trace']}: expected the FIS inputs at every step, found "
                f"NaN in {int(missing.sum())} of {len(missing)} rows"
            )
        in_force = spec_in_force(spec, run["controller"])
        for robot, item in trace_activity(in_force, columns, r_obs).items():
            robots[run["controller"], int(run["run"]), robot] = item
    if not robots:
        expected = "runs whose traces log d_tar, d_obs, d_neb1, d_neb2 (fis or fixed)"
        raise FpfmError(problem(str(source), "runs", expected, "none"))
    return FolderActivity(spec, float(r_obs), robots)
