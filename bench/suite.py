"""Suite throughput: a family's N worlds × 1 seed against N seeded runs of one world.

Both sides run the same controller in memory on the same engine (this process, one worker:
``engines.Inline``), through ``studies.suite``'s jobs and ``runner.simulate_batch``. N seeds of
one world advance as batches (up to ``runner.BATCH_RUNS`` runs per kernel call); N worlds have
N obstacle sets, and the kernels take one set per batch, so each world is a batch of one.
Reported: CPU seconds (``time.process_time``) of each side, alternating, and their ratio.

    python bench/suite.py [--family narrow_passage] [--n 50] [--repeats 2]
"""

from __future__ import annotations

import argparse
import time

from _common import machine_lines, median

from fpfm_cli.runs import engines
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.studies.suite import plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="narrow_passage")
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--controller", default="fis")
    args = parser.parse_args()
    chosen = plan(args.family, args.n, [args.controller], 1)
    worlds = chosen.jobs()
    one = chosen.experiments[0].model_copy(update={"runs": args.n})
    seeds = [RunJob(one, args.controller, k, None) for k in range(1, args.n + 1)]
    engines.run(engines.Inline(), seeds[:1])  # the kernels loaded (or compiled) before timing
    times: dict[str, list[float]] = {"worlds": [], "seeds": []}
    for _ in range(args.repeats):
        for side, jobs in (("worlds", worlds), ("seeds", seeds)):
            start = time.process_time()
            engines.run(engines.Inline(), jobs)
            times[side].append(time.process_time() - start)
    for line in machine_lines():
        print(line)
    steps = sum(job.experiment.steps + 1 for job in worlds)
    w, s = median(times["worlds"]), median(times["seeds"])
    print(f"{args.n} worlds × 1 seed ({steps:,} steps): CPU {w:.1f} s {times['worlds']}")
    print(f"{args.n} seeds of {one.name}: CPU {s:.1f} s {times['seeds']}")
    print(f"ratio worlds / seeds: {w / s:.2f}")


if __name__ == "__main__":
    main()
