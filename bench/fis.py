"""Benchmark: FastFis against the scikit-fuzzy ReferenceFis (Section 3.2 FIS, Figure 4 rules).

Run: /work/venv/bin/python bench/fis.py [--repeats 7]

For each batch size (robots evaluated in one call) it prints the median time per call and
per row of both evaluators, measured in this run, their ratio, and the largest difference
of their outputs. The reference evaluates rows one by one (milliseconds each), so for large
batches it runs on a sample of rows and its per-call time is the per-row time times the
batch size. Each reference repeat uses fresh random inputs: scikit-fuzzy caches results
per input, and a repeat of the same inputs would only time that cache.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np
import skfuzzy

from fpfm_cli.config.fis import FisSpec, default_fis
from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.fis_skfuzzy import ReferenceFis

BATCHES = (1, 3, 100, 10_000)
REFERENCE_SAMPLE = 30  # rows the reference evaluates per repeat for batches larger than this


def inputs(spec: FisSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    """Distances across each input's universe, a little beyond it, and inf for d_obs."""
    columns = []
    for var in spec.inputs.values():
        lo, hi = var.universe
        columns.append(rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), n))
    x = np.column_stack(columns)
    x[rng.random(n) < 0.2, 1] = np.inf  # nothing seen
    return x


def seconds_per_call(call: Callable[[], object], budget: float = 0.2) -> float:
    """One timing: the mean over as many calls as fit in about ``budget`` seconds."""
    start = time.perf_counter()
    call()
    once = time.perf_counter() - start
    number = max(1, int(budget / max(once, 1e-7)))
    start = time.perf_counter()
    for _ in range(number):
        call()
    return (time.perf_counter() - start) / number


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timings per measurement")
    args = parser.parse_args()
    spec = default_fis(0.5)
    fast, reference = FastFis(spec), ReferenceFis(spec)
    rng = np.random.default_rng(2020)
    print(
        f"FIS of Section 3.2 (default_fis(0.5), 12 rules), resolution {spec.resolution}; "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"scikit-fuzzy {skfuzzy.__version__}; median of {args.repeats} repeats"
    )
    header = (
        f"{'robots':>7} | {'fast/call':>11} {'fast/row':>10} | {'ref/call':>11} "
        f"{'ref/row':>9} {'ref rows':>8} | {'ratio':>7} | {'max |diff|':>10}"
    )
    print(header)
    print("-" * len(header))
    for n in BATCHES:
        x = inputs(spec, n, rng)
        fast_call = statistics.median(
            seconds_per_call(lambda x=x: fast.evaluate(x)) for _ in range(args.repeats)
        )
        rows = min(n, REFERENCE_SAMPLE)
        ref_row, diff = [], 0.0
        for _ in range(args.repeats if n <= REFERENCE_SAMPLE else 3):
            sample = inputs(spec, rows, rng)
            start = time.perf_counter()
            expected = reference.evaluate(sample)
            ref_row.append((time.perf_counter() - start) / rows)
            diff = max(diff, float(np.abs(fast.evaluate(sample) - expected).max()))
        ref_call = statistics.median(ref_row) * n
        print(
            f"{n:>7} | {fast_call * 1e6:>9.1f}us {fast_call / n * 1e6:>8.2f}us | "
            f"{ref_call * 1e3:>9.2f}ms {ref_call / n * 1e3:>7.2f}ms {rows:>8} | "
            f"{ref_call / fast_call:>6.0f}x | {diff:>10.1e}"
        )
    print(
        f"ref rows: rows the reference evaluated per repeat; for batches above "
        f"{REFERENCE_SAMPLE} its per-call time is per-row time x batch size."
    )


if __name__ == "__main__":
    main()
