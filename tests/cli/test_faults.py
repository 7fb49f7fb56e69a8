"""Faults during a run: each leaves the output folder exactly as before or exactly the new
complete result, no debris after the next start, and no process behind.

The runs are real `fpfm` processes (their own process group, as a shell starts them); a fault
is injected once the run has reached a given point, observed in the files it writes.
"""

from __future__ import annotations

import errno
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import MINIMAL

FPFM = [sys.executable, "-m", "fpfm_cli"]
WAIT = 60.0  # seconds before a test gives up on a point it waits for (not a timing check)


def _snapshot(root: Path) -> dict[str, str]:
    """Every file under ``root`` (names starting with "." too) → its SHA-256."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _write(tmp_path: Path, name: str, **changes: object) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(MINIMAL | {"name": "mini"} | changes))
    return path


def _run_one_job(experiment: Path, out: Path) -> subprocess.CompletedProcess:
    """``fpfm run EXPERIMENT --jobs 1 --out OUT`` to completion, output captured."""
    command = [*FPFM, "run", experiment, "--jobs", "1", "--out", out]
    return subprocess.run(command, capture_output=True, text=True)


def _start(*args: object) -> subprocess.Popen:
    return subprocess.Popen(
        [*FPFM, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _until(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"never reached: {what}")
        time.sleep(0.02)


def _group(pgid: int) -> list[int]:
    """Live (not zombie) processes of a process group."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


def _staged_traces(out: Path) -> int:
    return sum(1 for _ in out.glob(".mini.staging-*/runs/*.csv"))


@pytest.fixture
def before(tmp_path: Path) -> tuple[Path, Path, dict[str, str]]:
    """A complete earlier result in out/mini, and the experiment file of a longer run."""
    tmp = tmp_path
    out = tmp / "out"
    done = subprocess.run(
        [*FPFM, "run", _write(tmp, "short", duration=1.0, runs=2), "--jobs", "1", "--out", out],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    (out / "mini" / "sweep-x").mkdir()  # a sweep's folder: carried over by every publication
    (out / "mini" / "sweep-x" / "sweep.md").write_text("kept\n")
    return out, _write(tmp, "long", duration=300.0, runs=8), _snapshot(out)


def _assert_unchanged_after_next_start(out: Path, snapshot: dict[str, str], long: Path) -> None:
    assert _only_debris(out, snapshot)
    # the next start clears the debris and publishes exactly its own complete result
    short = long.with_name("short.yaml")
    done = subprocess.run(
        [*FPFM, "run", short, "--runs", "1", "--seed", "3", "--jobs", "1", "--out", out],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    after = _snapshot(out)
    # the new result is added: the previous one (another seed) kept byte for byte in earlier/
    (group,) = [p.name for p in (out / "mini" / "earlier").iterdir()]
    for name in ("runs/fis-seed1.csv", "runs/fis-seed2.csv", "summary.json"):
        assert after[f"mini/earlier/{group}/{name}"] == snapshot[f"mini/{name}"]
    assert sorted(k for k in after if not k.startswith(("mini/earlier/", "mini/store/"))) == [
        "mini/runs/fis-seed1.csv",
        "mini/summary.json",
        "mini/sweep-x/sweep.md",
    ]
    assert after["mini/sweep-x/sweep.md"] == snapshot["mini/sweep-x/sweep.md"]
    rows = pd.read_parquet(out / "mini" / "store" / "results.parquet")
    assert sorted(set(zip(rows["seed"], rows["run"], strict=True))) == [(0, 1), (0, 2), (3, 1)]


def _only_debris(out: Path, snapshot: dict[str, str]) -> bool:
    now = _snapshot(out)
    kept = {k: v for k, v in now.items() if not k.startswith(".mini.")}
    return kept == snapshot


@pytest.mark.parametrize(
    ("how", "point", "code"),
    [
        ("SIGINT to the group", "starting", 130),
        ("SIGINT to the group", "first trace", 130),
        ("SIGTERM to the main process", "first trace", 143),
        ("SIGKILL to a worker", "first trace", 1),
    ],
)
def test_fault_leaves_the_previous_result(before, how: str, point: str, code: int) -> None:
    out, long, snapshot = before
    process = _start("run", long, "--jobs", "2", "--out", out)
    if point == "starting":
        _until(lambda: any(out.glob(".mini.staging-*")), "the staging folder")
    else:
        _until(lambda: _staged_traces(out) >= 1, "a finished trace")
    if how.startswith("SIGINT"):
        os.killpg(process.pid, signal.SIGINT)
    elif how.startswith("SIGTERM"):
        process.send_signal(signal.SIGTERM)
    else:
        workers = [pid for pid in _group(process.pid) if pid != process.pid]
        os.kill(max(workers), signal.SIGKILL)
    _, err = process.communicate(timeout=WAIT)
    assert process.returncode == code, err
    lines = [line for line in err.splitlines() if line.startswith(("interrupted", "error"))]
    assert len(lines) == 1 and "Traceback" not in err
    assert not _group(process.pid)  # no worker left behind
    _assert_unchanged_after_next_start(out, snapshot, long)


def test_sigkill_of_the_main_process_leaves_debris_the_next_start_removes(before) -> None:
    out, long, snapshot = before
    process = _start("run", long, "--jobs", "2", "--out", out)
    _until(lambda: _staged_traces(out) >= 1, "a finished trace")
    process.kill()  # the main process only: its workers follow it
    process.communicate(timeout=WAIT)
    _until(lambda: not _group(process.pid), "no worker left")
    assert _only_debris(out, snapshot)
    _assert_unchanged_after_next_start(out, snapshot, long)


def test_two_runs_into_one_folder(before, tmp_path: Path) -> None:
    out, long, snapshot = before
    # 8 runs of 300 s (~4 s): the second command's start-up (~1 s) must fall inside the first
    first = _start("run", long, "--runs", "8", "--jobs", "1", "--out", out)
    _until(lambda: any(out.glob(".mini.staging-*")), "the first run's staging folder")
    second = subprocess.run(
        [*FPFM, "run", _write(tmp_path, "other", duration=1.0), "--seed", "9", "--out", out],
        capture_output=True,
        text=True,
    )
    assert second.returncode == 2
    assert f"in use by another fpfm process (pid {first.pid}" in second.stderr
    _, err = first.communicate(timeout=WAIT)
    assert first.returncode == 0, err
    after = _snapshot(out)
    runs = sorted(k for k in after if k.startswith("mini/runs/"))
    assert runs == [f"mini/runs/fis-seed{k}.csv" for k in range(1, 9)]  # exactly the new result
    assert after["mini/sweep-x/sweep.md"] == snapshot["mini/sweep-x/sweep.md"]
    assert not [k for k in after if k.startswith(".")]
    report = subprocess.run([*FPFM, "report", out / "mini"], capture_output=True, text=True)
    assert report.returncode == 0, report.stderr


def test_a_stale_lock_is_taken_over(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / ".mini.lock").write_text("4194311\n")  # a pid above Linux's pid_max: no process
    done = subprocess.run(
        [*FPFM, "run", _write(tmp_path, "s", duration=1.0, runs=1), "--jobs", "1", "--out", out],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert not (out / ".mini.lock").exists()


def test_full_disk_names_the_file_and_keeps_the_previous_result(
    cli, tmp_path: Path, monkeypatch
) -> None:
    from fpfm_cli.results import trace

    exp = _write(tmp_path, "s", duration=1.0, runs=2)
    out = tmp_path / "out"
    assert cli("run", exp, "--jobs", "1", "--out", out).exit_code == 0
    snapshot = _snapshot(out)
    calls = {"n": 0}
    original = trace.TraceWriter._write

    def full(self, text: str) -> None:
        calls["n"] += 1
        if calls["n"] > 3:  # the second trace: some bytes fit, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        original(self, text)

    monkeypatch.setattr(trace.TraceWriter, "_write", full)
    result = cli("run", exp, "--jobs", "1", "--seed", "5", "--out", out)
    assert result.exit_code == 2
    assert "No space left on device" in result.output and "fis-seed" in result.output
    assert _snapshot(out) == snapshot


def test_a_real_full_disk_keeps_the_previous_result(tmp_path: Path) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        out = disk / "out"
        done = _run_one_job(_write(tmp_path, "s", duration=1.0, runs=2), out)
        assert done.returncode == 0, done.stderr
        snapshot = _snapshot(out)
        # 601 steps × 3 robots × ~200 bytes per row: a trace larger than the disk
        full = _run_one_job(_write(tmp_path, "l", duration=60.0, runs=2), out)
        assert full.returncode == 2, full.stderr
        lines = [line for line in full.stderr.splitlines() if line.startswith("error")]
        assert len(lines) == 1 and "No space left on device" in lines[0]
        assert "/runs/fis-seed1.csv" in lines[0] and "Traceback" not in full.stderr
        assert _snapshot(out) == snapshot  # nothing left behind either
    finally:
        subprocess.run(["umount", str(disk)], check=True)
