"""IR-SIM and irsim-x as whole processes on the world of ``vs_irsim.py``: the study anchors.

Run from the repository root (``bench/sweep.py`` uses it; alone it prints the anchors)::

    python bench/anchors.py                 # 3,000 steps each
    python bench/anchors.py --steps 600

IR-SIM (``ir-sim``) and irsim-x (IR-SIM with C++ LiDAR, collision and kinematics) install the
same ``irsim`` module, so each gets its own venv at the repository root, created on first use:
``.venv-irsim`` and ``.venv-irsimx`` (``python -m venv`` + ``pip install``). The world is
``vs_irsim.py``'s: the narrow passage's two walls and 9 posts (11 obstacles), 3 TurtleBot3
Burgers with a 360-beam LDS-01 LiDAR each. One process per anchor (``irsim_anchor.py``)
loads it and steps it ``--steps`` times with zero commands (kinematics, collision check, the
3 LiDARs; no controller, no plotting). Its whole-process rate is steps / the process's wall
time, interpreter start to exit: what a study of such runs gets per core.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
ANCHORS = {"irsim-x": (".venv-irsimx", "irsim-x"), "IR-SIM": (".venv-irsim", "ir-sim")}


@dataclass
class Anchor:
    """One anchor process's numbers."""

    name: str
    package: str
    steps: int
    wall_s: float  # interpreter start to exit
    setup_s: float  # interpreter start to a ready environment
    loop_steps_per_s: float

    @property
    def whole_process(self) -> float:
        """steps/s of the whole process."""
        return self.steps / self.wall_s


def venv_python(name: str) -> Path:
    """The anchor's venv python, the venv created (and its package installed) if missing."""
    folder, package = ANCHORS[name]
    python = ROOT / folder / "bin" / "python"
    if not python.exists():
        print(f"creating {folder} ({package}) ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(ROOT / folder)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", package, "pyyaml"], check=True)
    return python


def write_world(directory: Path) -> Path:
    """The anchors' world file (``vs_irsim.irsim_world`` at the nominal start poses)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from vs_irsim import irsim_world, nominal_poses

    path = directory / "anchor_world.yaml"
    path.write_text(yaml.safe_dump(irsim_world(nominal_poses()), sort_keys=False), "utf-8")
    return path


def measure(name: str, world: Path, steps: int) -> Anchor:
    """One whole anchor process of ``steps`` steps."""
    python = venv_python(name)
    script = Path(__file__).parent / "irsim_anchor.py"
    begin = time.perf_counter()
    done = subprocess.run(
        [str(python), str(script), str(world), str(steps)],
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - begin
    out = json.loads(done.stdout.strip().splitlines()[-1])
    return Anchor(name, out["package"], steps, wall, out["setup_s"], out["loop_steps_per_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        world = write_world(Path(tmp))
        for name in ANCHORS:
            a = measure(name, world, args.steps)
            print(
                f"{a.package}: {a.steps} steps, whole process {a.wall_s:.2f} s "
                f"({a.whole_process:,.0f} steps/s; start-up {a.setup_s:.2f} s), "
                f"loop {a.loop_steps_per_s:,.0f} steps/s"
            )


if __name__ == "__main__":
    main()
