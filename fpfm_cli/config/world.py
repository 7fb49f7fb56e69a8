"""The ``world:`` section: obstacles (each gives its own outline) and arena bounds.

A new obstacle type is one model here with a ``type`` tag and an ``outline`` method, added to
the :data:`Obstacle` union; loading derives the tags and their error text from the union.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from fpfm_cli.config.base import Finite, NonNegFloat, Point, PositiveFloat, Strict
from fpfm_cli.config.outline import Outline, box_polygon, wall_polygon

# --- obstacles --------------------------------------------------------------------------------


class Circle(Strict):
    """A round post: centre and radius [m]."""

    type: Literal["circle"]
    center: Point = Field(description="(x, y) [m]")
    radius: PositiveFloat = Field(description="radius [m]")

    def outline(self) -> Outline:
        """One circle."""
        return Outline([(*self.center, self.radius)], [], [])


class Wall(Strict):
    """A wall from ``start`` to ``end``; zero thickness is a line the LiDAR sees."""

    type: Literal["wall"]
    start: Point = Field(description="one end (x, y) [m]")
    end: Point = Field(description="the other end (x, y) [m]")
    thickness: NonNegFloat = Field(0.0, description="0: a line the LiDAR sees [m]")

    @model_validator(mode="after")
    def _has_length(self) -> Wall:
        if self.start == self.end:
            raise ValueError("start and end must differ")
        return self

    def outline(self) -> Outline:
        """A plain segment, or a rectangle of the wall's thickness."""
        if self.thickness == 0:
            return Outline([], [(*self.start, *self.end)], [])
        return Outline([], [], [wall_polygon(self.start, self.end, self.thickness)])


class Box(Strict):
    """A rectangle: centre, size [width, height] and rotation angle [rad]."""

    type: Literal["box"]
    center: Point = Field(description="(x, y) [m]")
    size: tuple[PositiveFloat, PositiveFloat] = Field(
        description="width along x, height along y [m]"
    )
    angle: Finite = Field(0.0, description="rotation about the centre, counter-clockwise [rad]")

    def outline(self) -> Outline:
        """One rotated rectangle."""
        return Outline([], [], [box_polygon(self.center, self.size, self.angle)])


class Polygon(Strict):
    """A simple polygon given by its vertices (closed automatically; a last vertex that
    repeats the first is the same polygon written closed)."""

    type: Literal["polygon"]
    points: list[Point] = Field(
        min_length=3, description="the vertices (x, y) in order, a simple polygon [m]"
    )

    @field_validator("points")
    @classmethod
    def _open(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if len(points) > 3 and points[-1] == points[0]:
            return points[:-1]
        return points

    def outline(self) -> Outline:
        """The polygon itself."""
        return Outline([], [], [np.array(self.points, dtype=float)])


Obstacle = Annotated[Circle | Wall | Box | Polygon, Field(discriminator="type")]


class World(Strict):
    """Obstacles, an optional occupancy-grid map and optional arena bounds [xmin, ymin, xmax,
    ymax] (drawn as walls)."""

    bounds: tuple[Finite, Finite, Finite, Finite] | None = Field(
        None, description="arena xmin, ymin, xmax, ymax, drawn as four walls [m]"
    )
    obstacles: list[Obstacle] = Field(
        default_factory=list,
        description="each a mapping whose type is circle, wall, box or polygon",
    )
    map: Annotated[str, Field(min_length=1)] | None = Field(
        None,
        description="a ROS map_server map file (map.yaml and its PGM or PNG image) whose"
        " occupied and unknown cells are obstacles, besides the obstacles; a relative path"
        " starts at the experiment file's folder",
    )
    map_sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")] | None = Field(
        None,
        description="the SHA-256 of world.map's settings and image, which fpfm writes into"
        " resolved settings (summary.json, the store's settings) so that they name the map's"
        " contents, not only its path; given, the map read must have it",
    )

    @field_validator("bounds")
    @classmethod
    def _bounds_ordered(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and not (v[0] < v[2] and v[1] < v[3]):
            raise ValueError(
                "bounds must be [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax"
            )
        return v
