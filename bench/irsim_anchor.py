"""One IR-SIM or irsim-x process: load a world file, step it with zero commands, report.

Run by ``bench/anchors.py`` with the python of ``.venv-irsim`` or ``.venv-irsimx`` (the two
packages install the same ``irsim`` module, so each lives in its own venv); it imports no
fpfm. Usage: ``python irsim_anchor.py WORLD.yaml STEPS``. Prints one JSON line: the package,
the seconds from interpreter start to a ready environment, and the loop's steps/s.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import time
from importlib import metadata


def main() -> None:
    world, steps = sys.argv[1], int(sys.argv[2])
    begin = time.perf_counter()
    # IR-SIM tries interactive matplotlib backends at import and prints each failure.
    with contextlib.redirect_stdout(io.StringIO()):
        import irsim

        try:
            env = irsim.make(world, headless=True, log_level="ERROR")  # IR-SIM
        except TypeError:  # irsim-x has no headless flag
            env = irsim.make(world, display=False, disable_all_plot=True, log_level="ERROR")
    ready = time.perf_counter()
    zero = [[0.0, 0.0]] * len(env.robot_list)
    ids = list(range(len(env.robot_list)))
    for _ in range(steps):
        env.step(zero, action_id=ids)
    loop = time.perf_counter() - ready
    packages = [d.metadata["Name"] for d in metadata.distributions()]
    name = "irsim-x" if "irsim-x" in packages else "ir-sim"
    print(
        json.dumps(
            {
                "package": f"{name} {metadata.version(name)}",
                "setup_s": ready - begin,
                "loop_steps_per_s": steps / loop,
            }
        )
    )


if __name__ == "__main__":
    main()
