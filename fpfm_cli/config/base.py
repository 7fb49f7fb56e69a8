"""Value types and the base model every section of the schema shares."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
WORLD_EXTENT = 1e7  # m: |x|, |y| of any point (UTM-like map frames fit; beyond, sums overflow)
Coordinate = Annotated[float, Field(ge=-WORLD_EXTENT, le=WORLD_EXTENT, allow_inf_nan=False)]
Point = tuple[Coordinate, Coordinate]
Extent = Annotated[
    float, Field(gt=0, le=WORLD_EXTENT, allow_inf_nan=False)
]  # a length in the world


class Strict(BaseModel):
    """Base model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# --- robots -------------------------------------------------------------------------------
