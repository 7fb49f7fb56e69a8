"""The experiment schema (pydantic models only): one YAML file describes one experiment.

Pure data: importing it loads pydantic and numpy, never numba, the simulator, the controller
or the analysis. Reading and checking a file is :mod:`fpfm_cli.experiment.loading`.
"""

from fpfm_cli.config.experiment import (
    ControllerSpec,
    Experiment,
    Formation,
    Gains,
    PotentialField,
)
from fpfm_cli.config.world import Circle, Obstacle, Polygon, Wall

__all__ = [
    "Circle",
    "ControllerSpec",
    "Experiment",
    "Formation",
    "Gains",
    "Obstacle",
    "Polygon",
    "PotentialField",
    "Wall",
]
