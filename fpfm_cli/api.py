"""fpfm's use-cases from Python: what ``fpfm run``, ``compare``, ``sweep``, ``tune`` and
``robustness`` do, as functions that take settings and return what they published (README,
"From Python").

Each takes an experiment (a YAML path, a bundled name, or an :class:`Experiment`), writes the
same files as its command, and returns a result object: :class:`Published` (the folder and this
call's runs), :class:`Compared` (the tables and verdicts), :class:`Swept` (the sweep's table),
:class:`Tuned` (the winners), :class:`Robust` (the verdict per universe). ``engine`` chooses
where the runs go (:class:`Inline`, :class:`Pool`, :class:`Dask`; default: the process pool),
``progress`` hears how they go.
"""

from fpfm_cli.config import Experiment
from fpfm_cli.runs.engines import Dask, Engine, Inline, Pool, Progress
from fpfm_cli.studies.compare import Compared, compare
from fpfm_cli.studies.robustness import Robust, robustness
from fpfm_cli.studies.run import Published, run
from fpfm_cli.studies.suite import Suite, suite
from fpfm_cli.studies.sweep import Swept, sweep
from fpfm_cli.studies.tune import Tuned, tune

__all__ = [
    "Compared",
    "Dask",
    "Engine",
    "Experiment",
    "Inline",
    "Pool",
    "Progress",
    "Published",
    "Robust",
    "Suite",
    "Swept",
    "Tuned",
    "compare",
    "robustness",
    "run",
    "suite",
    "sweep",
    "tune",
]
