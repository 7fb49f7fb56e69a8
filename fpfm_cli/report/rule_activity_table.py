"""The rule-activity table: each rule of Figure 4 with its firing (analysis.rule_activity)."""

from __future__ import annotations

import pandas as pd

from fpfm_cli.analysis.rule_activity import ACTIVE, Activity
from fpfm_cli.config.fis import FisSpec
from fpfm_cli.report.markdown import markdown_table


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
