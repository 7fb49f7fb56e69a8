"""Study throughput: one sweep on the local process pool and on Dask, side by side.

Run from the repository root (needs ``pip install '.[cluster]'`` for the Dask column)::

    python bench/sweep.py                       # narrow passage, r_obs × 5, 5 runs, fis + fixed
    python bench/sweep.py --workers 2 --runs 10

The grid is ``--vary controller.r_obs=0.15:0.35:5`` of the bundled narrow passage (full
duration), both controllers, traces in memory (as ``fpfm sweep`` runs them). Columns: wall time
of the runs (the workers are started and warmed up before the clock starts: the pool forks per
call, the Dask cluster compiles once per worker), runs/s, simulated steps/s per worker, and the
results' equality with the pool's. The single-run step rate (one ``simulate`` in this process)
is printed beside them: the per-worker rate of a study can at best match it.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

from _common import machine_lines, print_table

from fpfm_cli import runner, sweep
from fpfm_cli.catalog import resolve_experiment
from fpfm_cli.loading import read_yaml


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    path = resolve_experiment("narrow_passage")
    raw = read_yaml(path) | {"runs": args.runs}
    axes = [sweep.parse_vary("controller.r_obs=0.15:0.35:5")]
    cells = sweep.build_cells(copy.deepcopy(raw), axes, str(path))
    jobs = sweep.CellStore(Path("unused"), cells, ["fis", "fixed"]).pending_jobs()
    steps = sum(job.experiment.steps + 1 for job in jobs)

    start = time.perf_counter()
    runner.simulate(jobs[0])
    single = (jobs[0].experiment.steps + 1) / (time.perf_counter() - start)

    rows = []
    start = time.perf_counter()
    reference = runner.execute(jobs, args.workers)
    rows.append(("process pool", time.perf_counter() - start, True))
    try:
        from fpfm_cli import cluster

        with cluster.connect(f"local:{args.workers}", warm=jobs[0]) as client:
            start = time.perf_counter()
            results = cluster.execute(client, jobs)
            rows.append(("Dask local", time.perf_counter() - start, results == reference))
    except Exception as exc:  # the Dask column is optional
        print(f"Dask: skipped ({exc})")
    print("\n".join(machine_lines(["distributed"])))
    print_table(
        ("engine", "workers", "runs", "wall [s]", "runs/s", "steps/s per worker", "same results"),
        [
            (
                name,
                args.workers,
                len(jobs),
                f"{wall:.1f}",
                f"{len(jobs) / wall:.2f}",
                f"{steps / wall / args.workers:,.0f}",
                "yes" if same else "NO",
            )
            for name, wall, same in rows
        ],
    )
    print(f"single run in this process: {single:,.0f} steps/s (statistics included)")


if __name__ == "__main__":
    main()
