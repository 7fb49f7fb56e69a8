"""Dask distributed as the engine beyond one machine: batches of seeded runs on a cluster.

``--scheduler tcp://HOST:8786`` connects to a running ``dask scheduler``; ``--scheduler local:N``
starts a :class:`distributed.LocalCluster` of N single-threaded worker processes on loopback.
Before anything runs, every worker's fpfm and numba versions are checked against this
client's, and every worker simulates a few steps once (warm-up: numba compiles or loads its
cache there, ``NUMBA_CACHE_DIR`` on the worker's node). Runs then go out in batches
(:func:`batches`: whole cells × controllers, ~100-1,000 runs a task, fewer for a small study),
each task keyed by its runs' settings hash and seeds (:func:`task_key`), and results come back
as tasks finish, in the same form as :func:`fpfm_cli.runs.runner.execute` gives them. A run's result
depends only on its job, so any cluster gives the process pool's results byte for byte.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import re
from collections.abc import Callable, Iterator
from importlib import metadata
from typing import Any

from fpfm_cli import __version__
from fpfm_cli.experiment.loading import cell_key
from fpfm_cli.runs.runner import RunJob, batch_keys, check_names, simulate, simulate_batch
from fpfm_cli.runtime.errors import FpfmError, Interrupted, check_interrupted
from fpfm_cli.runtime.optional import require
from fpfm_cli.runtime.text import counted

MAX_BATCH = 1000  # runs per task at most
TASKS_PER_WORKER = 4  # aim for this many tasks per worker, so the load evens out
WORKER_TIMEOUT = 60.0  # s to wait for a first worker of a remote scheduler
CONNECT_TIMEOUT = 5.0  # s to reach a remote scheduler (a closed port fails after this)
_LOCAL = re.compile(r"^local:(\d+)$")
_REMOTE = re.compile(r"^(tcp|tls)://[^\s:/]+:\d+$")


def parse_scheduler(text: str) -> str | int:
    """``local:N`` → N (workers of a LocalCluster); ``tcp://HOST:PORT`` → the address."""
    local = _LOCAL.match(text)
    if local and int(local.group(1)) >= 1:
        return int(local.group(1))
    if _REMOTE.match(text):
        return text
    raise FpfmError(
        f"--scheduler: expected tcp://HOST:PORT (a dask scheduler) or local:N "
        f"(N >= 1 worker processes on this machine), found {text!r}"
    )


def stack_versions() -> dict[str, str]:
    """The versions a worker must share with the client: fpfm's and numba's."""
    return {"fpfm": __version__, "numba": metadata.version("numba")}


def warm_up(job: RunJob) -> None:
    """Simulate two steps of ``job``: numba compiles, or loads its cache, once per worker."""
    exp = job.experiment
    simulate(RunJob(exp.model_copy(update={"duration": 2 * exp.dt}), job.controller, 1, None))


def check_workers(found: dict[str, dict[str, str]], scheduler: str) -> None:
    """Every worker's :func:`stack_versions` equals the client's, or one line naming one that
    differs."""
    mine = stack_versions()
    for address, theirs in sorted(found.items()):
        if theirs != mine:
            have = ", ".join(f"{k} {v}" for k, v in theirs.items())
            want = ", ".join(f"{k} {v}" for k, v in mine.items())
            raise FpfmError(
                f"--scheduler {scheduler}: worker {address} has {have}, this client "
                f"{want}; install the same versions on every worker"
            )


@contextlib.contextmanager
def connect(
    scheduler: str, warm: RunJob | None = None, note: Callable[[str], None] | None = None
) -> Iterator[Any]:
    """A :class:`distributed.Client` on ``scheduler`` (see :func:`parse_scheduler`), its
    workers checked and warmed up on ``warm``; closed (and a local cluster stopped) on exit.
    ``note(line)`` says what it starts or reaches, then the scheduler's address and workers."""
    distributed = require("distributed", "cluster")
    target = parse_scheduler(scheduler)
    tell = note or (lambda _line: None)
    cluster = None
    tell(
        f"Dask: starting a local cluster of {counted(target, 'worker')} (a process each)"
        if isinstance(target, int)
        else f"Dask: connecting to the scheduler {scheduler}"
    )
    try:
        if isinstance(target, int):
            cluster = distributed.LocalCluster(
                n_workers=target,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(target, timeout=CONNECT_TIMEOUT)
    except OSError as exc:  # a refused or unanswered connection: distributed's timeout
        raise FpfmError(
            f"--scheduler {scheduler}: cannot connect within {CONNECT_TIMEOUT:g} s ({exc}); "
            f"is `dask scheduler` running there?"
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except TimeoutError:
            raise FpfmError(
                f"--scheduler {scheduler}: no worker joined within "
                f"{WORKER_TIMEOUT:g} s; start `dask worker {scheduler}`"
            ) from None
        check_workers(client.run(stack_versions), scheduler)
        if warm is not None:
            client.run(warm_up, warm)
        info = client.scheduler_info()
        tell(
            f"Dask: scheduler {info['address']}, {counted(len(info['workers']), 'worker')} "
            "(checked and warmed up); progress moves as tasks finish"
        )
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def batches(jobs: list[RunJob], workers: int) -> list[list[int]]:
    """Job indices grouped into tasks of about ``len(jobs) / (4 workers)`` runs, clamped to
    1..:data:`MAX_BATCH`: the runs of one batch key
    (:func:`~fpfm_cli.runs.runner.batch_keys`) stay together, small cells share a task, a large
    one is split so that every worker gets work."""
    size = max(1, min(MAX_BATCH, math.ceil(len(jobs) / (TASKS_PER_WORKER * max(1, workers)))))
    groups: dict[Any, list[int]] = {}
    for k, key in enumerate(batch_keys(jobs)):
        groups.setdefault(key, []).append(k)
    out: list[list[int]] = []
    for group in groups.values():
        if out and len(out[-1]) + len(group) <= size:
            out[-1].extend(group)
            continue
        out.extend(group[i : i + size] for i in range(0, len(group), size))
    return out


def task_key(jobs: list[RunJob]) -> str:
    """A task's name from what its results depend on: each run's settings hash and seed."""
    text = ";".join(f"{cell_key(j.experiment, j.name)}:{j.experiment.seed}:{j.run}" for j in jobs)
    return "fpfm-runs-" + hashlib.sha256(text.encode()).hexdigest()[:24]


def execute(
    client: Any,
    jobs: list[RunJob],
    on_done: Callable[[int, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``jobs`` on the cluster of ``client``; results in job order, ``on_done(k, result)``
    for each job as its task's results arrive. On an interruption or error the outstanding
    tasks are cancelled before the exception goes on."""
    from distributed import wait

    check_names(jobs)
    done = on_done or (lambda _k, _result: None)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    futures = {}
    for group in batches(jobs, workers):
        batch = [jobs[k] for k in group]
        futures[client.submit(simulate_batch, batch, key=task_key(batch), pure=False)] = group
    pending = set(futures)
    finished = 0
    try:
        while pending:
            try:
                ready, pending = wait(pending, timeout=0.2, return_when="FIRST_COMPLETED")
            except TimeoutError:
                ready = set()
            check_interrupted()
            for future in ready:
                for k, result in zip(futures[future], future.result(), strict=True):
                    results[k] = result
                    finished += 1
                    done(k, result)
        return results  # type: ignore[return-value]
    except Interrupted as exc:
        exc.done, exc.total = finished, len(jobs)
        raise
    finally:
        client.cancel(list(pending))
