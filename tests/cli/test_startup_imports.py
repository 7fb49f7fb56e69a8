"""What `fpfm` imports, in a fresh interpreter: the command line loads typer and rich alone, so
``fpfm --help`` starts fast; ``fpfm run`` (twice, the second merging into the first's store)
never loads pandas, matplotlib, scikit-fuzzy or scipy, which only the readers (``fpfm report``,
the analysis) and the reference FIS use; ``fpfm --help``, ``validate``, ``schema``, ``scene``
and ``list`` never load numba, each in a fresh interpreter of its own. Checked in sys.modules
and by a finder that names the module whose import first asked for each package; nothing is
timed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml
from conftest import MINIMAL

SCRIPT = r"""
import json, sys, traceback

WATCHED = {"numpy", "numba", "pydantic", "pyarrow", "yaml", "pandas", "scipy", "matplotlib",
           "skfuzzy"}
importer = {}  # package -> the module whose import statement first asked for it


class Watch:
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in WATCHED and top not in importer:
            for frame, _ in traceback.walk_stack(sys._getframe(1)):
                module = frame.f_globals.get("__name__", "")
                if not module.startswith(("importlib", "_frozen_importlib", top)):
                    importer[top] = module
                    break
        return None


sys.meta_path.insert(0, Watch())
loaded = {}


def phase(name, argv=None):
    if argv is not None:
        try:
            fpfm_cli.cli.app.app(argv)
        except SystemExit as exc:
            assert not exc.code, (argv, exc.code)
    loaded[name] = sorted(WATCHED & {m.partition(".")[0] for m in sys.modules})


import fpfm_cli.cli.app

phase("import")
phase("--help", ["--help"])
phase("run --help", ["run", "--help"])
experiment, out = sys.argv[1:3]
phase("run", ["run", experiment, "--out", out])
phase("run again", ["run", experiment, "--seed", "1", "--out", out])
print(json.dumps({"loaded": loaded, "importer": importer}))
"""


def _imports(tmp_path) -> dict:
    experiment = tmp_path / "mini.yaml"
    experiment.write_text(yaml.safe_dump(MINIMAL | {"duration": 1.0, "runs": 1}))
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(experiment), str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert (out / "mini" / "store" / "results.parquet").is_file()  # the run's whole path ran
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_fpfm_help_and_run_import_only_what_they_use(tmp_path):
    found = _imports(tmp_path)
    loaded, importer = found["loaded"], found["importer"]
    assert loaded["import"] == loaded["--help"] == []  # typer and rich only
    assert set(loaded["run --help"]) <= {"pydantic"}  # typer coerces parameters with it
    run = set(loaded["run again"])
    assert {"numpy", "pydantic", "pyarrow", "yaml"} <= run
    assert not run & {"pandas", "matplotlib", "skfuzzy"}, importer
    # numba's first kernel call imports scipy.linalg to probe for BLAS (numba's own import);
    # fpfm never does
    assert "scipy" not in run or importer["scipy"].startswith("numba"), importer


NO_NUMBA = [
    ["--help"],
    ["validate", "narrow_passage"],
    ["schema"],
    ["scene", "narrow_passage", "--out", "scene.png"],
    ["list"],
]


@pytest.mark.parametrize("argv", NO_NUMBA, ids=" ".join)
def test_commands_that_run_nothing_never_import_numba(argv, tmp_path):
    code = (
        "import sys\n"
        "from fpfm_cli.cli.app import app\n"
        "try:\n"
        "    app(sys.argv[1:])\n"
        "except SystemExit as exc:\n"
        "    assert not exc.code, exc.code\n"
        "print(sorted({m.partition('.')[0] for m in sys.modules} & {'numba', 'llvmlite'}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


INTERPRETED = r"""
import sys
import numpy as np
from fpfm_cli.experiment.catalog import bundled
from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.experiment.scene import obstacle_shapes
from fpfm_cli.runtime.kernels import interpreted
from fpfm_cli.sim.geometry import distance_to_shapes

points = np.random.default_rng(0).uniform(-1.0, 7.0, (200, 2))
worlds = [load_experiment(path).world for path in bundled().values()]
shapes = [obstacle_shapes(ob) for world in worlds for ob in world.obstacles]
with interpreted():
    python = [distance_to_shapes(points, s) for s in shapes]
assert "numba" not in sys.modules
compiled = [distance_to_shapes(points, s) for s in shapes]
assert "numba" in sys.modules
print(len(shapes), all(a.tobytes() == b.tobytes() for a, b in zip(python, compiled)))
"""


def test_validate_s_distances_run_as_python_are_the_compiled_kernel_s_bits():
    """``kernels.interpreted`` (validate's start checks without numba) against the compiled
    kernel, on every bundled obstacle."""
    done = subprocess.run([sys.executable, "-c", INTERPRETED], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    count, same = done.stdout.split()
    assert int(count) >= 4 and same == "True"


def test_the_help_texts_name_every_built_in_controller():
    from fpfm_cli.cli.common import CONTROLLER_CHOICES
    from fpfm_cli.experiment.controllers import CHOICES

    assert CONTROLLER_CHOICES == CHOICES
