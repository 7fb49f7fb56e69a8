"""Study throughput per core against IR-SIM and irsim-x as whole processes, side by side.

Run from the repository root (the anchors' venvs are created on first use, see
``bench/anchors.py``; ``--dask`` needs ``pip install '.[cluster]'``)::

    python bench/sweep.py                 # the README's 250-run sweep, 2 repeats
    python bench/sweep.py --quick         # r_obs x 5 only (50 runs), 1,000-step anchors
    python bench/sweep.py --workers 2 --repeats 3 --dask

Studies, traces in memory as ``fpfm sweep`` runs them, on the local process pool (workers
forked per call, so each repeat pays their start, but not the kernels' load: this process
loads them first, so that every repeat measures what a study's workers do once loaded):

- **README sweep**: the narrow passage over ``controller.r_obs=0.15:0.35:5`` × ``wall_y``
  0.45…0.65 (5 × 5 cells) × ``--runs`` seeds × fis and fixed, full duration (1,200 steps),
  LiDAR at its 5 Hz default; once batched (``runner.execute``'s default: the runs of a cell
  × controller advance together) and once one run at a time (``batch=1``).
- **anchors' world**: ``vs_irsim.py``'s world (11 obstacles, 3 robots × 360 beams) as an fpfm
  experiment, FIS, one scan per step (as IR-SIM scans), ``2 × 8 × workers`` runs of 1,200
  steps, batched: the equal-work study against the anchors.

Beside them, in the same process and alternating with the studies: irsim-x and IR-SIM as
whole processes (``anchors.py``: interpreter start to exit, zero commands, no controller),
the single-run step rate (one ``runner.simulate`` in this process, statistics included), and
the arithmetic floor: the time inside the step's compiled kernels (ray casting, perception,
FIS inputs, FIS, forces, (v, ω), saturation, kinematics, contacts, clearance) plus the
LiDAR's normal draws, per run-step, of one batch of the README sweep's runs, i.e. what a step
costs with every Python overhead removed. Per core = run-steps / wall / workers. Ratios are
to irsim-x's whole-process steps/s of the same repeat; medians over repeats. Beside them,
steps per CPU-second (this process's and its children's user + system time: the workers',
irsim-x's): on a machine other jobs share, what a core gives when it runs the study, which
wall time per core understates for the pool (two workers wait for the cores, one irsim-x
process less so).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import anchors
import numpy as np
from _common import machine_lines, print_table

from fpfm_cli.control import controller, fis_kernel, perception
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.loading import read_yaml
from fpfm_cli.runs import runner
from fpfm_cli.sim import geometry, lidar, simulation
from fpfm_cli.studies import sweep

WALLS = "wall_y:world.obstacles[0].center[1]&-world.obstacles[1].center[1]=0.45:0.65:5"
KERNELS = (
    (lidar, "ray_cast"), (lidar, "measured"), (perception, "_perceive_runs"),
    (controller, "fis_inputs_runs"), (fis_kernel, "mamdani"), (controller, "control_input_runs"),
    (controller, "to_velocity"),
    (simulation, "saturate"), (simulation, "integrate"), (simulation, "resolve_contacts_runs"),
    (simulation, "in_contact_runs"), (geometry, "_distances"),
)  # fmt: skip


def readme_sweep(runs: int, quick: bool) -> list[runner.RunJob]:
    """The jobs of the README's sweep (``--quick``: the r_obs axis alone)."""
    path = resolve_experiment("narrow_passage")
    raw = read_yaml(path) | {"runs": runs}
    axes = [sweep.parse_vary("controller.r_obs=0.15:0.35:5")]
    if not quick:
        axes.append(sweep.parse_vary(WALLS))
    cells = sweep.build_cells(copy.deepcopy(raw), axes, str(path))
    return sweep.CellStore(Path("unused"), cells, ["fis", "fixed"]).pending_jobs()


def anchor_world_jobs(world: Path, runs: int) -> list[runner.RunJob]:
    """``runs`` FIS runs of 1,200 steps of fpfm on the anchors' world, one scan per step."""
    sys.path.insert(0, str(Path(__file__).parent))
    import shapely
    import yaml
    from vs_irsim import fpfm_experiment

    data = yaml.safe_load(world.read_text(encoding="utf-8"))
    rings = []
    for ob in data["obstacle"]:
        shape = ob["shape"]
        if shape["name"] == "circle":  # IR-SIM's 64-gon of the post, as vs_irsim.py uses it
            x, y = ob["state"][:2]
            ring = shapely.Point(x, y).buffer(shape["radius"]).exterior
        else:
            ring = shapely.LinearRing(shape["vertices"])
        rings.append(np.array(ring.coords)[:-1])
    exp = fpfm_experiment(rings, 1200).model_copy(update={"runs": runs})
    return [runner.RunJob(exp, "fis", k, None) for k in range(1, runs + 1)]


def steps_of(jobs: list[runner.RunJob]) -> int:
    return sum(job.experiment.steps + 1 for job in jobs)


def timed(call: Callable[[], Any]) -> tuple[float, Any]:
    begin = time.perf_counter()
    out = call()
    return time.perf_counter() - begin, out


def cpu_seconds() -> float:
    """User + system time of this process and its finished children [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@contextmanager
def kernel_clock() -> Iterator[list[float]]:
    """Every kernel of :data:`KERNELS` timed while inside; yields the running total [s]."""
    total = [0.0]

    def wrap(call: Callable[..., Any]) -> Callable[..., Any]:
        def timed_call(*args: Any, **kwargs: Any) -> Any:
            begin = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                total[0] += time.perf_counter() - begin

        return timed_call

    with ExitStack() as stack:
        for module, name in KERNELS:
            original = getattr(module, name)
            setattr(module, name, wrap(original))
            stack.callback(setattr, module, name, original)
        yield total


def floor_per_step(jobs: list[runner.RunJob]) -> float:
    """Kernel seconds plus the LiDAR's normal draws per run-step of one batch of ``jobs``."""
    exp = jobs[0].experiment
    with kernel_clock() as total:
        runner.simulate_batch(jobs)
    scans = len(jobs) * (exp.steps // max(1, round(1.0 / (exp.lidar.rate * exp.dt))) + 1)
    rng = np.random.default_rng(0)
    shape = (exp.n_robots, exp.lidar.beams)
    draws, _ = timed(lambda: [rng.standard_normal(shape) for _ in range(scans)])
    return (total[0] + draws) / steps_of(jobs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=5, help="seeds per cell and controller")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--anchor-steps", type=int, help="steps per anchor process [3000]")
    parser.add_argument("--dask", action="store_true", help="also the sweep on Dask local:N")
    args = parser.parse_args()
    steps = args.anchor_steps or (1000 if args.quick else 3000)
    jobs = readme_sweep(args.runs, args.quick)
    tmp = Path(tempfile.mkdtemp())
    world = anchors.write_world(tmp)
    equal = anchor_world_jobs(world, 2 * 8 * args.workers)
    for name in anchors.ANCHORS:
        anchors.venv_python(name)
    print("\n".join(machine_lines(["numba"])))
    print(
        f"README sweep: {len(jobs)} runs, {steps_of(jobs):,} run-steps; anchors' world: "
        f"{len(equal)} runs; anchors {steps} steps; {args.workers} workers; "
        f"{args.repeats} repeats",
        flush=True,
    )

    runner.execute(jobs[: 2 * args.workers], args.workers)  # compile or load the kernels
    # ... and load them here: every repeat's workers fork with them, as a long study's workers
    # load them once (~0.3 s each, a fifth of a worker's share of the anchors' world study)
    runner.simulate_batch(equal[:1] + jobs[:1])
    rows: dict[str, list[float]] = {}  # label -> steps/s per core, per repeat
    cpu_rows: dict[str, list[float]] = {}  # label -> steps per CPU-second, per repeat
    irsim_x: list[float] = []
    irsim_x_cpu: list[float] = []
    same = True

    def add(label: str, value: float, per_cpu: float | None = None) -> None:
        rows.setdefault(label, []).append(value)
        if per_cpu is not None:
            cpu_rows.setdefault(label, []).append(per_cpu)

    def study(call: Callable[[], Any], steps: int) -> tuple[float, float, Any]:
        """(steps/s per core, steps per CPU-second, result) of a pool study."""
        cpu = cpu_seconds()
        wall, out = timed(call)
        return steps / wall / args.workers, steps / (cpu_seconds() - cpu), out

    reference = None
    for repeat in range(args.repeats):
        cpu = cpu_seconds()
        x = anchors.measure("irsim-x", world, steps)
        irsim_x.append(x.whole_process)
        irsim_x_cpu.append(steps / (cpu_seconds() - cpu))
        label = "irsim-x whole process (LiDAR, kinematics; no controller)"
        add(label, x.whole_process, irsim_x_cpu[-1])
        add("irsim-x loop alone (record)", x.loop_steps_per_s)
        core, per_cpu, results = study(lambda: runner.execute(jobs, args.workers), steps_of(jobs))
        add("fpfm README sweep, batched", core, per_cpu)
        reference = reference or results
        same &= results == reference
        core, per_cpu, results = study(
            lambda: runner.execute(jobs, args.workers, batch=1), steps_of(jobs)
        )
        add("fpfm README sweep, one run at a time", core, per_cpu)
        same &= results == reference
        core, per_cpu, _ = study(lambda: runner.execute(equal, args.workers), steps_of(equal))
        add("fpfm anchors' world, 1 scan/step, batched", core, per_cpu)
        wall, _ = timed(lambda: runner.simulate(jobs[0]))
        add("fpfm single run in this process (record)", steps_of(jobs[:1]) / wall)
        add("fpfm arithmetic floor (kernels + draws)", 1.0 / floor_per_step(jobs[: args.runs]))
        if repeat == 0:  # slow: once
            ir = anchors.measure("IR-SIM", world, max(100, steps // 10))
            add("IR-SIM whole process (record)", ir.whole_process)
        if args.dask:
            add("fpfm README sweep, Dask local (record)", dask_rate(jobs, args.workers, reference))
        print(f"repeat {repeat + 1} done", flush=True)

    x, x_cpu = statistics.median(irsim_x), statistics.median(irsim_x_cpu)
    table = []
    for label, values in rows.items():
        m = statistics.median(values)
        spread = f"{min(values):,.0f}-{max(values):,.0f}" if len(values) > 1 else "1 sample"
        cpu = cpu_rows.get(label)
        by_cpu = ("", "") if cpu is None else (
            f"{statistics.median(cpu):,.0f}", f"{statistics.median(cpu) / x_cpu:.2f}"
        )  # fmt: skip
        table.append((label, f"{m:,.0f}", spread, f"{m / x:.2f}", *by_cpu))
    print()
    headers = ("", "steps/s per core", "min-max", "× irsim-x", "per CPU-s", "× irsim-x")
    print_table(headers, table)
    batched = statistics.median(rows["fpfm README sweep, batched"])
    one = statistics.median(rows["fpfm README sweep, one run at a time"])
    runs_s = len(jobs) / (steps_of(jobs) / (batched * args.workers))
    print(
        f"\nREADME sweep: {runs_s:.2f} runs/s batched, batching {batched / one:.2f}x; "
        f"results identical batched and one at a time: {'yes' if same else 'NO'}"
    )
    print(
        f"target >= 10x irsim-x per core: {'met' if batched / x >= 10 else 'NOT met'} "
        f"({batched / x:.2f}x)"
    )
    label = "fpfm anchors' world, 1 scan/step, batched"
    like = statistics.median(rows[label]) / x
    like_cpu = statistics.median(cpu_rows[label]) / x_cpu
    print(
        f"like for like (the anchors' world) >= 10x: {'met' if like >= 10 else 'NOT met'} "
        f"({like:.2f}x per core, {like_cpu:.2f}x per CPU-second)"
    )


def dask_rate(jobs: list[runner.RunJob], workers: int, reference: Any) -> float:
    """The sweep on a local Dask cluster (warmed up first), steps/s per worker."""
    from fpfm_cli.runs import dask_engine as cluster

    with cluster.connect(f"local:{workers}", warm=jobs[0]) as client:
        wall, results = timed(lambda: cluster.execute(client, jobs))
    if results != reference:
        print("Dask: results differ from the process pool's")
    return steps_of(jobs) / wall / workers


if __name__ == "__main__":
    main()
