"""Suite throughput: a family's N worlds × 1 seed against N seeded runs of one world.

Both sides run the same controller in memory on the same engine (this process, one worker:
``engines.Inline``), through ``studies.suite``'s jobs and ``runner.simulate_batch``. Both
advance as batches of up to ``runner.BATCH_RUNS`` runs: the N seeds in one world, the N worlds
each in its own (the stages that see the obstacles call their kernel once per world of the
batch, every other stage once per batch). A third side, the N seeds one run at a time
(``runner.execute(batch=1)``), shows what batching buys. Reported: CPU seconds
(``time.process_time``) of each side, alternating (medians), and the ratios.

    python bench/suite.py [--family narrow_passage] [--n 50] [--repeats 2]
"""

from __future__ import annotations

import argparse
import time

from _common import machine_lines, median

from fpfm_cli.runs import engines
from fpfm_cli.runs.runner import RunJob, execute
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
    sides = {
        "worlds": lambda: engines.run(engines.Inline(), worlds),
        "seeds": lambda: engines.run(engines.Inline(), seeds),
        "seeds, one at a time": lambda: execute(seeds, 1, batch=1),
    }
    times: dict[str, list[float]] = {side: [] for side in sides}
    for _ in range(args.repeats):
        for side, call in sides.items():
            start = time.process_time()
            call()
            times[side].append(time.process_time() - start)
    for line in machine_lines():
        print(line)
    steps = sum(job.experiment.steps + 1 for job in worlds)
    w, s = median(times["worlds"]), median(times["seeds"])
    alone = median(times["seeds, one at a time"])
    for side, found in times.items():
        print(f"{side}: CPU {median(found):.1f} s [{', '.join(f'{t:.1f}' for t in found)}]")
    print(f"{args.n} worlds × 1 seed ({steps:,} steps) / {args.n} seeds of {one.name}: {w / s:.2f}")
    print(f"{args.n} worlds / the seeds one at a time: {w / alone:.2f}")


if __name__ == "__main__":
    main()
