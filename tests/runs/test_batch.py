"""Runs advanced together (a batch axis through every kernel) give each run's trace as alone.

The reference is the single-run path: every run of a batch, in any order and batch size, must
produce the same trace bytes and the same summary entry as when it is simulated by itself, and
a controller without the ``batch`` capability must be run run by run with the same result.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from fpfm_cli.control.controller import PotentialFieldController
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.results.trace import POTENTIAL_FIELD, MemoryTrace, MemoryTraces, columns
from fpfm_cli.runs import runner
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.sim.simulation import Noise, PerRun

# An obstacle in the path and robots close together: perception, contact and the FIS all act
# within the first seconds; message loss and delay draw on the comms streams.
BUSY = {
    "name": "busy",
    "duration": 8.0,
    "runs": 6,
    "robots": 3,
    "world": {"obstacles": [{"type": "circle", "center": [0.7, 0.05], "radius": 0.12}]},
    "reference": {"path": {"type": "line", "start": [0, 0], "end": [2, 0]}, "speed": 0.15},
    "formation": {"shape": "triangle", "r_form": 0.3},
    "comms": {"drop": 0.2, "delay_steps": 2},
    "lidar": {"noise": "lds01", "rate": 10},
}
VARIANTS = {
    "per_beam": {},
    "grouped": {"controller": {"perception": {"model": "grouped"}}},
    "noise-free, no loss": {"lidar": {"noise": "none"}, "comms": {"drop": 0.0, "delay_steps": 0}},
    # the gyro 20 times the Burger's: the estimates drift apart within the 8 s
    "odometry": {"odometry": {"gyro_noise": 0.2, "gyro_bias": 0.2}},
}


def _experiment(variant: str):
    data = copy.deepcopy(BUSY)
    for key, value in VARIANTS[variant].items():
        data[key] = {**data.get(key, {}), **value}
    return parse_experiment(data, "busy")


def _alone(exp, kind: str, run: int) -> np.ndarray:
    memory = MemoryTrace(exp.n_robots, columns(POTENTIAL_FIELD, exp.odometry is not None))
    runner.run_into(exp, kind, run, memory)
    return memory.frame().to_numpy()


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("order", [(1, 2), (3, 1, 2), (6, 4, 1, 5, 2, 3)])
def test_every_run_of_a_batch_has_its_trace_from_alone(variant, order):
    exp = _experiment(variant)
    scene = build_scene(exp)
    for kind in ("fis", "fixed"):
        streams = [runner.run_streams(exp.seed, k) for k in order]
        starts = np.stack([runner.start_poses(scene, s[0]) for s in streams])
        noises = [runner.run_noise(exp, s) for s in streams]
        logged = columns(POTENTIAL_FIELD, exp.odometry is not None)
        traces = MemoryTraces(len(order), exp.n_robots, logged)
        controller = controllers.build(exp, scene, kind)
        runner.build_simulation(exp, scene).run_batch(starts, controller, exp.steps, noises, traces)
        for r, k in enumerate(order):
            batched = traces.frame(r).to_numpy()
            assert batched.tobytes() == _alone(exp, kind, k).tobytes(), (kind, k, order)


@pytest.mark.parametrize("variant", ["per_beam", "odometry"])
def test_batched_entries_equal_single_ones_and_the_runs_differ(variant):
    exp = _experiment(variant)
    jobs = [runner.RunJob(exp, kind, k, None) for kind in ("fis", "fixed") for k in (4, 1, 3)]
    alone = [runner.simulate(job) for job in jobs]
    assert runner.simulate_batch(jobs) == alone
    assert alone[0]["robots"] != alone[1]["robots"]  # the runs are not copies of each other


class _PerRunOnly:
    """A controller with only the per-run protocol (what a user's own controller may be)."""

    def __init__(self, inner):
        self.inner, self.calls = inner, 0

    def __call__(self, obs: Observation) -> Command:
        self.calls += 1
        return self.inner(obs)


def test_a_controller_without_batch_runs_run_by_run(monkeypatch):
    exp = _experiment("grouped")
    jobs = [runner.RunJob(exp, "fis", k, None) for k in (1, 2, 3)]
    expected = [runner.simulate(job) for job in jobs]
    built = controllers.build
    wrapped: list[_PerRunOnly] = []

    def per_run_only(*args):
        wrapped.append(_PerRunOnly(built(*args)))
        return wrapped[-1]

    monkeypatch.setattr(controllers, "build", per_run_only)
    assert runner.simulate_batch(jobs) == expected
    assert sum(c.calls for c in wrapped) == len(jobs) * (exp.steps + 1)


def test_per_run_controllers_as_one_batch_equal_the_batch_controller():
    exp = _experiment("per_beam")
    scene = build_scene(exp)
    sim = runner.build_simulation(exp, scene)
    order = (2, 5, 1)
    results = []
    for make in (
        lambda: controllers.build(exp, scene, "fis"),
        lambda: PerRun([controllers.build(exp, scene, "fis") for _ in order]),
    ):
        streams = [runner.run_streams(exp.seed, k) for k in order]
        starts = np.stack([runner.start_poses(scene, s[0]) for s in streams])
        noises = [Noise(s[1], s[2]) for s in streams]
        traces = MemoryTraces(len(order), exp.n_robots)
        sim.run_batch(starts, make(), exp.steps, noises, traces)
        results.append([traces.frame(r).to_numpy().tobytes() for r in range(len(order))])
    assert results[0] == results[1]


def test_execute_groups_in_memory_runs_and_keeps_file_runs_alone(tmp_path):
    a, b = _experiment("per_beam"), _experiment("grouped")
    jobs = [runner.RunJob(a, "fis", k, None) for k in range(1, 8)]
    jobs += [runner.RunJob(b, "fis", k, None) for k in (1, 2)]
    jobs += [runner.RunJob(a, "fixed", 1, tmp_path), runner.RunJob(a, "fis", 9, None)]
    tasks = runner.batches(jobs, workers=2, size=4)
    assert sorted(k for task in tasks for k in task) == list(range(len(jobs)))
    for task in tasks:
        first = jobs[task[0]]
        assert len(task) <= 4
        assert all(jobs[k].experiment is first.experiment for k in task)
        assert all(jobs[k].controller == first.controller for k in task)
        assert len(task) == 1 or all(jobs[k].out_dir is None for k in task)
    assert [9] in tasks  # the file run alone
    assert runner.execute(jobs, 2) == [runner.simulate(job) for job in jobs]


# Three worlds the runs of one batch may share: other obstacles, another path, other starts
WORLDS = [
    {},
    {"world": {"obstacles": [{"type": "box", "center": [0.9, -0.3], "size": [0.3, 0.2]}]}},
    {
        "reference": {"path": {"type": "line", "start": [0, 0.1], "end": [2, 0.3]}, "speed": 0.15},
        "robots": {"starts": [{"pose": [-0.3, y, 0.1]} for y in (-0.3, 0.1, 0.5)]},
        "name": "busy-c",
        "seed": 11,
    },
]


def _world(k: int):
    return parse_experiment(copy.deepcopy(BUSY) | WORLDS[k], f"world {k}")


def test_runs_in_different_worlds_share_a_batch_and_each_has_its_trace_from_alone():
    worlds = [_world(k) for k in range(3)]
    order = [(0, 1), (1, 1), (2, 2), (0, 3), (1, 2), (2, 1)]  # (world, run), interleaved
    jobs = [runner.RunJob(worlds[w], "fis", k, None) for w, k in order]
    assert len(set(runner.batch_keys(jobs))) == 1
    assert runner.batches(jobs, workers=1) == [list(range(len(jobs)))]
    _, traces = runner.batch_traces(jobs)
    for r, (w, k) in enumerate(order):
        assert traces.frame(r).to_numpy().tobytes() == _alone(worlds[w], "fis", k).tobytes()
    assert runner.simulate_batch(jobs) == [runner.simulate(job) for job in jobs]


@pytest.mark.parametrize(
    ("change", "shared"),
    [
        ({"world": {"obstacles": []}}, True),
        ({"seed": 3, "runs": 2, "name": "other", "metrics": {"window": "path_end"}}, True),
        ({"duration": 9.0}, True),  # run to the longer one's end, each trace cut at its own
        ({"lidar": {"noise": "gaussian"}}, False),
        ({"controller": {"fis": {"drop": "target"}}}, False),  # another FIS
        ({"formation": {"shape": "line", "r_form": 0.3}}, False),  # other neighbours
    ],
)
def test_a_batch_holds_experiments_that_differ_only_in_their_worlds(change, shared):
    base, other = _world(0), parse_experiment(copy.deepcopy(BUSY) | change, "other")
    keys = runner.batch_keys([runner.RunJob(e, "fis", 1, None) for e in (base, other)])
    assert (keys[0] == keys[1]) is shared


def test_runs_of_other_lengths_share_a_batch_each_cut_at_its_own_end():
    short = parse_experiment(copy.deepcopy(BUSY) | WORLDS[1] | {"duration": 5.0}, "short")
    long = _world(2)
    jobs = [runner.RunJob(e, "fis", k, None) for e, k in ((long, 1), (short, 2), (long, 3))]
    assert len(set(runner.batch_keys(jobs))) == 1
    told: list[int] = []
    assert runner.simulate_batch(jobs, told.append) == [runner.simulate(job) for job in jobs]
    assert sum(told) == 2 * (long.steps + 1) + short.steps + 1  # no step past a run's end
    # a controller of one's own is never called past its run's end: only runs of one length
    own = [runner.RunJob(e, SLOW, 1, None) for e in (long, short)]
    assert len(set(runner.batch_keys(own))) == 2


def test_trace_columns_read_the_numbers_pandas_reads(tmp_path):
    """`fpfm run` computes a run's statistics from its trace file without pandas."""
    from fpfm_cli.results.trace import read_trace, trace_columns

    exp = _experiment("per_beam")
    runner.simulate(runner.RunJob(exp, "fis", 2, tmp_path))
    path = tmp_path / "runs" / "fis-seed2.csv"
    columns, frame = trace_columns(path), read_trace(path)
    assert list(columns) == list(frame.columns)
    for name, values in columns.items():
        assert values.tobytes() == frame[name].to_numpy(dtype=float).tobytes(), name


class _Slow(PotentialFieldController):
    """The built-in controller at a tenth of its speed: a subclass that overrides __call__."""

    def __call__(self, obs: Observation) -> Command:
        cmd = super().__call__(obs)
        return Command(0.1 * cmd.v, cmd.omega, cmd.diagnostics)


def _slow(exp, scene):
    built = controllers.build(exp, scene, "fis")
    return _Slow(built.params, built.gains)


SLOW = controllers.ControllerEntry(_slow, diagnostics=POTENTIAL_FIELD, name="test_batch:SLOW")


class _Sometimes:
    """Logs ``near`` only while robot 1 is above y = 0: at some steps of some runs."""

    def __init__(self, inner) -> None:
        self.inner = inner

    def __call__(self, obs: Observation) -> Command:
        cmd = self.inner(obs)
        extra = {"near": obs.pose[:, 1]} if obs.pose[0, 1] > 0 else {}
        return Command(cmd.v, cmd.omega, {**cmd.diagnostics, **extra})


SOMETIMES = controllers.ControllerEntry(
    lambda exp, scene: _Sometimes(controllers.build(exp, scene, "fis")),
    diagnostics=(*POTENTIAL_FIELD, "near"),
    name="test_batch:SOMETIMES",
)


@pytest.mark.parametrize("entry", [SLOW, SOMETIMES], ids=["subclass", "late key"])
def test_a_controller_of_ones_own_is_called_run_by_run_as_alone(entry):
    exp = _experiment("grouped")
    jobs = [runner.RunJob(exp, entry, k, None) for k in (2, 1, 3)]
    alone = [runner.simulate(job) for job in jobs]
    assert runner.simulate_batch(jobs) == alone
    assert runner.simulate_batch(jobs[::-1]) == alone[::-1]
    if entry is SLOW:  # its own __call__ ran, not the built-in's batch
        fis = runner.simulate(runner.RunJob(exp, "fis", 2, None))
        assert alone[0]["robots"] != fis["robots"]


def test_two_controllers_with_one_name_are_refused():
    exp = _experiment("grouped")
    other = controllers.ControllerEntry(_slow, diagnostics=POTENTIAL_FIELD, name=SLOW.name)
    twin = controllers.ControllerEntry(
        lambda e, s: controllers.build(e, s, "fixed"), name=SLOW.name
    )
    jobs = [runner.RunJob(exp, SLOW, 1, None), runner.RunJob(exp, twin, 1, None)]
    with pytest.raises(FpfmError, match="two different controllers have this name"):
        runner.execute(jobs, 1)
    assert len(runner.execute([jobs[0], runner.RunJob(exp, other, 2, None)], 1)) == 2  # equal


def test_odometry_runs_are_the_same_on_any_number_of_workers(tmp_path):
    """With odometry on, a run's trace file and entry do not depend on --jobs or on batching
    (file runs alone, in-memory ones together), and its estimate drifts from the truth."""
    from fpfm_cli.results.trace import read_trace

    exp = _experiment("odometry")
    texts, entries = [], []
    for workers in (1, 2):
        out = tmp_path / str(workers)
        jobs = [runner.RunJob(exp, "fis", k, out) for k in (2, 5)]
        jobs += [runner.RunJob(exp, "fis", k, None) for k in (2, 5)]
        entries.append(runner.execute(jobs, workers))
        texts.append([(out / "runs" / f"fis-seed{k}.csv").read_bytes() for k in (2, 5)])
    assert texts[0] == texts[1] and entries[0] == entries[1]
    files, memory = entries[0][:2], entries[0][2:]
    for on_file, in_memory in zip(files, memory, strict=True):  # %.12g text against floats
        for a, b in zip(on_file["robots"], in_memory["robots"], strict=True):
            assert a.keys() == b.keys()
            for key, value in a.items():
                assert value == (b[key] if value is None else pytest.approx(b[key], rel=1e-9))
    trace = read_trace(tmp_path / "1" / "runs" / "fis-seed2.csv")
    assert (np.hypot(trace.x_hat - trace.x, trace.y_hat - trace.y).iloc[-3:] > 1e-4).all()
