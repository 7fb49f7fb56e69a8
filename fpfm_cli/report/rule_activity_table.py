"""The rule-activity table: each rule of Figure 4 with its firing (analysis.rule_activity)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from fpfm_cli.analysis.rule_activity import ACTIVE, Activity, folder_activity
from fpfm_cli.config.fis import FisSpec
from fpfm_cli.report.markdown import markdown_table
from fpfm_cli.runtime.errors import FpfmError


def antecedent(spec: FisSpec, number: int) -> str:
    """Rule ``number``'s (1-based) if-part, as Figure 4 prints it: ``d_obs is Danger and …``."""
    return " and ".join(f"{var} is {term}" for var, term in spec.rules[number - 1].if_.items())


def rule_activity_table(spec: FisSpec, item: Activity, decimals: int = 3) -> str:
    """A pipe table: rule, antecedent, mean strength and share of steps above ACTIVE, overall
    and near obstacles (d_obs < r_obs); "—" near obstacles when no step was."""
    numbers = range(1, len(spec.rules) + 1)
    frame = pd.DataFrame(
        {
            "rule": list(numbers),
            "if": [antecedent(spec, k) for k in numbers],
            "mean strength": item.mean,
            f"share > {ACTIVE:g}": item.share,
            "mean near obstacles": item.near_mean,
            f"share > {ACTIVE:g} near obstacles": item.near_share,
        }
    )
    return markdown_table(frame, decimals, index=False)


def activity_sections(folder: Path, labels: dict[str, str] | None = None) -> list[str]:
    """report.md's and compare.md's "Rule activity": per controller of ``folder`` whose traces
    log the FIS inputs, :func:`rule_activity_table` of its runs and robots pooled
    (:func:`.rule_activity.folder_activity`); a line saying why when none does."""
    lines = ["## Rule activity", ""]
    try:
        found = folder_activity(folder)
    except FpfmError as error:
        return [*lines, f"No rule activity: {error}", ""]
    lines += [
        f"How strongly each rule of Figure 4 fired over every robot-step of the runs "
        f"(FIS inputs from the traces): mean firing strength and share of steps above "
        f"{ACTIVE:g}, overall and near obstacles (d_obs < r_obs = {found.r_obs:g} m). A fixed-"
        "gain run logs the inputs its robots would have given the FIS; a rule ablation's runs "
        "are read with the inputs of its dropped rules held at free space, as it read them.",
        "",
    ]
    for controller in found.controllers:
        item = found.of(controller)
        name = (labels or {}).get(controller, controller)
        lines += [
            f"### {name} (`{controller}`): {item.steps} robot-steps, {item.near_steps} near "
            "obstacles",
            "",
            rule_activity_table(found.spec, item),
        ]
    return lines
