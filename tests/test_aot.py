"""Kernels compiled ahead of time (runtime/kernels.py) against numba's JIT of the same source.

The two must give byte-identical traces (the JIT is the second implementation), refuse what
the other refuses, and the compiled module must be built once, under a lock, or not at all
(then the JIT, with one line in ``fpfm --version``).
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from fpfm_cli import control, sim
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.runtime import kernels

for _package in (sim, control):  # every kernel declared, as the build sees them
    for _info in pkgutil.iter_modules(_package.__path__, f"{_package.__name__}."):
        importlib.import_module(_info.name)

BY_NAME = {func.__name__: (symbol, signature, func) for symbol, signature, func in kernels.KERNELS}


def _python(code: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=os.environ | env
    )


@pytest.fixture(scope="module")
def compiled():
    """The compiled module of this tree (built here if the session has not)."""
    path = kernels.module_path()
    if not path.exists():
        kernels.build(path)
    return kernels._load(path)


def _aot(name: str, compiled):
    """Kernel ``name`` from the compiled module, as the decorator hands it out."""
    symbol, signature, func = BY_NAME[name]
    return kernels._checked(getattr(compiled, symbol), func, signature)


_JIT_CALLS = """
import pickle, sys
import fpfm_cli.runtime.kernels as kernels
calls = pickle.load(sys.stdin.buffer)
for module, *_ in calls:
    __import__(module)
assert kernels.state.module() is None
found = {f.__name__: sys.modules[f.__module__] for _, _, f in kernels.KERNELS}
out = []
for module, name, args, keywords in calls:
    try:
        out.append(("ok", getattr(found[name], name)(*args, **keywords)))
    except Exception as exc:
        out.append((type(exc).__name__, str(exc)))
pickle.dump(out, sys.stdout.buffer)
"""


def _in_jit(calls: list[tuple[str, tuple, dict]]) -> list[tuple]:
    """Each (kernel, args, keywords) called in a process whose kernels are numba's JIT: its
    result ("ok", value) or its exception (type name, message)."""
    import pickle

    payload = [(BY_NAME[n][2].__module__, n, a, k) for n, a, k in calls]
    done = subprocess.run(
        [sys.executable, "-c", _JIT_CALLS],
        input=pickle.dumps(payload),
        capture_output=True,
        env=os.environ | {"FPFM_KERNELS": "jit"},
    )
    assert done.returncode == 0, done.stderr.decode()
    return pickle.loads(done.stdout)


def test_signatures_read_as_numba_reads_them() -> None:
    from numba.core import sigutils

    assert len(BY_NAME) == len(kernels.KERNELS) >= 20  # one symbol each
    for name, (_, signature, func) in BY_NAME.items():
        types = sigutils.normalize_signature(signature)[0]
        assert len(types) == func.__code__.co_argcount, name
        numba_arrays = [
            (k, np.dtype(str(t.dtype)), t.ndim) for k, t in enumerate(types) if hasattr(t, "ndim")
        ]
        assert kernels._array_args(signature) == numba_arrays, name


def test_traces_are_byte_identical_with_jit_and_aot(tmp_path: Path) -> None:
    """Three narrow-passage runs of 20 s advanced together, in each mode, in fresh processes."""
    data = yaml.safe_load(resolve_experiment("narrow_passage").read_text(encoding="utf-8"))
    experiment = tmp_path / "np.yaml"
    experiment.write_text(yaml.safe_dump(data | {"duration": 20.0, "runs": 3}), encoding="utf-8")
    traces = {}
    for mode in ("jit", "aot"):
        out = tmp_path / mode
        command = [sys.executable, "-m", "fpfm_cli", "run", str(experiment), "--jobs", "1"]
        done = subprocess.run(
            [*command, "--out", str(out)],
            capture_output=True,
            text=True,
            env=os.environ | {"FPFM_KERNELS": mode},
        )
        assert done.returncode == 0, done.stderr
        traces[mode] = {p.name: p.read_bytes() for p in sorted(out.rglob("runs/*.csv"))}
    assert len(traces["aot"]) == 3
    assert traces["aot"] == traces["jit"]


def test_a_run_with_the_compiled_module_never_imports_numba(compiled, tmp_path: Path) -> None:
    data = yaml.safe_load(resolve_experiment("narrow_passage").read_text(encoding="utf-8"))
    experiment = tmp_path / "np.yaml"
    experiment.write_text(yaml.safe_dump(data | {"duration": 1.0, "runs": 2}), encoding="utf-8")
    code = (
        "import sys\n"
        "from fpfm_cli.cli.app import app\n"
        f"app(['run', {str(experiment)!r}, '--out', {str(tmp_path / 'out')!r}], "
        "standalone_mode=False)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))\n"
    )
    done = _python(code, {"FPFM_KERNELS": "aot"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


BAD_SHAPES = [
    ("target_force", (np.zeros((3, 2)), np.zeros((2, 2)), 0.3, 1e-3), {}),
    ("obstacle_force", (2, np.array([5]), np.ones(1), np.ones((1, 2)), 0.3, 1e-3, 50.0), {}),
    ("measured", (np.ones((2, 3)), np.ones((3, 2)), True, 0.1, 3.5, 0.1, 0.0), {}),
]
V, OMEGA = np.array([0.5, -0.5, 0.1]), np.array([5.0, -5.0, 1.0])
GOOD = [
    ("target_force", (np.broadcast_to(np.ones(2), (3, 2)), np.zeros((3, 2)), 0.3, 1e-3), {}),
    ("saturate", (V, OMEGA, 0.22, 2.84), {}),  # wheel_separation's default
    ("saturate", (V, OMEGA, 0.22, 2.84), {"wheel_separation": 0.16}),
]


@pytest.fixture(scope="module")
def jit_outcomes():
    return _in_jit(BAD_SHAPES + GOOD)


def test_bad_shapes_raise_the_same_value_error(compiled, jit_outcomes) -> None:
    for (name, args, keywords), (kind, message) in zip(BAD_SHAPES, jit_outcomes, strict=False):
        assert kind == "ValueError", (name, kind, message)
        with pytest.raises(ValueError) as raised:
            _aot(name, compiled)(*args, **keywords)
        assert str(raised.value) == message


def test_good_calls_give_the_same_bits(compiled, jit_outcomes) -> None:
    """A read-only broadcast view (any layout), a default, a keyword: as numba's dispatcher."""
    for (name, args, keywords), (kind, want) in zip(
        GOOD, jit_outcomes[len(BAD_SHAPES) :], strict=True
    ):
        assert kind == "ok", want
        got = _aot(name, compiled)(*args, **keywords)
        got, want = (got, want) if isinstance(got, tuple) else ((got,), (want,))
        assert len(got) == len(want)
        for a, b in zip(got, want, strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_a_wrong_array_is_refused_not_misread(compiled) -> None:
    target_force, p_t = _aot("target_force", compiled), np.ones((3, 2))
    with pytest.raises(TypeError, match="p_r must be a 2-d float64 array, not 2-d int64"):
        target_force(np.zeros((3, 2), dtype=np.int64), p_t, 0.3, 1e-3)
    with pytest.raises(TypeError, match="p_r must be a 2-d float64 array, not 3-d float64"):
        target_force(np.zeros((3, 2, 1)), p_t, 0.3, 1e-3)
    with pytest.raises(TypeError, match="p_t must be a 2-d float64 array"):
        target_force(np.zeros((3, 2)), [[1.0, 1.0]] * 3, 0.3, 1e-3)
    with pytest.raises(TypeError, match="p_r must be"):  # the right kind, another byte order
        target_force(np.zeros((3, 2), dtype=">f8"), p_t, 0.3, 1e-3)


def test_two_processes_build_once(tmp_path: Path) -> None:
    """A fresh kernel cache, two processes at once: one builds, both use the module."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "FPFM_KERNELS": "auto"}
    code = (
        "import sys\n"
        "from fpfm_cli.sim.unicycle import wrap_angle\n"
        "from fpfm_cli.runtime import kernels\n"
        "print(kernels.state.module() is not None, 'numba' in sys.modules, wrap_angle(3.5) < 0)\n"
    )
    starts = [
        subprocess.Popen(
            [sys.executable, "-c", code],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=os.environ | env,
        )
        for _ in range(2)
    ]
    results = [p.communicate() for p in starts]
    assert [p.returncode for p in starts] == [0, 0], results
    assert [out.split() for out, _ in results] == [["True", "False", "True"]] * 2
    messages = [line for _, err in results for line in err.splitlines()]
    assert len(messages) == 1 and "compiling fpfm's kernels once" in messages[0], messages
    built = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("fpfm", ".fpfm")))
    assert built == [f".{kernels.module_path().name}.lock", kernels.module_path().name]


def test_without_a_compiler_the_jit_runs_and_version_says_why(tmp_path: Path) -> None:
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "CC": "false", "FPFM_KERNELS": "auto"}
    version = [sys.executable, "-m", "fpfm_cli", "--version"]
    before = subprocess.run(version, capture_output=True, text=True, env=os.environ | env)
    assert before.stdout.splitlines()[1].startswith("kernels: not compiled yet")
    assert "compiling" not in before.stderr  # --version never builds
    _python("import fpfm_cli.sim.unicycle", env)  # the first kernel: the build fails
    first = subprocess.run(version, capture_output=True, text=True, env=os.environ | env)
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    assert len(lines) == 2 and lines[0].startswith("fpfm ")
    assert lines[1].startswith("kernels: numba's JIT (") and "no working C compiler" in lines[1]
    again = subprocess.run(version, capture_output=True, text=True, env=os.environ | env)
    assert again.stdout == first.stdout and "compiling" not in again.stderr  # not retried
    code = "from fpfm_cli.sim.unicycle import wrap_angle; print(type(wrap_angle).__name__)"
    assert _python(code, env).stdout.strip() == "CPUDispatcher"
    forced = subprocess.run(
        version, capture_output=True, text=True, env=os.environ | env | {"FPFM_KERNELS": "aot"}
    )
    assert forced.returncode == 2
    assert forced.stderr.splitlines()[-1].startswith("fpfm: FPFM_KERNELS=aot: compiling")
    assert "Traceback" not in forced.stderr


@pytest.mark.parametrize(
    ("env", "kind"),
    [
        ({"FPFM_KERNELS": "jit"}, "CPUDispatcher"),
        ({"FPFM_KERNELS": "auto", "NUMBA_CPU_NAME": "haswell"}, "CPUDispatcher"),
        ({"FPFM_KERNELS": "aot"}, "function"),
    ],
)
def test_the_mode_follows_the_environment(compiled, env, kind) -> None:
    code = "from fpfm_cli.sim.unicycle import wrap_angle; print(type(wrap_angle).__name__)"
    done = _python(code, env)
    assert done.stdout.strip() == kind, done.stderr


def test_an_unknown_mode_is_one_line_and_exit_2() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "fpfm_cli", "--version"],
        capture_output=True,
        text=True,
        env=os.environ | {"FPFM_KERNELS": "fast"},
    )
    assert done.returncode == 2
    assert done.stderr == "fpfm: FPFM_KERNELS=fast: expected one of auto, aot, jit\n"


def test_a_killed_build_is_tried_again_and_its_debris_removed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("FPFM_KERNELS", "auto")
    path = kernels.module_path()
    debris = tmp_path / f".{path.name}.build-x1"  # what a build killed mid-way leaves
    debris.mkdir()
    killed = subprocess.CompletedProcess([], -9, "", "")
    monkeypatch.setattr(kernels.subprocess, "run", lambda *a, **k: killed)
    module, reason = kernels._decide()
    assert module is None and "killed" in reason
    assert not debris.exists()
    assert not path.with_name(f"{path.name}.failed").exists()  # the next process builds again
