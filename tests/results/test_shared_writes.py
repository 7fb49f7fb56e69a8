"""Files every experiment shares (``reports/index.md``, ``reports/compare_overview.md``) are
written under their own lock: a second writer waits for the first instead of overwriting
what it wrote from an older state of the folders."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
from conftest import MINIMAL

from fpfm_cli.results import transaction as outputs
from fpfm_cli.results.transaction import FolderLock


@pytest.fixture
def held(monkeypatch):
    """``hold(path)``: another process's lock of ``path``, let go at the waiter's first pause;
    returns the list of pauses the waiter made."""
    pauses: list[float] = []
    locks: list[FolderLock] = []

    def sleep(seconds: float) -> None:
        pauses.append(seconds)
        for lock in locks:
            lock.release()

    monkeypatch.setattr(outputs, "time", SimpleNamespace(monotonic=time.monotonic, sleep=sleep))

    def hold(path):
        lock = FolderLock(path)
        lock.acquire()
        locks.append(lock)
        return pauses

    yield hold
    for lock in locks:
        lock.release()


def test_compare_waits_for_the_overview_lock(cli, write_yaml, tmp_path, held):
    pauses = held(tmp_path / "compare_overview.md")
    result = cli("compare", write_yaml(MINIMAL), "--runs", "1", "--jobs", "1", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert pauses and (tmp_path / "compare_overview.md").read_text().count("mini") >= 1


def test_report_waits_for_the_index_lock_and_gives_up_in_one_line(cli, write_yaml, tmp_path,
                                                                  held, monkeypatch):  # fmt: skip
    assert cli("run", write_yaml(MINIMAL), "--runs", "1", "--jobs", "1",
               "--out", tmp_path).exit_code == 0  # fmt: skip
    pauses = held(tmp_path / "index.md")
    result = cli("report", "--reports", tmp_path)
    assert result.exit_code == 0, result.output
    assert pauses and "[mini](mini/report.md)" in (tmp_path / "index.md").read_text()
    monkeypatch.setattr(outputs, "SHARED_WAIT", 0.0)
    lock = FolderLock(tmp_path / "index.md")
    lock.acquire()  # held for good this time
    try:
        result = cli("report", "--reports", tmp_path)
    finally:
        lock.release()
    assert result.exit_code == 2
    assert f"error: {tmp_path / 'index.md'}: in use by another fpfm process" in result.stderr
