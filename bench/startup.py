"""Start-up of ``fpfm run`` for a 10-step run, and where it goes.

Run from the repository root (the first round of runs fills the kernel caches)::

    python bench/startup.py                         # 7 alternating repeats of this tree
    python bench/startup.py --before ../old-checkout  # and another tree's, alternating

Times, each a fresh process, alternating: ``python -c pass`` (the interpreter), ``fpfm --help``
and ``fpfm run --help``, ``fpfm run`` of the bundled narrow passage cut to 1 s (10 steps) and 1
run, and the same 10-step run with the default 5 runs, each for this tree and, with
``--before``, for the fpfm of another checkout (put first on ``PYTHONPATH``). Wall time and
CPU time (user + sys, children included: on a shared machine wall time also counts waiting
for a core). Then one process of each tree split into its phases: ``import fpfm_cli.cli.app``
(typer and rich: the command line), the kernels (importing the simulator's and controller's
modules and one kernel call: numba's import, its one-off target set-up and one cached
kernel), the other modules ``fpfm run`` imports (pyarrow, loading, the runner, the store),
and the command itself (the other kernels' cache loads, the run, the trace files, the
results store).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from fpfm_cli.experiment.catalog import resolve_experiment

PHASES = """
import time, sys
t0 = time.perf_counter()
import fpfm_cli.cli.app
t1 = time.perf_counter()
import fpfm_cli.sim.simulation, fpfm_cli.control.controller
from fpfm_cli.sim.unicycle import wrap_angle
wrap_angle(0.0)
t2 = time.perf_counter()
from fpfm_cli.experiment import controllers, limits
from fpfm_cli.results import transaction as outputs, store
from fpfm_cli.runs import runner
t3 = time.perf_counter()
try:
    fpfm_cli.cli.app.app(sys.argv[1:])
except SystemExit:
    pass
t4 = time.perf_counter()
print(f"{t1 - t0} {t2 - t1} {t3 - t2} {t4 - t3}", file=sys.stderr)
"""


def timed(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + sys of the children) of one process with ``env`` added."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    subprocess.run(
        command,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=os.environ | env,
    )
    wall = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--before", type=Path, help="another checkout to alternate with")
    args = parser.parse_args()
    trees: dict[str, dict[str, str]] = {"this tree": {}}
    if args.before is not None:
        trees["before"] = {"PYTHONPATH": str(args.before.resolve())}
    tmp = Path(tempfile.mkdtemp())
    path = resolve_experiment("narrow_passage")
    data = yaml.safe_load(path.read_text(encoding="utf-8")) | {"duration": 1.0}
    one, five = tmp / "one.yaml", tmp / "five.yaml"
    one.write_text(yaml.safe_dump(data | {"runs": 1}), encoding="utf-8")
    five.write_text(yaml.safe_dump(data | {"runs": 5}), encoding="utf-8")
    fpfm = [sys.executable, "-m", "fpfm_cli", "run"]
    commands: dict[str, tuple[list[str], dict[str, str]]] = {
        "python -c pass": ([sys.executable, "-c", "pass"], {}),
        "fpfm --help": ([sys.executable, "-m", "fpfm_cli", "--help"], {}),
        "fpfm run --help": ([*fpfm, "--help"], {}),
    }
    for mode, env in trees.items():
        commands[f"fpfm run, 10 steps, 1 run, {mode}"] = (
            [*fpfm, str(one), "--out", str(tmp / "a")],
            env,
        )
        commands[f"fpfm run, 10 steps, 5 runs, {mode}"] = (
            [*fpfm, str(five), "--out", str(tmp / "b")],
            env,
        )
    load = os.getloadavg()[0]
    for command, env in commands.values():  # warm: the kernel caches, the page cache
        timed(command, env)
    samples: dict[str, list[tuple[float, float]]] = {k: [] for k in commands}
    for _ in range(args.repeats):
        for label, (command, env) in commands.items():
            samples[label].append(timed(command, env))
    print(
        f"{os.cpu_count()} CPUs, load average {load:.1f} before, {os.getloadavg()[0]:.1f} "
        f"after; medians of {args.repeats} alternating repeats"
    )
    for label, values in samples.items():
        wall = statistics.median(v[0] for v in values)
        cpu = statistics.median(v[1] for v in values)
        print(f"{label:34s} wall {wall:.2f} s  cpu {cpu:.2f} s")
    phases: dict[str, list[list[float]]] = {mode: [] for mode in trees}
    for _ in range(args.repeats):
        for mode, env in trees.items():
            done = subprocess.run(
                [sys.executable, "-c", PHASES, "run", str(one), "--out", str(tmp / "c")],
                capture_output=True,
                text=True,
                check=True,
                env=os.environ | env,
            )
            phases[mode].append([float(v) for v in done.stderr.strip().splitlines()[-1].split()])
    names = ("import fpfm_cli.cli.app", "the kernels", "run's other modules", "the command")
    for mode, values in phases.items():
        split = ", ".join(
            f"{n} {statistics.median(p[k] for p in values):.2f} s" for k, n in enumerate(names)
        )
        print(f"one process, 10 steps, 1 run, {mode}: {split}")


if __name__ == "__main__":
    main()
