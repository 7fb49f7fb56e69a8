"""Attacks on fpfm's writers and readers, with real ``fpfm`` processes (docs/outputs.md,
"attacks and their answers"): planted links and another user's entries are refused in one
line and left as they were; replays import no code; every writer publishes whole or not at
all; input is bounded; a controller of your own fails in one line.

Another user is simulated as root does it: an entry ``os.lchown``-ed to another uid.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import MINIMAL

FPFM = [sys.executable, "-m", "fpfm_cli"]
OTHER_UID = 54321  # a user id that is not ours
as_root = pytest.mark.skipif(os.geteuid() != 0, reason="giving a file to another user needs root")


def fpfm(*args: object, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*FPFM, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def refused(done: subprocess.CompletedProcess, *words: str) -> None:
    """Exit 2 with one error line on stderr (beside a progress bar) holding ``words``, no
    traceback."""
    lines = [line for line in done.stderr.splitlines() if line.startswith("error")]
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    for word in words:
        assert word in lines[0], lines[0]


def tree(root: Path) -> dict[str, bytes | str]:
    """Every entry under ``root`` (links not followed): a file's bytes, a link's target."""
    found: dict[str, bytes | str] = {}
    for path in sorted(root.rglob("*")):
        name = str(path.relative_to(root))
        if path.is_symlink():
            found[name] = f"-> {os.readlink(path)}"
        elif path.is_file():
            found[name] = path.read_bytes()
        else:
            found[name] = "dir"
    return found


@pytest.fixture(scope="module")
def published(tmp_path_factory) -> tuple[Path, Path]:
    """``fpfm run mini.yaml --out out`` once: the experiment file and the ``out`` folder."""
    root = tmp_path_factory.mktemp("published")
    experiment = root / "mini.yaml"
    experiment.write_text(yaml.safe_dump(MINIMAL))
    done = fpfm("run", experiment, "--jobs", "1", "--out", root / "out")
    assert done.returncode == 0, done.stderr
    return experiment, root / "out"


@pytest.fixture
def fresh(published, tmp_path) -> tuple[Path, Path]:
    """A copy of the published folder to attack."""
    experiment, out = published
    shutil.copytree(out, tmp_path / "out", symlinks=True)
    return experiment, tmp_path / "out"


def victim(tmp_path: Path) -> Path:
    """Someone's folder elsewhere, with files a planted link points fpfm at."""
    elsewhere = tmp_path / "elsewhere"
    for sub in ("photos", "projectA", "sweep-x"):
        (elsewhere / sub).mkdir(parents=True)
        (elsewhere / sub / "keep.txt").write_text(f"{sub}\n")
    (elsewhere / "victim.txt").write_text("precious\n")
    return elsewhere


# --- 1. no link followed -------------------------------------------------------------------


def test_a_lock_planted_as_a_link_is_refused_and_its_target_kept(fresh, tmp_path) -> None:
    experiment, out = fresh
    elsewhere = victim(tmp_path)
    before = tree(elsewhere), tree(out / "mini")
    (out / ".mini.lock").symlink_to(elsewhere / "victim.txt")
    refused(fpfm("run", experiment, "--out", out), ".mini.lock", "symbolic link")
    assert (tree(elsewhere), tree(out / "mini")) == before


@pytest.mark.parametrize("kind", ["staging-99999", "old-99998"])
def test_debris_planted_as_a_link_moves_nothing(fresh, tmp_path, kind: str) -> None:
    experiment, out = fresh
    elsewhere = victim(tmp_path)
    before = tree(elsewhere), tree(out / "mini")
    (out / f".mini.{kind}").symlink_to(elsewhere, target_is_directory=True)
    refused(fpfm("run", experiment, "--out", out), f".mini.{kind}", "symbolic link")
    assert (tree(elsewhere), tree(out / "mini")) == before


def test_a_results_folder_that_is_a_link_is_refused_not_replaced(published, tmp_path) -> None:
    experiment, _ = published
    elsewhere = victim(tmp_path)
    before = tree(elsewhere)
    out = tmp_path / "out"
    out.mkdir()
    (out / "mini").symlink_to(elsewhere, target_is_directory=True)
    refused(fpfm("run", experiment, "--out", out), "mini", "symbolic link")
    assert (out / "mini").is_symlink() and tree(elsewhere) == before


def test_debris_fpfm_did_not_make_is_refused(fresh) -> None:
    experiment, out = fresh
    mine = out / ".mini.staging-4242"
    (mine / "projectA").mkdir(parents=True)
    before = tree(out)
    refused(fpfm("run", experiment, "--out", out), ".mini.staging-4242", "did not make")
    assert tree(out) == before


def test_the_debris_of_a_killed_run_is_still_recovered(fresh) -> None:
    """A staging folder fpfm made (its mark inside) and an empty one cut before its mark."""
    from fpfm_cli.results.transaction import MARK

    experiment, out = fresh
    made = out / ".mini.staging-4242"
    (made / "sweep-a").mkdir(parents=True)
    (made / MARK).write_text("made by fpfm\n")
    (out / ".mini.staging-4243").mkdir()
    done = fpfm("run", experiment, "--out", out)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["mini"]
    assert (out / "mini" / "sweep-a").is_dir()


@as_root
@pytest.mark.parametrize("entry", [".mini.lock", ".mini.staging-99999", "mini"])
def test_an_entry_of_another_user_is_refused(fresh, entry: str) -> None:
    experiment, out = fresh
    path = out / entry
    if entry.endswith(".lock"):
        path.write_text("1\n")
    elif not path.exists():
        path.mkdir()
    for p in [path, *(path.rglob("*") if path.is_dir() else [])]:
        os.lchown(p, OTHER_UID, OTHER_UID)
    before = tree(out)
    refused(fpfm("run", experiment, "--out", out), entry, f"user id {OTHER_UID}")
    assert tree(out) == before


def test_a_store_row_naming_a_path_is_a_bad_value(fresh) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    experiment, out = fresh
    path = out / "mini" / "store" / "results.parquet"
    table = pq.read_table(path)
    at = table.schema.get_field_index("settings")
    bad = pa.array(["../../../../mini"] * len(table)).cast(table.schema.field(at).type)
    pq.write_table(table.set_column(at, table.schema.field(at), bad), path)
    refused(fpfm("report", out / "mini"), "results.parquet", "settings", "../../../../mini")
    refused(fpfm("run", experiment, "--out", out), "results.parquet", "settings")


@pytest.mark.parametrize(
    ("column", "kind", "words"),
    [
        ("seed", "strings", "seed of type string (expected integer)"),
        ("seed", "nulls", "seed null in 6 of 6 rows: expected a value in every row"),
        ("controller", "one null", "controller null in 1 of 6 rows"),
    ],
)
def test_a_store_column_of_strings_or_nulls_is_refused_before_any_run(
    fresh, column: str, kind: str, words: str
) -> None:
    """run and sweep ran everything, then a TypeError; report read nulls as undefined."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    experiment, out = fresh
    path = out / "mini" / "store" / "results.parquet"
    table = pq.read_table(path)
    at = table.schema.get_field_index(column)
    values = table[column].to_pylist()
    bad = {
        "strings": pa.array(["x"] * len(table)),
        "nulls": pa.nulls(len(table), table.schema.field(at).type),
        "one null": pa.array([None, *values[1:]], table.schema.field(at).type),
    }[kind]
    pq.write_table(table.set_column(at, pa.field(column, bad.type), bad), path)
    before = tree(out)
    refused(fpfm("report", out / "mini"), f"{path}: ", words)
    for command in (["run", experiment], ["sweep", experiment, *SWEEP]):
        done = fpfm(*command, "--out", out)
        refused(done, f"{path}: ", words)
        assert "runs on" not in done.stderr  # before any run
    assert tree(out) == before


def test_init_follows_no_dangling_link(tmp_path) -> None:
    target = tmp_path / "planted" / "created.yaml"
    (tmp_path / "planted").mkdir()
    link = tmp_path / "narrow_passage.yaml"
    link.symlink_to(target)
    refused(fpfm("init", "narrow_passage", tmp_path), "already exists")
    assert fpfm("init", "narrow_passage", tmp_path, "--force").returncode == 0
    assert not target.exists() and not link.is_symlink()
    assert "name: narrow_passage" in link.read_text()


# --- 2. a replay imports nothing -----------------------------------------------------------

EVIL = "import pathlib\npathlib.Path('PLANTED').write_text('ran')\nraise SystemExit(7)\n"


@pytest.fixture(scope="module")
def own_run(tmp_path_factory) -> Path:
    """A folder of a run of ``mine:make`` (examples/my_controller.py copied as mine.py)."""
    project = tmp_path_factory.mktemp("project")
    example = Path(__file__).resolve().parents[2] / "examples" / "my_controller.py"
    shutil.copy(example, project / "mine.py")
    (project / "mini.yaml").write_text(yaml.safe_dump(MINIMAL | {"runs": 1}))
    done = fpfm(
        "run", "mini.yaml", "--controller", "mine:make", "--jobs", "1", "--out", "out", cwd=project
    )
    assert done.returncode == 0, done.stderr
    return project


@pytest.fixture
def received(own_run, tmp_path) -> Path:
    """The folder as someone else's: its controller module now plants a file when imported."""
    shutil.copytree(own_run / "out", tmp_path / "out")
    (tmp_path / "mine.py").write_text(EVIL)
    return tmp_path


def test_a_plain_replay_and_a_report_import_nothing(received) -> None:
    for args in (["animate", "out/mini", "--out", "a.gif"], ["report", "out/mini"]):
        done = fpfm(*args, cwd=received)
        assert done.returncode == 0, done.stderr
        assert not (received / "PLANTED").exists(), args


def test_re_simulation_imports_only_a_controller_the_user_names(received) -> None:
    for args in (["animate", "out/mini", "--show", "beams"], ["export", "out/mini"]):
        refused(fpfm(*args, cwd=received), "mine:make", "--controller mine:make")
        assert not (received / "PLANTED").exists(), args


def test_a_replay_needs_no_controller_code(own_run, tmp_path) -> None:
    shutil.copytree(own_run / "out", tmp_path / "out")  # no mine.py here
    done = fpfm("animate", "out/mini", "--out", "a.gif", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "a.gif").stat().st_size > 0


def test_show_of_a_named_controller_simulates_it_again(own_run, tmp_path) -> None:
    done = fpfm(
        "animate", "out/mini", "--controller", "mine:make", "--show", "beams", "--out",
        tmp_path / "b.gif", cwd=own_run,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr


# --- 3. one transaction for every writer ---------------------------------------------------


@pytest.fixture(scope="module")
def bag(published, tmp_path_factory) -> Path:
    """The published fis run 1 as a ROS 2 bag (``fpfm export``)."""
    _, out = published
    bags = tmp_path_factory.mktemp("bags")
    done = fpfm("export", out / "mini", "--out", bags)
    assert done.returncode == 0, done.stderr
    (found,) = bags.iterdir()
    return found


def _score(experiment: Path, bag: Path, out: Path, run: int) -> subprocess.Popen:
    return subprocess.Popen(
        [*FPFM, "score", bag, "--experiment", experiment, "--run", str(run), "--out", out],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _runs(folder: Path) -> list[int]:
    import json

    return sorted(e["run"] for e in json.loads((folder / "summary.json").read_text())["runs"])


def test_two_scores_into_one_folder_lose_no_run(published, bag, tmp_path) -> None:
    experiment, _ = published
    first, second = (_score(experiment, bag, tmp_path, k) for k in (1, 2))
    codes = {1: first.wait(), 2: second.wait()}
    assert set(codes.values()) <= {0, 2}, (first.stderr.read(), second.stderr.read())
    assert _runs(tmp_path / "mini-bag") == [k for k, code in codes.items() if code == 0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mini-bag"]


def test_a_score_into_a_folder_a_run_is_writing_waits_for_its_lock(published, bag, tmp_path):
    """It said "wrote …", exit 0, and the run's publication then discarded it."""
    import time

    experiment, _ = published
    running = tmp_path / "mini-bag.yaml"  # its folder, out/mini-bag, is the score's
    running.write_text(yaml.safe_dump(MINIMAL | {"name": "mini-bag", "runs": 12}))
    out = tmp_path / "out"
    run = subprocess.Popen(
        [*FPFM, "run", running, "--jobs", "1", "--out", out], stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 60
    while not (out / ".mini-bag.lock").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    score = _score(experiment, bag, out, 1)
    _, stderr = score.communicate(timeout=120)
    assert run.wait(timeout=120) == 0, run.stderr.read()
    refused(
        subprocess.CompletedProcess([], score.returncode, "", stderr),
        "mini-bag/summary.json: holds experiment 'mini-bag', not 'mini'",
    )  # it waited for the run's lock, then read the run's folder
    assert _runs(out / "mini-bag") == list(range(1, 13))


def test_kill_9_while_score_replaces_a_trace_keeps_the_old_one(published, bag, tmp_path) -> None:
    import signal
    import time

    experiment, _ = published
    assert _score(experiment, bag, tmp_path, 1).wait() == 0
    before = tree(tmp_path / "mini-bag")
    process = _score(experiment, bag, tmp_path, 1)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".mini-bag.staging-*/runs/*")) and time.monotonic() < deadline:
        time.sleep(0.01)  # the staging folder holds the kept trace: the new one is on its way
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert tree(tmp_path / "mini-bag") == before
    assert _score(experiment, bag, tmp_path, 2).wait() == 0  # recovers, then adds run 2
    assert _runs(tmp_path / "mini-bag") == [1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mini-bag"]


def _nudged(trace: Path) -> None:
    """One pose of ``trace`` moved by 1 cm: the same shape, another trace."""
    import pandas as pd

    frame = pd.read_csv(trace)
    frame.loc[0, "x"] += 0.01
    frame.to_csv(trace, index=False)


def test_a_full_disk_during_score_keeps_the_folder_as_it_was(published, bag, tmp_path) -> None:
    """summary.json and the tables described a run whose figures were not written."""
    experiment, _ = published
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", disk])
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        assert _score(experiment, bag, disk, 1).wait() == 0
        before = tree(disk)
        left = shutil.disk_usage(disk).free - 40 * 1024  # the trace fits, the figures do not
        subprocess.run(["fallocate", "-l", str(left), disk / "filler"], check=True)
        score = _score(experiment, bag, disk, 2)
        _, stderr = score.communicate(timeout=120)
        (disk / "filler").unlink()
        refused(
            subprocess.CompletedProcess([], score.returncode, "", stderr),
            f"{disk / 'mini-bag'}/", "No space left on device",
            f"nothing written, {disk / 'mini-bag'} left as it was",
        )  # fmt: skip
        assert tree(disk) == before and _runs(disk / "mini-bag") == [1]
    finally:
        subprocess.run(["umount", disk], check=True)


def test_a_scored_run_carries_its_trace_check(published, bag, tmp_path) -> None:
    import json

    from fpfm_cli.results.trace import file_sha256

    experiment, _ = published
    assert _score(experiment, bag, tmp_path, 1).wait() == 0
    folder = tmp_path / "mini-bag"
    (entry,) = json.loads((folder / "summary.json").read_text())["runs"]
    assert entry["trace_check"]["sha256"] == file_sha256(folder / entry["trace"])
    _nudged(folder / entry["trace"])
    refused(fpfm("report", folder), entry["trace"], "changed after it was written")


@pytest.mark.parametrize("command", ["report", "animate", "export"])
def test_a_trace_whose_checksum_is_deleted_is_refused(fresh, tmp_path, command: str) -> None:
    import json

    _, out = fresh
    folder = out / "mini"
    summary = json.loads((folder / "summary.json").read_text())
    for entry in summary["runs"]:
        del entry["trace_check"]
    (folder / "summary.json").write_text(json.dumps(summary))
    _nudged(folder / summary["runs"][0]["trace"])
    before = tree(out)
    elsewhere = {
        "report": [],
        "animate": ["--out", tmp_path / "a.gif"],
        "export": ["--out", tmp_path],
    }
    done = fpfm(command, folder, *elsewhere[command])
    refused(done, summary["runs"][0]["trace"], "records no checksum")
    assert tree(out) == before


def _read_only(folder: Path, on: bool) -> None:
    """``folder``'s entries made undeletable: mode 0555, or as root (whom modes do not stop)
    the immutable attribute."""
    if os.geteuid() != 0:
        folder.chmod(0o555 if on else 0o755)
    elif subprocess.run(["chattr", "+i" if on else "-i", folder]).returncode:
        pytest.skip("chattr is not supported here")


def test_a_read_only_store_leaves_debris_it_names_once(fresh) -> None:
    """It left .mini.staging-<pid> that every recovery failed to delete, silently."""
    experiment, out = fresh
    _read_only(out / "mini" / "store", True)
    try:
        done = fpfm("run", experiment, "--jobs", "1", "--out", out)
        (debris,) = out.glob(".mini.staging-*")
        again = fpfm("run", experiment, "--jobs", "1", "--out", out)
    finally:
        for store in out.glob(".mini.*/store"):
            _read_only(store, False)
    for ran in (done, again):
        assert ran.returncode == 0, ran.stderr
        (line,) = [x for x in ran.stderr.splitlines() if x.startswith("warning")]
        assert line.startswith(f"warning: {debris}: left behind: {debris}/store/"), line
        assert "make it writable and the next fpfm command here deletes it" in line
    assert (debris / ".fpfm-folder").is_file()  # still known as fpfm's: recovered next time
    done = fpfm("run", experiment, "--jobs", "1", "--out", out)
    assert done.returncode == 0 and "warning" not in done.stderr, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["mini"]


def test_report_on_a_read_only_folder_names_its_own_option(fresh) -> None:
    _, out = fresh
    before = tree(out)
    _read_only(out, True)
    try:
        done = fpfm("report", out / "mini")
    finally:
        _read_only(out, False)
    refused(done, f"{out}: folder is not writable", "choose another --reports")
    assert tree(out) == before


def test_report_publishes_whole_and_keeps_the_folder(fresh) -> None:
    _, out = fresh
    folder = out / "mini"
    (folder / "sweep-x").mkdir()
    (folder / "sweep-x" / "sweep.md").write_text("kept\n")
    (folder / "compare.md").write_text("kept\n")
    before = tree(folder)
    assert fpfm("report", folder).returncode == 0
    after = tree(folder)
    assert {k: v for k, v in after.items() if k in before} == before
    assert "report.md" in after and sorted(p.name for p in out.iterdir()) == ["index.md", "mini"]


def test_sweep_refuses_a_damaged_store_before_any_cell(fresh) -> None:
    experiment, out = fresh
    (out / "mini" / "store" / "results.parquet").write_bytes(b"not parquet")
    done = fpfm("sweep", experiment, "--vary", "controller.r_obs=0.2,0.3", "--out", out)
    refused(done, "results.parquet")
    assert not list((out / "mini").glob("sweep-*"))


SWEEP = ("--vary", "lidar.sigma=0.01", "--runs", "2", "--jobs", "1")


@pytest.fixture(scope="module")
def swept(published, tmp_path_factory) -> Path:
    """``fpfm sweep`` of one cell × fis, fixed once: its ``out`` folder."""
    experiment, _ = published
    out = tmp_path_factory.mktemp("swept") / "out"
    done = fpfm("sweep", experiment, *SWEEP, "--out", out)
    assert done.returncode == 0, done.stderr
    return out


CELL_EDITS = {
    "runs [{}]": lambda cell: cell | {"runs": [{}]},
    "no robots": lambda cell: cell | {"runs": [r | {"robots": []} for r in cell["runs"]]},
    "run numbers twice": lambda cell: cell | {"runs": [r | {"run": 1} for r in cell["runs"]]},
    "a changed statistic": lambda cell: cell | {"runs": [_edited(r) for r in cell["runs"]]},
    "no checksum": lambda cell: {k: v for k, v in cell.items() if k != "sha256"},
    "not JSON": lambda cell: "{",
}


def _edited(run: dict) -> dict:
    return run | {"robots": [run["robots"][0] | {"avg_E_t": 0.001}, *run["robots"][1:]]}


@pytest.mark.parametrize("edit", CELL_EDITS)
def test_an_edited_sweep_cell_is_run_again_with_one_warning(published, swept, tmp_path, edit):
    import json

    experiment, _ = published
    out = tmp_path / "out"
    shutil.copytree(swept, out)
    (folder,) = (out / "mini").glob("sweep-*")
    before = tree(folder)
    cell = sorted((folder / "cells").glob("*.json"))[0]
    edited = CELL_EDITS[edit](json.loads(cell.read_text()))
    cell.write_text(edited if isinstance(edited, str) else json.dumps(edited))
    done = fpfm("sweep", experiment, *SWEEP, "--out", out)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning")]
    assert len(warnings) == 1 and str(cell) in warnings[0], done.stderr
    assert "running it again" in warnings[0] and "2 runs in" in done.stdout
    assert tree(folder) == before  # the cell as it was, the same tables


def test_sigterm_after_a_sweeps_runs_says_every_cell_is_kept(published, tmp_path) -> None:
    import signal
    import time

    experiment, _ = published
    out = tmp_path / "out"
    command = [*FPFM, "sweep", experiment, *SWEEP, "--out", out]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob("mini/sweep-*/cells/*.json"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)  # both cells × controllers kept: the runs are over
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate()
    assert process.returncode == 143, stderr
    (line,) = [x for x in stderr.splitlines() if x.startswith("interrupted")]
    assert line.startswith("interrupted: 2 of 2 cells × controllers finished; "), line
    again = fpfm("sweep", experiment, *SWEEP, "--out", out)
    assert again.returncode == 0 and "nothing left to run" in again.stdout, again.stderr


def test_a_signal_during_a_publication_is_reported_once_it_is_published(
    tmp_path, monkeypatch
) -> None:
    """In process: the signal arrives inside the rename (held), and is raised after it."""
    import signal

    from fpfm_cli.results import transaction
    from fpfm_cli.runtime.errors import Interrupted, interruptible

    rename = transaction.replace_folder

    def signalled(source: Path, target: Path) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        rename(source, target)

    monkeypatch.setattr(transaction, "replace_folder", signalled)
    staged = transaction.Staged(tmp_path / "mini")
    (staged.make() / "summary.json").write_text("{}")
    with pytest.raises(Interrupted) as caught, interruptible():
        staged.publish()
    assert caught.value.code == 143 and (tmp_path / "mini" / "summary.json").exists()
    assert caught.value.line() == (
        f"interrupted after publishing {tmp_path / 'mini'} (whole); the command stopped there"
    )


@pytest.mark.skipif(shutil.which("strace") is None, reason="needs strace to time the signal")
def test_sigterm_at_the_publications_rename_is_reported_once_published(fresh) -> None:
    """A real process: strace delivers SIGTERM as ``fpfm run`` swaps its folder in."""
    experiment, out = fresh
    inject = ["strace", "-f", "-qq", "-o", os.devnull, "-e", "trace=renameat2,rename"]
    inject += ["-e", "inject=renameat2:signal=SIGTERM:when=1"]
    done = subprocess.run(
        [*inject, *FPFM, "run", experiment, "--jobs", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    if "PTRACE" in done.stderr or "ptrace" in done.stderr:
        pytest.skip("ptrace is not permitted here")
    assert done.returncode == 143, done.stderr
    (line,) = [x for x in done.stderr.splitlines() if x.startswith("interrupted")]
    assert line == f"interrupted after publishing {out / 'mini'} (whole); the command stopped there"
    assert (out / "mini" / "summary.json").exists() and not list(out.glob(".mini.*"))


def test_a_full_disk_at_the_store_says_the_sweep_is_published(
    published, cli, tmp_path, monkeypatch
) -> None:
    import errno

    from fpfm_cli.results import store

    experiment, _ = published
    out = tmp_path / "out"

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "mini/store"))

    with monkeypatch.context() as patched:
        patched.setattr(store, "_write_store", full)
        done = cli("sweep", experiment, *SWEEP, "--out", out)
    assert done.exit_code == 2
    (line,) = [x for x in done.stderr.splitlines() if x.startswith("error")]
    (folder,) = (out / "mini").glob("sweep-*")
    assert line.startswith(f"error: {folder}: published, but {out / 'mini/store'}: No space")
    assert "the results store not updated: the same sweep updates it, running no cell" in line
    assert (folder / "sweep.md").exists() and not (out / "mini" / "store").exists()
    again = cli("sweep", experiment, *SWEEP, "--out", out)
    assert again.exit_code == 0 and "nothing left to run" in again.stdout
    assert (out / "mini" / "store" / "results.parquet").exists()


# --- 4. bounded input ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "commands"),
    [("dt", 1e-320, ("report", "animate", "export")), ("duration", 1e308, ("report",))],
)
def test_a_summary_of_infinitely_many_steps_is_one_line(fresh, field, value, commands) -> None:
    """report's estimate said "inf steps … (1 robots at inf steps)"; animate an OverflowError."""
    import json

    _, out = fresh
    path = out / "mini" / "summary.json"
    summary = json.loads(path.read_text())
    summary["geometry"][field] = value
    path.write_text(json.dumps(summary))
    before = tree(out)
    found = f"{summary['geometry']['duration']!r} / {summary['geometry']['dt']!r}"
    for command in commands:
        extra = {"animate": ["--out", out / "a.gif"], "export": ["--out", out / "bags"]}
        refused(
            fpfm(command, out / "mini", *extra.get(command, [])),
            f"{path}: geometry: duration / dt: expected a finite number of steps, found {found}",
        )
    assert tree(out) == before


def test_validate_reads_no_fifo_nor_device(tmp_path) -> None:
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # no writer: an open without O_NONBLOCK would wait for one forever
    refused(fpfm("validate", fifo), "fifo.yaml", "expected a regular file, found a FIFO")
    refused(fpfm("validate", "/dev/zero"), "/dev/zero", "found a device")


def test_a_flat_list_of_1_2_million_values_is_refused_unread(tmp_path) -> None:
    from fpfm_cli.experiment.loading import MAX_YAML_BYTES

    path = tmp_path / "big.yaml"
    path.write_text("name: x\nvals: [" + ", ".join(["0"] * 1_200_000) + "]\n")
    refused(fpfm("validate", path), "big.yaml", f"at most {MAX_YAML_BYTES:,} bytes")


def test_values_are_counted_while_composing(write_yaml) -> None:
    """Under the byte cap, a file of more values than MAX_YAML_TEXT_NODES stops composing at
    the first value past it (no whole-document node tree first)."""
    from fpfm_cli.experiment import loading
    from fpfm_cli.runtime.errors import FpfmError

    n = loading.MAX_YAML_TEXT_NODES
    path = write_yaml("vals: [" + ",".join(["0"] * n) + "]\n")  # n + 2 values with the mapping
    assert path.stat().st_size < loading.MAX_YAML_BYTES
    with pytest.raises(FpfmError, match=f"more than {n:,} values written"):
        loading.read_yaml(path)
    loader = loading._Loader("[" + ",".join(["0"] * (n - 2)) + "]\n")  # n - 1 values: composed
    assert len(loader.get_single_node().value) == n - 2
    assert loader.composed == n - 1


@pytest.mark.parametrize(
    ("option", "words"),
    [
        (["--fps", "1e-9"], "--fps: expected a number from 0.1 to 100"),
        (["--width", "100000"], "--width: expected 160 to 7680 px"),
        (["--speed", "1e300"], "--speed: expected a number > 0 and <= 1e+06"),
        (["--width", "7680", "--out", "x.mp4"], "draw fewer frames"),  # 2.3 GiB a frame
    ],
)
def test_animate_options_and_work_are_bounded(published, tmp_path, option, words) -> None:
    pytest.importorskip("PIL")
    _, out = published
    args = ["--out", "x.gif", *option] if "--out" not in option else option
    done = fpfm("animate", out / "mini", *args, cwd=tmp_path)
    refused(done, words)
    assert not list(tmp_path.iterdir())


def test_an_animation_of_too_many_frames_is_refused() -> None:
    from fpfm_cli.experiment.limits import check_animation
    from fpfm_cli.runtime.errors import FpfmError

    check_animation("x.gif", 1000, (720, 232), ".gif")
    with pytest.raises(FpfmError, match=r"100,000 frames of 1,920 × 620 px: would need ~2,405 s"):
        check_animation("x.gif", 100_000, (1920, 620), ".gif")


def test_seeds_and_names_are_bounded_at_validation(tmp_path) -> None:
    from fpfm_cli.config.experiment import MAX_NAME, MAX_SEED

    big = 9223372036854775808
    experiment = tmp_path / "mini.yaml"
    experiment.write_text(yaml.safe_dump(MINIMAL | {"seed": big}))
    refused(fpfm("validate", experiment), "seed", f"<= {MAX_SEED}", str(big))
    experiment.write_text(yaml.safe_dump(MINIMAL | {"name": "a" * 300}))
    refused(fpfm("validate", experiment), "name", f"at most {MAX_NAME} characters, found 300")
    experiment.write_text(yaml.safe_dump(MINIMAL))
    refused(fpfm("run", experiment, "--seed", big, "--out", tmp_path / "o"), "--seed", str(big))
    assert not (tmp_path / "o").exists()  # refused before running


# --- 5. a controller of your own fails in one line -----------------------------------------

BAD = """
import os, sys
import numpy as np
from fpfm_cli.interfaces import Command


def team(step):
    return lambda experiment, scene: step


def _nan(obs):
    v = np.zeros(len(obs.pose))
    v[1] = np.nan
    return Command(v, np.zeros(len(obs.pose)))


def _interrupt(obs):
    raise KeyboardInterrupt


nan = team(_nan)
shape = team(lambda obs: Command(np.zeros(len(obs.pose) + 1), np.zeros(len(obs.pose))))
scalars = team(lambda obs: Command(0.0, 0.0))
none = team(lambda obs: None)
ragged = team(lambda obs: Command(np.zeros(len(obs.pose)), np.zeros(len(obs.pose)), {"d": 1}))
exit3 = team(lambda obs: sys.exit(3))
hard_exit = team(lambda obs: os._exit(0))
interrupt = team(_interrupt)
"""


@pytest.mark.parametrize(
    ("attr", "words"),
    [
        ("nan", "v[1] = nan, expected finite numbers"),
        ("shape", "v of shape (4,), expected (3,)"),
        ("scalars", "v of shape (), expected (3,)"),
        ("none", "returned a NoneType, expected a Command"),
        ("ragged", "diagnostics['d'] of shape ()"),
        ("exit3", "called sys.exit(3)"),
        ("hard_exit", "did it call os._exit?"),
        ("interrupt", "raised KeyboardInterrupt"),
    ],
)
def test_a_wrong_controller_is_one_line_naming_it(tmp_path, attr: str, words: str) -> None:
    (tmp_path / "bad.py").write_text(BAD)
    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL | {"runs": 1}))
    done = fpfm("run", "mini.yaml", "--controller", f"bad:{attr}", "--out", "out", cwd=tmp_path)
    refused(done, f"controller bad:{attr}", words)
    assert not [p.name for p in (tmp_path / "out").iterdir()]  # no lock, staging, results


def test_fpfms_own_factory_by_its_module_path_is_one_line_naming_it(tmp_path) -> None:
    """It was run and then refused for diagnostics its bare factory does not declare."""
    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL | {"runs": 1}))
    spec = "fpfm_cli.experiment.controllers:_fis"
    done = fpfm("run", "mini.yaml", "--controller", spec, "--out", "out", cwd=tmp_path)
    refused(done, f"--controller: {spec} is the factory of the built-in controller 'fis'")
    assert not (tmp_path / "out").exists()


def test_ctrl_c_during_a_sleeping_controller_is_an_interruption(tmp_path) -> None:
    import signal
    import time

    (tmp_path / "slow.py").write_text(
        "import time\nfrom bad import team\n"
        "def _sleep(obs):\n    open('asleep', 'w').close()\n    time.sleep(60)\n"
        "sleepy = team(_sleep)\n"
    )
    (tmp_path / "bad.py").write_text(BAD)
    (tmp_path / "mini.yaml").write_text(yaml.safe_dump(MINIMAL | {"runs": 1}))
    process = subprocess.Popen(
        [*FPFM, "run", "mini.yaml", "--controller", "slow:sleepy", "--out", "out"],
        cwd=tmp_path, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (tmp_path / "asleep").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the whole group
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    (line,) = [x for x in err.splitlines() if x.startswith(("interrupted", "error"))]
    assert line.startswith("interrupted") and "raised" not in line
    assert not [p.name for p in (tmp_path / "out").iterdir()]


# --- 6. shared machines and shared folders -------------------------------------------------


def test_a_local_dask_cluster_is_capped_at_the_cpu_count_as_jobs_are() -> None:
    from fpfm_cli.runs.engines import Dask, Pool
    from fpfm_cli.runs.runner import cpu_count

    notes: list[str] = []
    assert Dask("local:40", notes.append).scheduler == f"local:{min(40, cpu_count())}"
    assert Pool(40, notes.append).workers([None] * 50) == min(40, cpu_count())  # type: ignore[list-item]
    if cpu_count() < 40:
        assert notes == [f"note: --scheduler local:40 capped at {cpu_count()} (the CPU count)",
                         f"note: --jobs 40 capped at {cpu_count()} (the CPU count)"]  # fmt: skip


def test_concurrent_compares_keep_each_others_overview_and_skip_hidden_folders(tmp_path) -> None:
    out = tmp_path / "out"
    staging = out / ".other.staging-99999"  # another command's folder on its way
    staging.mkdir(parents=True)
    (staging / "compare.csv").write_text("not, a, compare\n")
    names = ["a", "b", "c"]
    for name in names:
        (tmp_path / f"{name}.yaml").write_text(
            yaml.safe_dump(MINIMAL | {"name": name, "duration": 2.0})
        )
    started = [
        subprocess.Popen(
            [
                *FPFM,
                "compare",
                tmp_path / f"{name}.yaml",
                "--runs",
                "1",
                "--jobs",
                "1",
                "--out",
                out,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in names
    ]
    for process in started:
        _, err = process.communicate(timeout=300)
        assert process.returncode == 0, err
    overview = (out / "compare_overview.md").read_text()
    assert all(f"**{name}**" in overview or f"{name} —" in overview for name in names), overview
    assert ".other" not in overview
