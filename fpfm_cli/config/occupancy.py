"""A ROS map_server map file (``map.yaml``): the occupancy grid's image and how to read it,
and the loaded grid (:class:`OccupancyGrid`) an experiment's ``world.map`` gives.

The keys are map_server's (ROS 1 ``map_server``, ROS 2 ``nav2_map_server``); reading the
image is :mod:`fpfm_cli.experiment.occupancy`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from fpfm_cli.config.base import Coordinate, Extent, Finite, Strict
from fpfm_cli.config.outline import Outline

Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class MapFile(Strict):
    """A map_server map: an image of the grid, its cell size, pose and thresholds."""

    image: str = Field(
        min_length=1,
        description="the grid's image file (PGM, PNG, ...); a relative path starts at the map"
        " file's folder",
    )
    resolution: Extent = Field(description="side of one cell (one pixel) [m]")
    origin: tuple[Coordinate, Coordinate, Finite] = Field(
        description="x, y (m) of the lower-left corner of the lower-left cell and the grid's"
        " counter-clockwise rotation yaw (rad) about it"
    )
    negate: bool = Field(
        False,
        description="false: dark pixels are occupied (occ = 1 - shade); true: light ones"
        " (occ = shade); 0 and 1 are accepted as in map_server",
    )
    occupied_thresh: Fraction = Field(0.65, description="occ above it: occupied")
    free_thresh: Fraction = Field(0.196, description="occ below it: free")
    mode: Literal["trinary", "scale", "raw"] = Field(
        "trinary",
        description="how map_server reads the pixels (trinary: free, occupied or unknown)",
    )

    @field_validator("negate", mode="before")
    @classmethod
    def _zero_one(cls, value: object) -> object:
        """map_server writes ``negate: 0``; a bool or 0/1 only (not 2, not "yes")."""
        if isinstance(value, int) and not isinstance(value, bool) and value in (0, 1):
            return bool(value)
        if not isinstance(value, bool):
            raise ValueError("expected 0, 1, true or false")
        return value

    @field_validator("free_thresh")
    @classmethod
    def _below_occupied(cls, value: float, info: ValidationInfo) -> float:
        occupied = info.data.get("occupied_thresh")
        if occupied is not None and value > occupied:
            raise ValueError(f"expected at most occupied_thresh ({occupied:g})")
        return value


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A loaded map: its file, settings, which cells are free and the rectangles of cells that
    are not (:func:`fpfm_cli.experiment.occupancy.read_grid`).

    Cell (i, j) is column i, row j counted from the bottom (map_server's order: row 0 at the
    lowest y); it covers [i, i + 1] × [j, j + 1] · resolution in the map frame, which the
    origin places and rotates by yaw in the world.
    """

    source: str  # the map file
    spec: MapFile
    free: np.ndarray  # (H, W) bool, row 0 the lowest
    cells: np.ndarray  # (M, 4) int rectangles [i0, j0, i1, j1] covering every non-free cell
    digest: str  # SHA-256 of the settings and the image's bytes

    def corners(self) -> np.ndarray:
        """(M, 4, 2) counter-clockwise world corners of each rectangle (read-only; computed
        once per map, though every scene of every run asks for them)."""
        return self._corners

    @cached_property
    def _corners(self) -> np.ndarray:
        res = self.spec.resolution
        x0, y0, x1, y1 = (self.cells.T * res).astype(np.float64)
        local = np.stack([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).transpose(2, 0, 1)
        ox, oy, yaw = self.spec.origin
        c, s = math.cos(yaw), math.sin(yaw)
        x, y = local[..., 0], local[..., 1]
        corners = np.stack([x * c - y * s + ox, x * s + y * c + oy], axis=-1)
        corners.setflags(write=False)
        return corners

    def outline(self) -> Outline:
        """The rectangles as polygons (the obstacles' :class:`Outline`)."""
        return Outline([], [], list(self.corners()))
