"""Behaviour is pinned: one short run must match the stored reference trace to 1e-9.

Regenerate ``tests/data/reference_trace.csv`` only when behaviour changes on purpose, and
say why in the commit. The run: narrow_passage with ``duration: 60`` (the robots enter the
passage at ~45 s), run 1, controller fis.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from fpfm_cli import runner
from fpfm_cli.catalog import resolve_experiment
from fpfm_cli.config import parse_experiment, read_yaml

REFERENCE = Path(__file__).parent / "data" / "reference_trace.csv"


def test_short_run_matches_the_stored_reference(tmp_path):
    data = read_yaml(resolve_experiment("narrow_passage"))
    data["duration"] = 60.0
    exp = parse_experiment(data, "reference")
    runner.simulate(runner.RunJob(exp, "fis", 1, tmp_path))
    now = pd.read_csv(tmp_path / "runs/fis-seed1.csv")
    ref = pd.read_csv(REFERENCE)
    assert list(now.columns) == list(ref.columns) and len(now) == len(ref)
    for column in ref.columns:
        a, b = now[column].to_numpy(float), ref[column].to_numpy(float)
        assert np.array_equal(np.isinf(a), np.isinf(b)), column
        finite = np.isfinite(b)
        assert np.allclose(a[finite], b[finite], rtol=0, atol=1e-9), column

