"""Locks, crash recovery, resumable sweeps and the compile-cache fallback."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.results.transaction import (
    FolderLock,
    Staged,
    locked,
    mark,
    recover,
    transaction,
)
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.kernels import private


def test_a_held_lock_refuses_a_second_holder_naming_the_pid(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    with locked(folder):
        assert (tmp_path / ".exp.lock").read_text() == f"{os.getpid()}\n"
        with pytest.raises(FpfmError, match=f"in use by another fpfm process \\(pid {os.getpid()}"):
            FolderLock(folder).acquire()
    assert not (tmp_path / ".exp.lock").exists()
    with locked(folder):  # free again
        pass


def test_a_failed_transaction_leaves_the_folder_as_it_was(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    (folder / "runs").mkdir(parents=True)
    (folder / "runs" / "a.csv").write_text("old")
    with pytest.raises(RuntimeError), transaction(folder) as staging:
        (staging / "runs").mkdir()
        (staging / "runs" / "b.csv").write_text("new")
        raise RuntimeError
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp"]
    assert [p.name for p in (folder / "runs").iterdir()] == ["a.csv"]


def test_a_publication_replaces_runs_and_keeps_other_sub_folders(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    (folder / "runs").mkdir(parents=True)
    (folder / "runs" / "a.csv").write_text("old")
    (folder / "report.md").write_text("old report")
    (folder / "sweep-x").mkdir()
    (folder / "sweep-x" / "sweep.md").write_text("sweep")
    with transaction(folder) as staging:
        (staging / "runs").mkdir()
        (staging / "runs" / "b.csv").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp"]
    assert sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()) == [
        "runs/b.csv",
        "sweep-x/sweep.md",
    ]


def test_recovery_from_a_crash_between_the_two_renames(tmp_path: Path) -> None:
    """Without an exchange call: target renamed away, new version not yet in place."""
    folder = tmp_path / "exp"
    old = tmp_path / ".exp.old-99"
    (old / "runs").mkdir(parents=True)
    (old / "runs" / "a.csv").write_text("old")
    staging = Staged(folder).path
    (staging / "sweep-x").mkdir(parents=True)  # carried over before the crash
    (staging / "sweep-x" / "sweep.md").write_text("sweep")
    mark(old)  # both made by fpfm (the old version was a published folder)
    mark(staging)
    recover(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp"]
    assert (folder / "runs" / "a.csv").read_text() == "old"
    assert (folder / "sweep-x" / "sweep.md").read_text() == "sweep"


def _sweep(cli, exp: Path, out: Path):
    return cli(
        "sweep",
        exp,
        "--vary",
        "controller.r_obs=0.2,0.3",
        "--controllers",
        "fis,fixed",
        "--runs",
        "2",
        "--jobs",
        "1",
        "--out",
        out,
    )


def test_a_sweep_keeps_finished_cells_and_resumes(cli, tmp_path: Path, monkeypatch) -> None:
    from fpfm_cli.runs import runner

    exp = tmp_path / "mini.yaml"
    exp.write_text(yaml.safe_dump(MINIMAL | {"duration": 2.0}))
    first = _sweep(cli, exp, tmp_path / "a")
    assert first.exit_code == 0, first.output
    (folder,) = (tmp_path / "a" / "mini").glob("sweep-controller.r_obs-*")
    cells = sorted((folder / "cells").glob("*.json"))
    assert len(cells) == 2 * 2  # cells × controllers
    complete = (folder / "sweep.csv").read_text()
    cells[0].unlink()
    (folder / "sweep.csv").unlink()
    ran = []
    batch = runner.simulate_batch  # what runner.execute calls for every task of runs
    monkeypatch.setattr(
        runner,
        "simulate_batch",
        lambda jobs, report=None: ran.extend(j.run for j in jobs) or batch(jobs, report),
    )
    second = _sweep(cli, exp, tmp_path / "a")
    assert second.exit_code == 0, second.output
    assert re.search(r"; 3 of \d+ cells × controllers kept", second.output.replace("\n", " "))
    assert sorted(ran) == [1, 2]  # only the missing cell's two runs
    assert (folder / "sweep.csv").read_text() == complete


def test_an_interrupted_sweep_keeps_only_whole_cells(tmp_path: Path) -> None:
    import signal
    import time

    exp = tmp_path / "mini.yaml"
    exp.write_text(yaml.safe_dump(MINIMAL | {"duration": 120.0}))
    args = [
        sys.executable,
        "-m",
        "fpfm_cli",
        "sweep",
        str(exp),
        "--vary",
        "controller.r_obs=0.2,0.25,0.3",
        "--runs",
        "2",
        "--jobs",
        "2",
        "--out",
        str(tmp_path / "o"),
    ]
    process = subprocess.Popen(
        args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, start_new_session=True
    )
    found = tmp_path / "o" / "mini"
    deadline = time.monotonic() + 60
    while not list(found.glob("sweep-controller.r_obs-*/cells/*.json")) and (
        time.monotonic() < deadline
    ):
        time.sleep(0.02)
    (cells,) = found.glob("sweep-controller.r_obs-*/cells")
    os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "cells × controllers finished; those kept in" in err
    kept = list(cells.glob("*.json"))
    assert kept and not (cells.parent / "sweep.csv").exists()
    for cell in kept:  # whole cells only: every run of it
        assert len(yaml.safe_load(cell.read_text())["runs"]) == 2


def test_cache_folder_of_another_user_or_open_to_others_is_refused(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    assert private(mine) and mine.stat().st_mode & 0o777 == 0o700
    shared = tmp_path / "shared"
    shared.mkdir(mode=0o777)
    shared.chmod(0o777)
    assert not private(shared)
    if os.getuid() == 0:  # root can hand a folder to another user
        planted = tmp_path / "planted"
        planted.mkdir(mode=0o700)
        os.chown(planted, 65534, 65534)
        assert not private(planted)


# the first kernel call configures numba, then imports it: where does its cache go?
FIRST_KERNEL_CALL = (
    "from fpfm_cli.sim.unicycle import wrap_angle\n"
    "wrap_angle(1.0); import numba; print(numba.config.CACHE_DIR)"
)


def test_unwritable_numba_cache_dir_falls_back_with_one_warning(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(blocker / "cache"), TMPDIR=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-c", FIRST_KERNEL_CALL],
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0
    assert done.stderr.count("warning") == 1 and "is not writable" in done.stderr
    cache = Path(done.stdout.strip())  # the fallback's folder for these kernel sources
    fallback = cache.parent
    assert cache.name.startswith("fpfm-kernels-")
    assert fallback.parent == tmp_path and fallback.stat().st_mode & 0o777 == 0o700


def test_the_kernel_cache_folder_is_keyed_by_every_kernel_source(
    tmp_path: Path, monkeypatch
) -> None:
    """numba's cache checks only a kernel's own file, but a kernel carries the code of the
    kernels it calls from other files: an edit of any of them must name another folder."""
    import shutil

    from fpfm_cli.runtime import kernels

    package = tmp_path / "fpfm_cli"
    for sub in kernels.KERNEL_PACKAGES:
        shutil.copytree(kernels.PACKAGE / sub, package / sub)
    (package / "runtime").mkdir()
    shutil.copy(kernels.PACKAGE / "runtime" / "kernels.py", package / "runtime")
    monkeypatch.setattr(kernels, "PACKAGE", package)
    before = kernels.sources_digest()
    callee = package / "sim" / "geometry.py"  # called by lidar.py's and contact.py's kernels
    callee.write_text(callee.read_text() + "\n# an edit\n")
    edited = kernels.sources_digest()
    assert edited != before
    monkeypatch.setenv("NUMBA_DISABLE_INTEL_SVML", "0")  # SVML's rounding is other machine code
    assert kernels.sources_digest() not in (before, edited)
    out = subprocess.run(
        [sys.executable, "-c", FIRST_KERNEL_CALL], capture_output=True, text=True, check=True
    )
    assert Path(out.stdout.strip()).name.startswith("fpfm-kernels-")


def test_a_numba_cache_dir_another_user_can_write_is_not_used(tmp_path: Path) -> None:
    """A shared NUMBA_CACHE_DIR that another user made (or anyone may write) could hold
    planted machine code: fpfm caches in a private folder instead, with one warning."""
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)  # as /var/tmp/fpfm-numba pre-created by someone else, open to all
    env = dict(os.environ, NUMBA_CACHE_DIR=str(shared), TMPDIR=str(tmp_path))
    done = subprocess.run(
        [sys.executable, "-c", FIRST_KERNEL_CALL], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("warning") == 1 and "not this user's alone" in done.stderr
    used = Path(done.stdout.strip())
    assert shared not in used.parents and list(shared.iterdir()) == []
