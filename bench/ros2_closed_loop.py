"""`fpfm ros2 sim` + `fpfm ros2 control` against `fpfm run`: the largest difference per statistic.

Runs, in a scratch folder, run 1 of the experiment in process (`fpfm run --runs 1`), then the
same run over DDS as two processes (`fpfm ros2 sim --lockstep` and `fpfm ros2 control`), then
with `--realtime`, and prints per statistic the in-process values (one per robot) and each ROS 2
mode's largest difference, then each mode's command latency (summary.json ``ros2.latency``).
DDS stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a domain of its
own. Needs `pip install '.[ros2]'`. docs/ros.md quotes its output.

    python bench/ros2_closed_loop.py [narrow_passage] [--modes lockstep,realtime]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

STATISTICS = (
    "max_E_t", "avg_E_t", "accuracy_t", "min_E_f", "max_E_f", "avg_E_f", "accuracy_f",
    "min_clearance", "min_robot_distance", "stuck_time", "longest_stuck",
    "omega_reversals_per_s", "reversals_near_per_m", "turning_near_per_m", "arrival_time",
)  # fmt: skip
SAME = ("collision_steps", "collided", "success")


BOUND = 900  # [s] the longest one process may take (a first run compiles the kernels)


def fpfm(*args: str, env: dict[str, str], cwd: Path, log: str) -> subprocess.Popen:
    """``python -m fpfm_cli ARGS`` in ``cwd``, its output in ``cwd/log`` (never a full pipe)."""
    with open(cwd / log, "w") as out:
        return subprocess.Popen([sys.executable, "-m", "fpfm_cli", *args], cwd=cwd, env=env,
                                stdout=out, stderr=subprocess.STDOUT)  # fmt: skip


def ended(proc: subprocess.Popen, what: str, cwd: Path, log: str) -> None:
    """Wait for ``proc`` (at most :data:`BOUND` s); exit naming ``what`` and its log on failure."""
    try:
        code = proc.wait(timeout=BOUND)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = None
    if code != 0:
        sys.exit(f"{what} failed ({code}): {(cwd / log).read_text()[-2000:]}")


def cell(value: object) -> str:
    return "—" if value is None else f"{value:.4g}"


def robots(folder: Path) -> tuple[list[dict], dict]:
    (summary,) = [json.loads(p.read_text()) for p in folder.glob("*/summary.json")]
    return summary["runs"][0]["robots"], summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", nargs="?", default="narrow_passage")
    parser.add_argument("--modes", default="lockstep,realtime")
    args = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 101)
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        run = fpfm("run", args.experiment, "--runs", "1", "--jobs", "1", "--out", "alone",
                   env=env, cwd=root, log="run.log")  # fmt: skip
        ended(run, "fpfm run", root, "run.log")
        alone, _ = robots(root / "alone")
        found = {}
        for mode in args.modes.split(","):
            sim = fpfm("ros2", "sim", args.experiment, f"--{mode}", "--out", mode, env=env,
                       cwd=root, log=f"sim-{mode}.log")  # fmt: skip
            control = fpfm("ros2", "control", args.experiment, env=env, cwd=root,
                           log=f"control-{mode}.log")  # fmt: skip
            try:
                ended(sim, f"ros2 sim --{mode}", root, f"sim-{mode}.log")
            finally:
                if control.poll() is None:
                    control.terminate()
                    control.wait(timeout=BOUND)
            found[mode] = robots(root / mode)
    modes = list(found)
    print(f"| statistic | in-process (R1, R2, R3) | {' | '.join(modes)} |")
    print("|---|---|" + "---|" * len(modes))
    for key in STATISTICS:
        if all(r.get(key) is None for r in alone):
            continue
        values = ", ".join(cell(r.get(key)) for r in alone)
        diffs = []
        for mode in modes:
            ros, _ = found[mode]
            pairs = [(a[key], b[key]) for a, b in zip(alone, ros, strict=True)
                     if a.get(key) is not None and b.get(key) is not None]  # fmt: skip
            diffs.append(f"{max(abs(a - b) for a, b in pairs):.2g}" if pairs else "—")
        print(f"| {key} | {values} | {' | '.join(diffs)} |")
    for key in SAME:
        cells = ["the same" if [r[key] for r in found[m][0]] == [r[key] for r in alone]
                 else "differs" for m in modes]  # fmt: skip
        print(f"| {key} | {', '.join(str(r[key]) for r in alone)} | {' | '.join(cells)} |")
    for mode in modes:
        record = found[mode][1]["runs"][0].get("ros2", {})
        print(f"{mode} (served as {record.get('mode')}): command latency {record.get('latency')}")


if __name__ == "__main__":
    main()
