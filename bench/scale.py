"""How fpfm's step cost grows with the team: N = 3, 10, 30, 100 robots crossing a post field.

Run from the repository root::

    python bench/scale.py                   # grid formation, N = 3 10 30 100, 3 repeats
    python bench/scale.py --shape wedge     # or circle
    python bench/scale.py --quick           # 1 repeat of 50 steps per N

Each N is an experiment built as a dict and validated by ``parse_experiment``: N robots in a
generated formation (``formation: {shape: grid|wedge|circle, count: N, r_form: 0.5}``) starting
0.7 m behind their slots, a reference point moving 2 m along a straight line at 0.1 m/s
(20 s = 200 steps), the FIS controller, the default Gaussian LiDAR noise and one 360-beam scan
per robot every step (lidar.rate 10 Hz; ``--lidar-rate 5`` for the default). The obstacle
field is a staggered lattice of round posts (radius 0.1 m, ``--spacing`` 1.0 m apart, closer
than the formation's 0.5 m slots allow, so robots must weave between them) covering everything
the team can see during the run (its start and end positions plus the LiDAR's 3.5 m range),
so every robot sees the same post density whatever N; posts that would overlap a start pose
(jitter included) are left out. The field therefore grows with the team: its post count is
printed.

Every N runs in a fresh process (one after the other, so they do not share the CPUs), which
times ``Simulation.run`` logging to a MemoryTrace (median of the repeats; set-up excluded),
then ``runner.simulate(RunJob(exp, "fis", 1, None))`` end to end once (scene set-up and run
statistics included), then, unless ``--no-tracemalloc``, one more ``simulate`` under tracemalloc.

Columns: steps/s of the team (iterations: steps 0..200 are all sensed, controlled and logged);
robot-steps/s = N × steps/s; "vs N=3" = robot-steps/s relative to N = 3 (target at N = 100:
≥ 0.5); peak RSS of the child process (interpreter and imports included) and how much of it
the runs added; the tracemalloc peak of one simulate (numpy buffers included); the end-to-end
simulate rate. Below the table: where a step goes at each N (wall-time shares of the LiDAR,
perception, FIS, the rest of the controller, the clearance check, logging and the loop).
Ratios between N are the result; absolute rates depend on the machine.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import time
import tracemalloc
from typing import Any

import numpy as np
from _common import (
    machine_lines,
    median,
    peak_rss_mib,
    prepare_run,
    print_table,
    time_run,
    time_split,
)

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.results.trace import MemoryTrace
from fpfm_cli.runs.runner import RunJob, simulate

POST_RADIUS = 0.1  # [m]
SPEED = 0.1  # [m/s] reference speed
DT = 0.1  # [s]
R_FORM = 0.5  # [m]
SEE = 3.5  # [m] LiDAR range_max: how far around the team the field must reach
START_MARGIN = 0.05  # [m] extra clearance between a post and a start pose (jitter included)


def settings(n: int, shape: str, steps: int, lidar_rate: float) -> dict[str, Any]:
    """The experiment without obstacles."""
    length = max(SPEED * steps * DT, 0.1)
    return {
        "name": f"scale_{shape}_{n}",
        "dt": DT,
        "duration": steps * DT,
        "seed": 2020,
        "robots": {"count": n, "start_behind": 0.7},
        "lidar": {"rate": lidar_rate},
        "reference": {
            "path": {"type": "line", "start": [0, 0], "end": [length, 0]},
            "speed": SPEED,
        },
        "formation": {"shape": shape, "r_form": R_FORM, "count": n},
        "controller": {"kind": "fis", "r_tar": 0.3, "r_obs": 0.25},
    }


def post_field(exp: Experiment, spacing: float) -> np.ndarray:
    """(C, 2) post centres: a staggered lattice around the team's whole run, clear of starts."""
    scene = build_scene(exp)
    starts = scene.starts[:, :2]
    ends = scene.targets(exp.duration or 0.0)
    span = np.vstack([starts, ends])
    lo, hi = span.min(axis=0) - SEE, span.max(axis=0) + SEE
    row_gap = spacing * math.sqrt(3) / 2
    rows = np.arange(lo[1], hi[1] + 1e-9, row_gap)
    centres = []
    for k, y in enumerate(rows):
        xs = np.arange(lo[0] + (k % 2) * spacing / 2, hi[0], spacing)
        centres.append(np.column_stack([xs, np.full(len(xs), y)]))
    posts = np.vstack(centres)
    reach = POST_RADIUS + exp.robot.radius + exp.robots.jitter.xy * math.sqrt(2) + START_MARGIN
    gap = np.hypot(*(posts[:, None, :] - starts[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    return posts[gap > reach]


def experiment(n: int, shape: str, steps: int, spacing: float, lidar_rate: float) -> Experiment:
    """The validated experiment for N robots: the formation crossing the post field."""
    data = settings(n, shape, steps, lidar_rate)
    posts = post_field(parse_experiment(data, f"scale N={n}"), spacing)
    data["world"] = {
        "obstacles": [
            {"type": "circle", "center": [float(x), float(y)], "radius": POST_RADIUS}
            for x, y in posts
        ]
    }
    return parse_experiment(data, f"scale N={n}")


def measure(n: int, options: dict[str, Any]) -> dict[str, Any]:
    """Everything measured for one N; meant to run in a fresh process."""
    exp = experiment(n, options["shape"], options["steps"], options["spacing"], options["rate"])
    iterations = exp.steps + 1
    rss_before = peak_rss_mib()
    rates = []
    for _ in range(options["repeats"]):
        prepared = prepare_run(exp)
        sink = MemoryTrace(n)
        rates.append(iterations / time_run(prepared, sink))
    trace = sink.frame()
    xy = trace[["x", "y"]].to_numpy().reshape(-1, n, 2)
    start, end = xy[0], xy[-1]
    split = time_split(prepare_run(exp))
    begin = time.perf_counter()
    simulate(RunJob(exp, "fis", 1, None))
    end_to_end = iterations / (time.perf_counter() - begin)
    rss_after = peak_rss_mib()
    traced = math.nan
    if options["tracemalloc"]:
        tracemalloc.start()
        simulate(RunJob(exp, "fis", 1, None))
        traced = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return {
        "n": n,
        "posts": len(exp.world.obstacles),
        "steps_per_s": median(rates),
        "spread": (min(rates), max(rates)),
        "end_to_end": end_to_end,
        "rss": rss_after,
        "rss_added": rss_after - rss_before,
        "traced": traced,
        "split": split.describe(),
        "ms_per_step": split.total / iterations * 1e3,
        "collided": float(trace["collided"].mean()),
        "speed": float(trace["v"].mean()),
        "travelled": float(np.hypot(*(end - start).T).mean()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", choices=("grid", "wedge", "circle"), default="grid")
    parser.add_argument("--n", type=int, nargs="+", default=[3, 10, 30, 100], help="team sizes")
    parser.add_argument("--steps", type=int, help="steps per run (default 200 = 20 s)")
    parser.add_argument("--repeats", type=int, help="timed runs per N (default 3)")
    parser.add_argument("--spacing", type=float, default=1.0, help="post spacing [m]")
    parser.add_argument("--lidar-rate", type=float, default=10.0, help="scans per second [Hz]")
    parser.add_argument("--no-tracemalloc", action="store_true", help="skip the traced run")
    parser.add_argument("--quick", action="store_true", help="1 repeat of 50 steps per N")
    args = parser.parse_args()
    options = {
        "shape": args.shape,
        "steps": args.steps or (50 if args.quick else 200),
        "repeats": max(1, args.repeats or (1 if args.quick else 3)),
        "spacing": args.spacing,
        "rate": args.lidar_rate,
        "tracemalloc": not args.no_tracemalloc,
    }
    for line in machine_lines():
        print(line)
    print(
        f"formation {args.shape} (r_form {R_FORM} m), posts r {POST_RADIUS} m every "
        f"{args.spacing} m, {options['steps']} steps of {DT} s, LiDAR {args.lidar_rate:g} Hz, "
        f"{options['repeats']} timed run(s) per N, each N in a fresh process\n",
        flush=True,
    )
    context = multiprocessing.get_context("spawn")
    results = []
    for n in args.n:
        with context.Pool(1) as pool:
            result = pool.apply(measure, (n, options))
        results.append(result)
        print(
            f"  N={n}: {result['steps_per_s']:.0f} steps/s, "
            f"{n * result['steps_per_s']:.0f} robot-steps/s",
            flush=True,
        )
    base = next((r for r in results if r["n"] == 3), results[0])
    base_rate = base["n"] * base["steps_per_s"]
    rows = []
    for r in results:
        robot_rate = r["n"] * r["steps_per_s"]
        rows.append((
            r["n"], r["posts"], f"{r['steps_per_s']:.0f}",
            f"{r['spread'][0]:.0f}-{r['spread'][1]:.0f}", f"{robot_rate:.0f}",
            f"{robot_rate / base_rate:.2f}", f"{r['ms_per_step']:.2f}", f"{r['rss']:.0f}",
            f"{r['rss_added']:.1f}", f"{r['traced']:.1f}", f"{r['end_to_end']:.0f}",
        ))  # fmt: skip
    print()
    print_table(
        ("N", "posts", "steps/s", "min-max", "robot-steps/s", f"vs N={base['n']}",
         "ms/step", "peak RSS MiB", "+RSS MiB", "traced MiB", "simulate steps/s"),
        rows,
    )  # fmt: skip
    print("\nwhat the robots did (last timed run): mean v, mean displacement, collided share")
    for r in results:
        print(
            f"  N={r['n']}: v {r['speed']:.3f} m/s, moved {r['travelled']:.2f} m, "
            f"{100 * r['collided']:.1f}% of robot-steps in contact"
        )
    print("where a step goes (instrumented run):")
    for r in results:
        print(f"  N={r['n']}: {r['split']}")
    last = results[-1]
    if last["n"] != base["n"]:
        ratio = last["n"] * last["steps_per_s"] / base_rate
        verdict = "met" if ratio >= 0.5 else "NOT met"
        print(
            f"\nrobot-steps/s at N={last['n']} is {ratio:.2f} × that at N={base['n']} "
            f"(target ≥ 0.5: {verdict})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
