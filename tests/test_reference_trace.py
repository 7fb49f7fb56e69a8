"""Behaviour is pinned: one short run must match the stored reference trace to 1e-9.

Re-pin ``tests/data/reference_trace.csv`` with ``python tools/pin_reference_trace.py`` only
when behaviour changes on purpose, and say why in the commit. The run: narrow_passage with
``duration: 60`` (the robots enter the passage at ~45 s), run 1, controller fis.
"""

import numpy as np
import pandas as pd
from reference_run import REFERENCE, run_reference


def test_short_run_matches_the_stored_reference(tmp_path):
    now = pd.read_csv(run_reference(tmp_path))
    ref = pd.read_csv(REFERENCE)
    assert list(now.columns) == list(ref.columns) and len(now) == len(ref)
    for column in ref.columns:
        a, b = now[column].to_numpy(float), ref[column].to_numpy(float)
        assert np.array_equal(np.isinf(a), np.isinf(b)), column
        finite = np.isfinite(b)
        assert np.allclose(a[finite], b[finite], rtol=0, atol=1e-9), column

