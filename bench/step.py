"""Per-step cost of the FIS-PFM simulation, split by stage (narrow-passage world, 3 robots).

1. The whole loop: ``Simulation.run`` with the FIS controller writing a CSV trace (as
   ``fpfm run`` does), median over repeats, per step.
2. The stages, each timed on the same observations recorded from that run: LiDAR scan,
   perception (scan -> obstacles), FIS, forces + (v, omega), kinematics + collision check,
   logging. "other" is the loop's remainder (observation building, comms, targets).
3. The fast FIS against the scikit-fuzzy reference evaluator on the same inputs.

Run: ``python bench/step.py [EXPERIMENT] [--repeats N]``. Ratios are measured in this run;
absolute times are for the record only.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fpfm_cli.control.controller import fis_inputs, to_velocity
from fpfm_cli.control.fis import FastFis
from fpfm_cli.control.fis_skfuzzy import ReferenceFis
from fpfm_cli.control.forces import control_input
from fpfm_cli.control.perception import perceive
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.results.trace import TraceWriter
from fpfm_cli.runs import runner
from fpfm_cli.sim.unicycle import integrate

SAMPLES = 200  # observations recorded for the per-stage timings


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


class Recorder:
    """Wraps a controller and keeps a sample of the observations and commands it saw: steps
    k and k + 1 for every ``every``-th k, so that held scans are sampled as often as fresh
    ones."""

    def __init__(self, inner: Callable[[Observation], Command], every: int) -> None:
        self.inner, self.every, self.k = inner, every, 0
        self.samples: list[tuple[Observation, Command]] = []

    def __call__(self, obs: Observation) -> Command:
        cmd = self.inner(obs)
        if self.k % self.every in (0, 1):
            self.samples.append((obs, cmd))
        self.k += 1
        return cmd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", default="narrow_passage")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    exp = load_experiment(args.experiment)
    scene = build_scene(exp)
    sim = runner.build_simulation(exp, scene)
    controller = controllers.build(exp, scene, "fis")
    start = scene.starts
    steps = exp.steps

    trace = Path(tempfile.gettempdir()) / "fpfm-bench-step.csv"

    def whole_run(ctrl: Callable[[Observation], Command] = controller) -> None:
        """The loop of ``fpfm run``: streamed to a CSV trace."""
        noise = runner.Noise(np.random.default_rng(1), np.random.default_rng(2))
        with TraceWriter(trace, exp.n_robots) as sink:
            sim.run(start, ctrl, steps, noise, sink)

    loop = median_time(whole_run, args.repeats) / (steps + 1)
    recorder = Recorder(controller, max(2, 2 * steps // SAMPLES))
    whole_run(recorder)
    samples = recorder.samples
    p = controller.params
    fis = FastFis(exp.fis)
    rng = np.random.default_rng(0)
    radius = exp.robot.radius

    def each(fn: Callable[[Observation, Command, int], object]) -> float:
        def sweep() -> None:
            for k, (o, c) in enumerate(samples):
                fn(o, c, k)

        return median_time(sweep, args.repeats) / len(samples)

    def perception(o: Observation, _c: Command, _k: int = 0) -> object:
        return perceive(
            o.pose, o.scan_pose, o.scan, o.scan_angles, o.range_min, o.neighbours,
            model=p.perception, jump=p.jump, reach=p.neighbour_reach, r_obs=p.r_obs,
        )  # fmt: skip

    def distances(o: Observation, c: Command, _k: int = 0) -> np.ndarray:
        return np.column_stack([c.diagnostics[k] for k in ("d_tar", "d_obs", "d_neb1", "d_neb2")])

    inputs = np.concatenate([distances(o, c) for o, c in samples])
    obstacles = [perception(o, c) for o, c in samples]

    def forces(o: Observation, c: Command, k: int) -> object:
        ob = obstacles[k]
        fis_inputs(o.pose, o.target, o.neighbours, ob.d_obs)
        gains = np.column_stack([c.diagnostics[g] for g in ("k_tar", "k_obs", "k_form")])
        u = control_input(
            gains, o.pose[:, :2], o.target, o.neighbours, p.pairs, ob.robot, ob.distance,
            ob.away, p.r_tar, p.r_obs, p.epsilon, p.force_clip, p.blend,
        )  # fmt: skip
        theta = np.ascontiguousarray(o.pose[:, 2])
        return to_velocity(u, theta, p.k_v, p.k_omega, p.v_max, p.omega_max)

    def kinematics(o: Observation, c: Command, _k: int) -> object:
        sim.clearance(o.pose)
        return integrate(o.pose, c.v, c.omega, exp.dt)

    def logging_stage() -> None:
        with TraceWriter(trace, exp.n_robots) as sink:
            for o, c in samples:
                sink(o.t, {"x": o.pose[:, 0], "collided": np.zeros(exp.n_robots), **c.diagnostics})

    stages = {
        "LiDAR scan (per step)": each(
            lambda o, _c, _k: sim.lidar.scan(o.pose, sim.shapes, radius, rng)
        )
        / sim.scan_every,
        "perception": each(perception),
        "FIS": each(lambda o, c, _k: fis.evaluate(distances(o, c))),
        "FIS inputs, forces, (v, omega)": each(forces),
        "kinematics + collisions": each(kinematics),
        "logging (CSV)": median_time(logging_stage, args.repeats) / len(samples),
    }
    trace.unlink(missing_ok=True)
    stages["other (loop, comms, targets)"] = max(0.0, loop - sum(stages.values()))

    print(
        f"machine: {platform.platform()}, {platform.processor() or 'cpu'}, numpy {np.__version__}"
    )
    print(f"{exp.name}: {exp.n_robots} robots, {exp.lidar.beams} beams, "
          f"{len(exp.world.obstacles)} obstacles, {steps} steps, median of {args.repeats}"
    )  # fmt: skip
    print(f"\nwhole step: {loop * 1e6:8.1f} µs  ({1 / loop:,.0f} steps/s; one LiDAR scan every "
          f"{sim.scan_every} steps)")  # fmt: skip
    print(f"{'stage':32s} {'µs/step':>9s} {'share':>7s}")
    for name, sec in stages.items():
        print(f"{name:32s} {sec * 1e6:9.1f} {sec / loop:7.1%}")

    ref = ReferenceFis(exp.fis)
    rows = inputs[: len(samples) * exp.n_robots : max(1, len(inputs) // 300)]
    fast = median_time(lambda: [fis.evaluate(inputs[k : k + 3]) for k in range(0, 300, 3)], 3)
    slow = median_time(lambda: ref.evaluate(rows), 1) / len(rows) * 3
    diff = np.abs(fis.evaluate(rows) - ref.evaluate(rows)).max()
    print(f"\nFIS per 3-robot call: fast {fast / 100 * 1e6:.1f} µs, "
          f"scikit-fuzzy {slow * 1e3:.2f} ms, "
          f"ratio {slow / (fast / 100):,.0f}x, max |diff| {diff:.2e}")  # fmt: skip


if __name__ == "__main__":
    main()
