"""Which E_f definitions Table 2 allows (docs/reconstruction.md, "E_f").

A definition maps the three pair distances of one instant to (E_1, E_2, E_3). For run r of
Table 2, robot k reaches its max E_f at some instant t*, where every other robot j has
E_j(t*) <= its own max. So the definition must admit a configuration of three bodies with
E_k >= max_k(r) and E_j <= max_j(r) for j != k. The test searches 200,000 random
configurations, evaluated by the metrics code itself, for such a witness: a definition
without one for some (run, robot) contradicts the table.
"""

from __future__ import annotations

import numpy as np
import pytest

from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.results.metrics import error_series
from tests.results.test_metrics import geometry, make_trace

BODY = 0.21  # two TurtleBot3 Burgers touch at this centre distance


def _configurations(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Random non-overlapping triangles: R1 at the origin, R2 on the x axis, R3 anywhere."""
    rng = np.random.default_rng(12)
    d12 = rng.uniform(BODY, 1.6, count)
    radius, angle = 1.8 * np.sqrt(rng.uniform(0, 1, count)), rng.uniform(-np.pi, np.pi, count)
    x = np.column_stack([np.zeros(count), d12, radius * np.cos(angle)])
    y = np.column_stack([np.zeros(count), np.zeros(count), radius * np.sin(angle)])
    apart = (np.hypot(x[:, 2], y[:, 2]) > BODY) & (np.hypot(x[:, 2] - d12, y[:, 2]) > BODY)
    return x[apart], y[apart]


@pytest.fixture(scope="module")
def instants() -> tuple[np.ndarray, np.ndarray]:
    return _configurations(200_000)


def _errors(instants: tuple[np.ndarray, np.ndarray], definition: str) -> np.ndarray:
    """(configurations, 3) E_f of each robot under ``definition``."""
    trace = make_trace(*instants)
    series = error_series(trace, geometry(), definition)
    return series["E_f"].to_numpy().reshape(-1, 3)


def _maxima() -> np.ndarray:
    """Table 2's max E_f, (runs, robots)."""
    table2 = load_paper_reference()["experiments"]["narrow_passage"]["table2"]
    return table2.pivot(index="run", columns="robot", values="max_E_f").to_numpy()


def _unmet(errors: np.ndarray) -> list[tuple[int, str]]:
    """(run, robot) whose max E_f no configuration can reach with the others below theirs."""
    unmet = []
    for run, maxima in enumerate(_maxima(), start=1):
        for k in range(3):
            others = [j for j in range(3) if j != k]
            witness = (errors[:, k] >= maxima[k]) & (errors[:, others] <= maxima[others]).all(1)
            if not witness.any():
                unmet.append((run, f"R{k + 1}"))
    return unmet


@pytest.mark.parametrize("definition", ["nearest", "assigned"])
def test_definition_fits_every_max_of_table2(instants, definition: str) -> None:
    assert _unmet(_errors(instants, definition)) == []


@pytest.mark.parametrize("definition", ["mean", "sum", "max"])
def test_definition_contradicts_r3_in_every_run(instants, definition: str) -> None:
    assert _unmet(_errors(instants, definition)) == [(run, "R3") for run in range(1, 6)]


def test_mean_bound_is_what_excludes_it() -> None:
    # mean over neighbours: E_3 <= E_1 + E_2 at every instant; Table 2 breaks it in each run
    maxima = _maxima()
    margin = maxima[:, 2] - maxima[:, 0] - maxima[:, 1]
    assert (margin > 0).all()
    assert margin.round(4).tolist() == [0.1507, 0.1434, 0.1044, 0.1773, 0.0989]


def test_three_cells_of_table2_fit_no_definition() -> None:
    # min E_f > avg E_f is impossible for any one series: run 2 R3 (0.0487 > 0.0396), run 3 R1
    # (0.0202 > 0.0132) and run 4 R1 read as 0.038 (> 0.0274; printed "0.0.038")
    table2 = load_paper_reference()["experiments"]["narrow_passage"]["table2"]
    bad = table2[table2["min_E_f"] > table2["avg_E_f"]]
    assert bad[["run", "robot"]].values.tolist() == [[2, "R3"], [3, "R1"], [4, "R1"]]
