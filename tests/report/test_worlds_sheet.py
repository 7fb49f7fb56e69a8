"""The family figures draw what they are given."""

from __future__ import annotations

import numpy as np
import pandas as pd

from fpfm_cli.experiment.scene import build_scene, geometry_record
from fpfm_cli.experiment.worlds import generate, load_family
from fpfm_cli.report.worlds_sheet import Sample, difficulty_figure, worlds_sheet


def test_sheet_has_one_panel_per_world() -> None:
    samples = []
    for w in generate(load_family("close_obstacles"), 4):
        exp = w.parsed()
        scene = build_scene(exp)
        samples.append(Sample(w.name, geometry_record(exp, scene), scene.starts, exp.metrics.gates))
    fig = worlds_sheet(samples, "sheet", columns=3)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == [s.title for s in samples]
    # every obstacle drawn: two posts at least, each a patch
    assert all(len(ax.patches) >= 2 + 3 for ax in visible)  # posts + the three start bodies


def test_difficulty_figure_one_series_per_controller() -> None:
    rng = np.random.default_rng(1)
    frame = pd.DataFrame(
        {
            "world": [f"w{k}" for k in range(8)] * 2,
            "controller": ["fis"] * 8 + ["fixed"] * 8,
            "gap_ratio": np.tile(np.linspace(1.2, 3.0, 8), 2),
            "success": rng.uniform(0, 1, 16),
            "stuck_time": rng.uniform(0, 30, 16),
        }
    )
    fig = difficulty_figure(frame, "gap_ratio", "gap", "t")
    success, stuck = fig.axes[:2]
    assert len(success.collections) == 2 and len(stuck.collections) == 2
    offsets = success.collections[0].get_offsets()
    assert np.allclose(np.asarray(offsets)[:, 0], np.linspace(1.2, 3.0, 8))
