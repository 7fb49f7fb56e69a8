"""Finding experiments: a path as given, ./experiments/NAME.yaml, or a bundled experiment."""

from __future__ import annotations

import difflib
import re
from importlib import resources
from pathlib import Path

from fpfm_cli.runtime.errors import FpfmError

BUNDLE = "fpfm_experiments"
# the paper's four experiments (Section 5), the scenarios fpfm tune scores on by default
PAPER_EXPERIMENTS = (
    "narrow_passage",
    "close_obstacles",
    "local_minimum_line",
    "local_minimum_sine",
)


def paper_text(paper: dict[str, object]) -> str:
    """An experiment's ``paper:`` as one phrase: ``section 5.3, figure 13`` (a key in the
    singular before one item), ``figures 7-9, tables 1-2``."""
    one = re.compile(r"[\w.]+")
    return ", ".join(
        f"{key.removesuffix('s') if one.fullmatch(str(value)) else key} {value}"
        for key, value in paper.items()
    )


def bundled() -> dict[str, Path]:
    """The experiments shipped with the package, by name."""
    root = resources.files(BUNDLE)
    found = {}
    for entry in root.iterdir():
        if entry.name.endswith(".yaml"):
            found[entry.name.removesuffix(".yaml")] = Path(str(entry))
    return dict(sorted(found.items()))


def resolve_experiment(name_or_path: str) -> Path:
    """Resolve ``name_or_path``: an existing path, ./experiments/NAME.yaml, then the bundle.
    A bare name (no folder, no .yaml) that is none of them is "no bundled experiment of that
    name"; only a path is "file not found"."""
    path = Path(name_or_path)
    if path.exists():
        return path
    name = path.name.removesuffix(".yaml").removesuffix(".yml")
    if path.parent == Path(".") or path.parent == Path("experiments"):
        local = Path("experiments") / f"{name}.yaml"
        if local.exists():
            return local
        shipped = bundled()
        if name in shipped:
            return shipped[name]
        names = list(shipped)
        near = difflib.get_close_matches(name, names, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        if name == name_or_path:
            raise FpfmError(
                f"{name_or_path}: no bundled experiment of that name{hint}; bundled: "
                f"{', '.join(names)} (or give a YAML file's path)"
            )
        raise FpfmError(
            f"{name_or_path}: file not found and no bundled experiment of that name{hint};"
            f" bundled: {', '.join(names)}"
        )
    raise FpfmError(f"{name_or_path}: file not found")
