"""What the figures mark: contacts, the contact distance and each pair's desired distance."""

from __future__ import annotations

import numpy as np
import pytest

from fpfm_cli.report.plots import plot_pairwise_distance, plot_trajectories
from tests.results.test_metrics import geometry, make_trace


def _touching_trace():
    # R1 and R2 touch (0.21 m apart) at steps 2-3; R3 stays 0.6 m away
    x = np.array([[0.0, 0.5, 0.25]] * 2 + [[0.0, 0.21, 0.25]] * 2)
    y = np.tile([0.0, 0.0, 0.6], (4, 1))
    collided = np.array([[0, 0, 0]] * 2 + [[1, 1, 0]] * 2)
    return make_trace(x, y, collided=collided)


def test_pairwise_plot_draws_contact_line_desired_distances_and_contacts() -> None:
    geo = geometry(formation_pairs=[[1, 2, 0.5], [1, 3, 0.5], [2, 3, 0.7]], contact_gap=1e-3)
    ax = plot_pairwise_distance(_touching_trace(), geo).axes[0]
    levels = {
        line.get_label(): line.get_ydata()[0]
        for line in ax.get_lines()
        if len(set(line.get_ydata())) == 1 and not line.get_label().startswith("R")
    }
    assert levels["contact (2 × body radius = 0.21 m)"] == 0.21
    # one line per distinct desired distance, naming the pairs that share it
    assert levels["$d^*$ = 0.50 m (R1-R2, R1-R3)"] == 0.5
    assert levels["$d^*$ = 0.70 m (R2-R3)"] == 0.7
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(set(labels)) == 6  # three pairs, two d* values, contact
    marked = np.vstack([c.get_offsets() for c in ax.collections])
    assert marked[:, 1].tolist() == pytest.approx([0.21, 0.21])  # R1-R2 at t = 0.2, 0.3


def test_trajectories_mark_every_robot_step_in_contact() -> None:
    ax = plot_trajectories(_touching_trace(), geometry(), "t").axes[0]
    marked = np.vstack([c.get_offsets() for c in ax.collections if len(c.get_offsets())])
    assert len(marked) == 4
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "contact (4 robot-steps)" in labels


def test_trajectory_time_labels_sit_above_every_path_and_obstacle() -> None:
    geo = geometry()
    ax = plot_trajectories(_touching_trace(), geo, "t").axes[0]
    labels = [a for a in ax.texts if a.get_text().startswith("t = ")]
    assert len(labels) >= 2
    highest = max(line.get_ydata().max() for line in ax.get_lines() if len(line.get_ydata()))
    assert all(a.xyann[1] >= highest for a in labels)  # the text, not the leader's end
