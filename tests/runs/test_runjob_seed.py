"""RunJob's seed= is the base seed in place of the experiment's: the same run as an experiment
with that seed, refused out of range."""

from __future__ import annotations

import pytest
from conftest import MINIMAL

from fpfm_cli.config.experiment import MAX_SEED
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.runs.runner import RunJob, simulate
from fpfm_cli.runtime.errors import FpfmError


def test_a_runjob_seed_is_the_run_of_an_experiment_with_that_seed():
    exp = parse_experiment(MINIMAL | {"duration": 1.0}, "mini.yaml")
    given = simulate(RunJob(exp, "fis", run=2, out_dir=None, seed=7))
    seeded = simulate(RunJob(exp.model_copy(update={"seed": 7}), "fis", run=2, out_dir=None))
    assert given["seed"] == seeded["seed"] == 7
    assert given["robots"] == seeded["robots"]
    assert simulate(RunJob(exp, "fis", run=2, out_dir=None))["robots"] != given["robots"]
    assert exp.seed == 0  # the caller's experiment is left as it was


@pytest.mark.parametrize("seed", [-1, MAX_SEED + 1])
def test_a_runjob_seed_out_of_range_is_refused(seed):
    exp = parse_experiment(MINIMAL, "mini.yaml")
    with pytest.raises(FpfmError, match="--seed: expected a whole number"):
        RunJob(exp, "fis", run=1, out_dir=None, seed=seed)
