"""Every figure kind of report/: a numeric axis's label carries its unit ([m], [s], …) and a
legend names each thing once. Figures are caught as they are saved (Figure.savefig) from the
commands that write them, or built from synthetic inputs."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import MINIMAL
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fpfm_cli.config.fis import default_fis
from fpfm_cli.report import animate, scene_plot, sweep_report, tune_report
from fpfm_cli.report.plots import plot_membership
from fpfm_cli.studies import sweep
from tests.results.test_metrics import geometry

UNIT = re.compile(r"\[[^\]]+\]")
NUMBER = re.compile(r"^[−-]?\d+(\.\d*)?(e[−-]?\d+)?$|^\$.*\$$")  # 0.5, −1, $10^{-1}$


def problems(fig: Figure) -> list[str]:
    """A numeric axis labelled without a unit, a legend naming a thing twice."""
    if fig.canvas is None or not hasattr(fig.canvas, "draw"):
        FigureCanvasAgg(fig)
    fig.canvas.draw()  # the tick labels
    out = []
    for ax in (a for a in fig.axes if a.get_visible()):
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            label, ticks = axis.get_label_text(), [t.get_text() for t in axis.get_ticklabels()]
            numeric = any(ticks) and all(NUMBER.match(t) for t in ticks if t)
            if label and numeric and not UNIT.search(label):
                out.append(f"{name} label {label!r} has no unit")
        legend = ax.get_legend()
        if legend is not None:
            texts = [t.get_text() for t in legend.get_texts()]
            out += [f"legend names {t!r} twice" for t in texts if texts.count(t) > 1]
    return out


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """The figures that compare, report and scene save for MINIMAL (both controllers)."""
    from typer.testing import CliRunner

    from fpfm_cli.cli.app import app

    root = tmp_path_factory.mktemp("figures")
    (root / "mini.yaml").write_text(yaml.safe_dump(MINIMAL | {"runs": 1}))
    figures: dict[str, Figure] = {}
    original = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        name = Path(str(fname)).name  # a temporary .NAME.png.XXXX.tmp beside NAME.png
        figures[name.lstrip(".").split(".png")[0] + ".png"] = self
        return original(self, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", spy)
        runner = CliRunner()
        for args in (
            ["compare", str(root / "mini.yaml"), "--runs", "1", "--out", str(root)],
            ["report", str(root / "mini")],
            ["scene", str(root / "mini.yaml"), "--out", str(root / "scene.png")],
        ):
            result = runner.invoke(app, args)
            assert result.exit_code == 0, result.output
    return figures


KINDS = ["trajectories", "tracking_error", "pairwise_distance", "gains", "compare_trajectories",
         "scene"]  # fmt: skip


@pytest.mark.parametrize("kind", KINDS)
def test_a_saved_figure_has_units_and_one_legend_entry_each(saved, kind):
    assert problems(saved[f"{kind}.png"]) == [], sorted(saved)


def _summary(axes, controllers):
    rows = []
    for k, values in enumerate(itertools.product(*(a.values for a in axes), controllers)):
        rows += [
            dict(zip([a.label for a in axes] + ["controller"], values, strict=True))
            | {
                "measure": m,
                "n": 2,
                "runs": 2,
                "mean": float(k),
                "ci_low": k - 0.5,
                "ci_high": k + 0.5,
                "label": values[-1],
            }
            for m in ("success", "avg_E_f")
        ]
    return pd.DataFrame(rows)


BUILT = ["sweep, one axis", "sweep, two axes", "pareto", "membership", "formation", "animation"]


def _built() -> dict[str, Figure]:
    one = [sweep.parse_vary("gap:world.obstacles[0].center[1]=0.3,0.5")]
    two = [*one, sweep.parse_vary("k:controller.gains.k_tar=0.3,0.6")]
    trials = {c: [{"avg_E_t": 0.1 * k, "avg_E_f": 0.01 * k, "stuck_time": float(k)}
                  for k in range(1, 5)] for c in ("FIS", "fixed gains")}  # fmt: skip
    geo = geometry(obstacles={"circles": [[1.5, 0.0, 0.1]], "polygons": [], "segments": []})
    spec = default_fis(0.5)
    offsets = np.array([[0.0, 0.0], [-0.4, 0.3], [-0.4, -0.3]])
    return {
        "sweep, one axis": sweep_report.plot_metric(
            _summary(one, ["fis", "fixed"]), one, "avg_E_f", "mini"
        ),
        "sweep, two axes": sweep_report.plot_metric(_summary(two, ["fis"]), two, "success", "m"),
        "pareto": tune_report.plot_pareto(trials, {c: t[:2] for c, t in trials.items()}),
        "membership": plot_membership(spec, "FIS"),
        "formation": scene_plot.plot_formation(offsets, [(0, 1, 0.5), (0, 2, 0.5)], 0.5, "f"),
        "animation": animate.frame_figure(
            ["FIS", "fixed"], geo, 8, animate.Options(beams=True, forces=True), (720, 400), 1
        )[0],
    }


@pytest.mark.parametrize("kind", BUILT)
def test_a_built_figure_has_units_and_one_legend_entry_each(kind):
    assert problems(_built()[kind]) == []


def test_the_animation_names_each_robot_colour_and_arrow_once():
    fig, _ = animate.frame_figure(["a", "b"], geometry(), 8, animate.Options(forces=True),
                                  (720, 400), 1)  # fmt: skip
    (legend,) = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[:2] == ["R1, R7", "R2, R8"] and len(texts) == 6 + 5 + 3  # + heading, target,
    assert "trail (colour of its robot)" in texts  # trail, path, contact; the 3 forces
    assert all(ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]" for ax in fig.axes)


def test_the_sweep_heat_map_names_the_experiment_and_runs_and_draws_an_ignored_axis_once():
    two = [
        sweep.parse_vary("gap:world.obstacles[0].center[1]=0.3,0.5"),
        sweep.parse_vary("controller.fis.inputs.d_obs.sets.Danger.params[3]=0.2,0.4"),
    ]
    table = _summary(two, ["fis", "fixed"])
    fixed = table["controller"] == "fixed"  # the fixed gains read no FIS: one row of cells
    table.loc[fixed, "mean"] = table.loc[fixed, "gap"].map({0.3: 1.0, 0.5: 2.0})
    fig = sweep_report.plot_metric(table, two, "success", "narrow")
    assert fig._suptitle.get_text().startswith("narrow: success (arrived within")
    assert "no contact, every gate), 2 runs per cell" in fig._suptitle.get_text()
    panels = {ax.get_title(): ax for ax in fig.axes if ax.images}
    assert panels["fis"].images[0].get_array().shape == (2, 2)
    assert panels["fixed"].images[0].get_array().tolist() == [[1.0, 2.0]]
    assert panels["fixed"].get_xlabel() == "gap [m]"
    assert panels["fixed"].get_ylabel().endswith("Danger.params[3] [m]")


def test_the_membership_legends_sit_above_their_panels():
    fig = plot_membership(default_fis(0.5), "FIS")
    fig.canvas.draw()
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:  # nothing drawn over a set's line
            assert legend.get_window_extent().y0 >= ax.get_window_extent().y1 - 1
