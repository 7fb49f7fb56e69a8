"""Seeded runs of an experiment, in parallel processes, written as traces and summary.json.

Run k of an experiment with base seed S draws from ``SeedSequence(S, spawn_key=(k,))``,
split into one stream per noise source (start jitter, LiDAR, communication, and the
odometry's gyro as the fourth child, so turning odometry on leaves the others). A run's
trace therefore depends only on the YAML, the controller and (S, k): never on how many
runs there are, which controller ran before, or how many worker processes share the work.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from queue import Empty
from typing import Any, cast

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.controllers import Kind
from fpfm_cli.experiment.limits import check_counts
from fpfm_cli.experiment.loading import batch_settings
from fpfm_cli.experiment.scene import Scene, build_scene, geometry_record, lidar_model
from fpfm_cli.interfaces import BatchController, Controller
from fpfm_cli.results.statistics import robot_statistics
from fpfm_cli.results.trace import (
    MemoryTraces,
    TraceWriter,
    UndeclaredDiagnostics,
    columns,
    trace_columns,
)
from fpfm_cli.runtime.errors import (
    WATCHED,
    FpfmError,
    Interrupted,
    RunFailed,
    check_interrupted,
    held_signals,
)
from fpfm_cli.sim.odometry import OdometryModel
from fpfm_cli.sim.simulation import Body, Noise, PerRun, Simulation, Site, StepSink

PROGRESS_EVERY = 100  # steps between progress reports from a run
# In-memory runs of one batch key (batch_keys) advance together in batches of up to this
# many (runner.batches): the step's Python overhead is shared, the kernels' work is not.
BATCH_RUNS = 32
# Without --jobs, work of at most this many steps runs in the calling process: each worker of
# a pool loads the compiled kernels anew (~0.3 s), more than these steps take (~0.1-0.2 s).
IN_PROCESS_STEPS = 2000


@dataclass(frozen=True)
class RunJob:
    """One seeded run of one controller: a registry name, ``module:attr``, or (from Python) a
    factory ``(experiment, scene) -> controller`` or a :class:`ControllerEntry`. ``seed``, if
    given, is the base seed in place of the experiment's (``--seed``; run k of seed S is the
    same run however it is started)."""

    experiment: Experiment
    controller: Kind
    run: int
    out_dir: Path | None  # None: keep the trace in memory, write nothing
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.seed is None or self.seed == self.experiment.seed:
            return
        check_counts(None, None, self.seed)
        seeded = self.experiment.model_copy(update={"seed": self.seed})
        object.__setattr__(self, "experiment", seeded)  # every reader sees the one seed

    @property
    def name(self) -> str:
        """The controller's name in summary.json and the trace's file name."""
        return controllers.name_of(self.controller)

    @property
    def trace_name(self) -> str:
        return f"runs/{controllers.file_stem(self.name)}-seed{self.run}.csv"


def build_simulation(exp: Experiment, scene: Scene) -> Simulation:
    """The world of the experiment."""
    lid = exp.lidar
    lidar = lidar_model(exp)
    delay = exp.comms.delay_steps
    if delay is None:
        delay = round(exp.comms.delay / exp.dt)
    body = Body(
        exp.robot.radius,
        exp.robot.v_max,
        exp.robot.omega_max,
        exp.robot.wheel_separation if exp.robot.saturation == "wheels" else None,
        exp.robot.contact,
    )
    return Simulation(
        scene.shapes,
        lidar,
        body,
        scene.targets,
        exp.dt,
        scan_every=max(1, round(1.0 / (lid.rate * exp.dt))),
        comms_delay=delay,
        comms_drop=exp.comms.drop,
        odometry=odometry_model(exp),
    )


def odometry_model(exp: Experiment) -> OdometryModel | None:
    """The robots' odometry (the wheel separation is the robot's; the gyro's figures in
    radians), None without ``odometry:``."""
    o = exp.odometry
    if o is None:
        return None
    rad = math.pi / 180
    return OdometryModel(
        o.ticks_per_rev,
        o.wheel_radius,
        exp.robot.wheel_separation,
        o.gyro_noise * rad,
        o.gyro_bias * rad,
    )


def run_streams(seed: int, run: int) -> tuple[np.random.Generator, ...]:
    """Independent generators (start jitter, LiDAR, comms, gyro) of run ``run``: the children
    of ``SeedSequence(seed, spawn_key=(run,))`` (the first three as before the gyro's)."""
    children = np.random.SeedSequence(seed, spawn_key=(run,)).spawn(4)
    return tuple(np.random.default_rng(s) for s in children)


def run_noise(exp: Experiment, streams: tuple[np.random.Generator, ...]) -> Noise:
    """A run's :class:`Noise` from its :func:`run_streams`: LiDAR (if noisy), comms, and the
    gyro's with odometry."""
    _, lidar, comms, gyro = streams
    return Noise(lidar if exp.lidar.noisy else None, comms, gyro if exp.odometry else None)


def start_poses(scene: Scene, rng: np.random.Generator) -> np.ndarray:
    """Nominal start poses plus uniform jitter (x, y within +-xy, theta within +-theta)."""
    n = len(scene.starts)
    u = rng.uniform(-1.0, 1.0, size=(n, 3))
    scale = np.column_stack([scene.jitter[:, 0], scene.jitter[:, 0], scene.jitter[:, 1]])
    return scene.starts + u * scale


class _Counted:
    """A step sink that also reports progress every ``PROGRESS_EVERY`` steps: the rows of the
    runs it logs, run r's up to ``rows[r]`` (a batch's shorter runs stop counting at their end;
    default one run)."""

    def __init__(
        self, sink: StepSink, report: Callable[[int], None], rows: Sequence[int] = (sys.maxsize,)
    ) -> None:
        self.sink, self.report, self.rows = sink, report, rows
        self.steps = self.told = 0

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        self.sink(t, row)
        self.steps += 1
        if self.steps % PROGRESS_EVERY == 0:
            self.finish()

    def finish(self) -> None:
        done = sum(min(self.steps, n) for n in self.rows)
        self.report(done - self.told)
        self.told = done


_PROGRESS: Any = None  # in a worker process: the queue its progress goes to


_PR_SET_PDEATHSIG = 1


def _init_worker(queue: Any) -> None:
    """A worker leaves Ctrl-C to the main process (which stops it), dies on SIGTERM, and on
    Linux also when the main process dies (even of SIGKILL)."""
    global _PROGRESS
    with contextlib.suppress(OSError, AttributeError):  # not Linux: idle workers may outlive it
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, WATCHED)  # blocked by the parent while forking
    _PROGRESS = queue


def _report_to_queue(steps: int) -> None:
    _PROGRESS.put(steps)


def _simulate_in_worker(jobs: list[RunJob]) -> list[dict[str, Any]]:
    return simulate_batch(jobs, _report_to_queue)


def run_into(
    exp: Experiment,
    kind: Kind,
    run: int,
    sink: StepSink,
    watch: Callable[[Any], Controller] | None = None,
) -> Scene:
    """Simulate run ``run`` of ``exp`` with controller ``kind``, logging every step to ``sink``.

    ``watch`` may wrap the controller (to see each step's observation, e.g. the scans); it must
    return the wrapped controller's commands unchanged. Returns the scene.
    """
    scene = build_scene(exp)
    streams = run_streams(exp.seed, run)
    noise = run_noise(exp, streams)
    built = controllers.build(exp, scene, kind)
    controller = _as_batch([built if watch is None else watch(built)])
    start = start_poses(scene, streams[0])
    build_simulation(exp, scene).run(start, controller, exp.steps, noise, sink)
    return scene


def _as_batch(made: list[Controller]) -> BatchController:
    """The controllers of a batch of runs, one per run, as one: a controller with ``batch`` (a
    built-in one: a controller of your own is :class:`.controllers.Guarded`, which
    has none) takes every run's observations at once (its rows are independent of each
    other); any other is called run by run (:class:`~fpfm_cli.sim.simulation.PerRun`)."""
    if hasattr(made[0], "batch"):
        return cast(BatchController, made[0])
    return PerRun(made)


def _entry(job: RunJob, trace: Any, geometry: dict[str, Any], check: Any) -> dict[str, Any]:
    """A run's summary entry: its controller, statistics and, for a trace file, its record."""
    exp, name = job.experiment, job.name
    entry = controllers.resolve(job.controller, "controller")
    return {
        "controller": name,
        "label": entry.label or name,
        "about": entry.about(exp) if entry.about else "",
        "diagnostics": list(entry.diagnostics),
        "run": job.run,
        "seed": exp.seed,
        "trace": job.trace_name if job.out_dir is not None else None,
        "trace_check": check,
        "robots": robot_statistics(trace, geometry, exp.metrics),
    }


@contextlib.contextmanager
def _declared(job: RunJob) -> Iterator[None]:
    """A diagnostic the controller logs but did not declare: one line naming the controller."""
    try:
        yield
    except UndeclaredDiagnostics as exc:
        raise FpfmError(f"controller {job.name}: {exc}") from None


def simulate(job: RunJob, report: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Run one job, write its trace, return its summary entry; ``report(n)`` after n steps."""
    exp = job.experiment
    report = report or (lambda _steps: None)
    if job.out_dir is None:
        return _simulate_together([job], report)[0]
    path = job.out_dir / job.trace_name
    logged = columns(
        controllers.resolve(job.controller, "controller").diagnostics, exp.odometry is not None
    )
    with _declared(job), TraceWriter(path, exp.n_robots, logged) as sink:
        counted = _Counted(sink, report)
        scene = run_into(exp, job.controller, job.run, counted)
    counted.finish()
    trace = trace_columns(path)  # the statistics of the numbers in the file
    return _entry(job, trace, geometry_record(exp, scene), sink.record)


def _kind_key(job: RunJob) -> Any:
    """What tells two jobs' controllers apart: a spelled name, else the object itself."""
    return job.controller if isinstance(job.controller, str) else id(job.controller)


def batch_keys(jobs: list[RunJob]) -> list[Any]:
    """The key under which each in-memory job runs with others: one controller, and
    experiments that differ at most in their worlds and durations
    (:func:`.experiment.loading.batch_settings`, read once per experiment object); a
    controller of one's own only with runs of its own length (it is never called past a
    run's end); None for a job with a trace file."""
    settings: dict[int, str] = {}
    keys: list[Any] = []
    for job in jobs:
        exp = job.experiment
        if job.out_dir is not None:
            keys.append(None)
            continue
        if id(exp) not in settings:
            settings[id(exp)] = batch_settings(exp)
        length = None if job.name in controllers.CONTROLLERS else exp.steps
        keys.append((settings[id(exp)], length, job.name, _kind_key(job)))
    return keys


def simulate_batch(
    jobs: list[RunJob], report: Callable[[int], None] | None = None, size: int = BATCH_RUNS
) -> list[dict[str, Any]]:
    """Run ``jobs``: consecutive in-memory runs of one :func:`batch_keys` key together, at
    most ``size`` at a time (:meth:`Simulation.run_batch`: one kernel call per stage and step
    for all of them, each run in its own world); their summary entries, in order.

    Each run draws from its own streams and gets the entry :func:`simulate` gives it alone.
    Jobs with a trace file run one by one. Only the built-in controllers take all runs'
    observations at once (their rows are independent); any other controller gets one
    instance per run, called run by run (:class:`~fpfm_cli.sim.simulation.PerRun`).
    """
    report = report or (lambda _steps: None)
    results: list[dict[str, Any]] = []
    keys = batch_keys(jobs)
    start = 0
    for k in range(1, len(jobs) + 1):
        key = keys[start]
        if k < len(jobs) and k - start < size and key is not None and keys[k] == key:
            continue
        if key is not None:
            results += _simulate_together(jobs[start:k], report)
        else:
            results.append(simulate(jobs[start], report))
        start = k
    return results


def _simulate_together(jobs: list[RunJob], report: Callable[[int], None]) -> list[dict[str, Any]]:
    """In-memory jobs of one batch key as one batch (see :func:`simulate_batch`)."""
    scenes, traces = batch_traces(jobs, report)
    geometry = {id(exp): geometry_record(exp, scenes[id(exp)]) for exp in _experiments(jobs)}
    return [
        _entry(job, traces.arrays(r, job.experiment.steps), geometry[id(job.experiment)], None)
        for r, job in enumerate(jobs)
    ]


def _experiments(jobs: list[RunJob]) -> list[Experiment]:
    """The distinct experiment objects of ``jobs``, in order."""
    return list({id(job.experiment): job.experiment for job in jobs}.values())


def batch_traces(
    jobs: list[RunJob], report: Callable[[int], None] | None = None
) -> tuple[dict[int, Scene], MemoryTraces]:
    """The scenes (by experiment object) and the in-memory traces of ``jobs``, runs of one
    :func:`batch_keys` key advanced together, each in its experiment's world
    (:meth:`Simulation.run_batch`), as long as the longest; trace r's rows 0..steps are job r's
    (later rows do not change earlier ones)."""
    exp, kind = jobs[0].experiment, jobs[0].controller
    report = report or (lambda _steps: None)
    scenes = {id(e): build_scene(e) for e in _experiments(jobs)}
    sites = {key: Site(scene.shapes, scene.targets) for key, scene in scenes.items()}
    built = [controllers.build(exp, scenes[id(exp)], kind)]
    controller = _as_batch(built)
    if controller is not built[0]:  # called run by run: one instance per run
        built += [controllers.build(j.experiment, scenes[id(j.experiment)], kind) for j in jobs[1:]]
        controller = PerRun(built)
    streams = [run_streams(job.experiment.seed, job.run) for job in jobs]
    starts = np.stack(
        [start_poses(scenes[id(j.experiment)], s[0]) for j, s in zip(jobs, streams, strict=True)]
    )
    noises = [run_noise(exp, s) for s in streams]
    logged = columns(controllers.resolve(kind, "controller").diagnostics, exp.odometry is not None)
    traces = MemoryTraces(len(jobs), exp.n_robots, logged)
    steps = [job.experiment.steps for job in jobs]
    counted = _Counted(traces, report, [n + 1 for n in steps])
    with _declared(jobs[0]):
        build_simulation(exp, scenes[id(exp)]).run_batch(
            starts, controller, max(steps), noises, counted, [sites[id(j.experiment)] for j in jobs]
        )
    counted.finish()
    return scenes, traces


def batches(jobs: list[RunJob], workers: int, size: int = BATCH_RUNS) -> list[list[int]]:
    """Job indices grouped into the tasks of :func:`execute`: in-memory jobs of one
    :func:`batch_keys` key in batches of at most ``size`` (fewer when that keeps every worker
    busy), every other job alone."""
    groups: dict[Any, list[int]] = {}
    tasks: list[list[int]] = []
    for k, key in enumerate(batch_keys(jobs)):
        if key is not None:
            groups.setdefault(key, []).append(k)
        else:
            tasks.append([k])
    in_memory = sum(len(g) for g in groups.values())
    size = max(1, min(size, math.ceil(in_memory / max(1, workers))))
    for group in groups.values():
        tasks += [group[i : i + size] for i in range(0, len(group), size)]
    return sorted(tasks)


def check_names(jobs: list[RunJob]) -> None:
    """:class:`FpfmError` when two different controllers share a name: their runs would be
    stored, batched and reported as one controller's."""
    seen: dict[str, Any] = {}
    for job in jobs:
        entry = controllers.resolve(job.controller, "controller")
        if seen.setdefault(job.name, entry) != entry:
            raise FpfmError(
                f"controller {job.name}: two different controllers have this name; give each "
                "a ControllerEntry(..., name='package.module:attr') of its own"
            )


def cpu_count() -> int:
    """CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def execute(
    jobs: list[RunJob],
    workers: int,
    on_done: Callable[[int, dict[str, Any]], None] | None = None,
    on_steps: Callable[[int], None] | None = None,
    batch: int = BATCH_RUNS,
) -> list[dict[str, Any]]:
    """Run ``jobs`` on ``workers`` processes (in this process for 1); results in job order.

    In-memory jobs of one :func:`batch_keys` key run in batches of up to ``batch``
    (:func:`batches`, :func:`simulate_batch`); results do not depend on the batching.
    ``on_done(k, result)`` is called once per finished job k, ``on_steps(n)`` as steps
    complete (for progress bars); neither affects the results. On SIGINT/SIGTERM
    (:class:`Interrupted`, see :func:`.errors.interruptible`) or any error the queued
    jobs are cancelled and the workers terminated before the exception goes on, carrying how
    many jobs finished; a worker that dies raises :class:`RunFailed`.
    """
    check_names(jobs)
    done = on_done or (lambda _k, _result: None)
    report = on_steps or (lambda _n: None)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    finished = 0
    total = sum(job.experiment.steps + 1 for job in jobs)  # steps to report
    reported = 0

    def steps(n: int) -> None:
        nonlocal reported
        reported += n
        report(n)

    try:
        tasks = batches(jobs, workers, batch)
        own = sorted(
            {j.controller for j in jobs if isinstance(j.controller, str)}
            - set(controllers.CONTROLLERS)
        )
        if (workers <= 1 or len(tasks) <= 1) and not own:  # code of your own: in a worker
            for task in tasks:
                for k, result in zip(
                    task, simulate_batch([jobs[k] for k in task], steps), strict=True
                ):
                    results[k] = result
                    finished += 1
                    done(k, result)
                check_interrupted()
            return results  # type: ignore[return-value]
        controllers.check_picklable([job.controller for job in jobs])
        context = multiprocessing.get_context("fork")
        queue = context.Queue()
        others = set(multiprocessing.active_children())  # any child but the pool's workers
        pool = ProcessPoolExecutor(
            min(workers, len(tasks)),
            mp_context=context,
            initializer=_init_worker,
            initargs=(queue,),
        )
        try:
            with held_signals():  # the workers start with them blocked, then ignore SIGINT
                futures = {
                    pool.submit(_simulate_in_worker, [jobs[k] for k in task]): task
                    for task in tasks
                }
            pending = set(futures)
            while pending:
                ready, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                check_interrupted()
                _drain(queue, steps)
                for future in ready:
                    try:
                        entries = future.result()
                    except BrokenProcessPool:
                        died = (
                            f"a worker process died (killed, or out of memory) after "
                            f"{finished} of {len(jobs)} runs had finished"
                        )
                        if own:  # an os._exit in the controller, most likely
                            raise FpfmError(
                                f"controller {', '.join(own)}: {died}; did it call os._exit?"
                            ) from None
                        raise RunFailed(died) from None
                    for k, result in zip(futures[future], entries, strict=True):
                        results[k] = result
                        finished += 1
                        done(k, result)
            # a worker's last reports may still be in the queue's pipe when its result is in
            _drain(queue, steps, until=lambda: reported >= total)
            return results  # type: ignore[return-value]
        finally:
            _stop(pool, [p for p in multiprocessing.active_children() if p not in others])
            queue.close()
    except Interrupted as exc:
        exc.done, exc.total = finished, len(jobs)
        raise


def _drain(
    queue: Any, steps: Callable[[int], None], until: Callable[[], bool] | None = None
) -> None:
    """Pass the queued step reports on; with ``until``, wait for more (up to 2 s) until it
    holds."""
    while until is None or not until():
        try:
            steps(queue.get(timeout=2.0) if until else queue.get_nowait())
        except Empty:
            return


def _stop(pool: ProcessPoolExecutor, processes: list[multiprocessing.process.BaseProcess]) -> None:
    """Cancel the queued jobs and end the workers, ``processes``, now (SIGTERM, then SIGKILL
    after 1 s)."""
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=1.0)
        if process.is_alive():
            process.kill()
            process.join()
