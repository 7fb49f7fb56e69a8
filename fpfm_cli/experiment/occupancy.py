"""A ROS map_server map as obstacles: the image read as map_server reads it, every cell that
is not free merged into a few rectangles of cells.

Pixels are read as ROS 2's ``nav2_map_server`` reads them (``map_io``): a pixel's *shade* is
the mean of its red, green and blue values (a grey pixel: its value) and, in trinary mode, of
its alpha too, over the channel maximum (255; 65535 for a 16-bit image); its occupancy is
``occ = 1 - shade`` (``negate``: ``occ = shade``). Trinary mode publishes 100 (occupied) for
``occ > occupied_thresh``, 0 (free) for ``occ < free_thresh`` and -1 (unknown) between; scale
mode the same but -1 for a pixel not fully opaque and ``rint(100 (occ - free_thresh) /
(occupied_thresh - free_thresh))`` between; raw mode ``round(255 shade)`` where it is at most
100, else -1.

**A cell is free exactly where map_server publishes 0.** Every other cell — occupied,
unknown (-1) and the in-between values of scale and raw modes — is an obstacle: a robot does
not drive where the map does not know the floor to be free (a SLAM map's unexplored outside
walls the room in).

The obstacles are rectangles of cells (:func:`rectangles`): the runs of non-free cells of
each row, a run continued upwards while the next row has the same run. Each rectangle is a
4-sided polygon in :class:`~fpfm_cli.sim.geometry.Shapes`, so ray casting, contact and
clearance treat the map like any polygon world.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fpfm_cli.config.occupancy import MapFile, OccupancyGrid
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.files import read_text

if TYPE_CHECKING:
    from PIL.Image import Image

MAX_IMAGE_BYTES = 64 << 20  # a 4000 × 4000 PGM is 16 MB
MAX_CELLS = 16_000_000  # 4000 × 4000 cells: 200 m square at 5 cm
MAX_RECTANGLES = 20_000  # ~10 ms of CPU per step (docs/worlds-map.md, "Cost")
FREE, OCCUPIED, UNKNOWN = 0, 100, -1  # nav_msgs/OccupancyGrid values
_WIDE = ("I", "I;16", "I;16B", "I;16L")  # Pillow's modes of a 16-bit grey image


def read_grid(spec: MapFile, source: Path) -> OccupancyGrid:
    """The grid of the map file ``source`` (settings ``spec``): its image read (the path
    relative to the map file's folder) and its non-free cells merged into rectangles."""
    from PIL import Image, UnidentifiedImageError  # only experiments with a map need it

    path = source.parent / spec.image
    try:
        data = read_text(path, MAX_IMAGE_BYTES)
    except FpfmError as exc:
        raise FpfmError(f"{source}: image: {exc.lines[0]}") from None
    bad = f"{source}: image: expected a PGM or PNG image, found {path}"
    try:
        with Image.open(io.BytesIO(data)) as image:
            width, height = image.size
            if width * height > MAX_CELLS:
                raise FpfmError(
                    f"{source}: image: expected at most {MAX_CELLS:,} cells, found {path}"
                    f" with {width} × {height}"
                )
            shade, opaque = _shade(image, spec.mode == "trinary")
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise FpfmError(f"{bad} ({exc})") from None
    if shade is None:
        raise FpfmError(f"{bad} (pixel format {image.mode})")
    free = published(spec, shade, opaque)[::-1] == FREE  # image row 0 is the top
    cells = rectangles(~free)
    if len(cells) > MAX_RECTANGLES:
        raise FpfmError(
            f"{source}: image: expected at most {MAX_RECTANGLES:,} rectangles of cells that are"
            f" not free, found {len(cells):,} in {path} (remove speckle from the map)"
        )
    digest = hashlib.sha256(spec.model_dump_json().encode() + data).hexdigest()
    return OccupancyGrid(str(source), spec, free, cells, digest)


def _shade(image: Image, with_alpha: bool) -> tuple[np.ndarray | None, np.ndarray]:
    """(H, W) shade in [0, 1] (the mean of red, green, blue and, if ``with_alpha``, alpha)
    and whether each pixel is opaque; shade None for a pixel format map_server cannot read."""
    if image.mode in _WIDE:  # 16-bit grey: no alpha
        grey = np.asarray(image, dtype=np.float64)
        if grey.min(initial=0) < 0 or grey.max(initial=0) > 65535:
            return None, np.empty(0)
        return grey / 65535.0, np.ones(grey.shape, dtype=bool)
    if image.mode == "F":
        return None, np.empty(0)
    alpha = image.mode in ("RGBA", "LA", "PA", "La", "RGBa") or "transparency" in image.info
    pixels = np.asarray(image.convert("RGBA" if alpha else "RGB"), dtype=np.float64) / 255.0
    channels = pixels if alpha and with_alpha else pixels[..., :3]
    opaque = pixels[..., 3] == 1.0 if alpha else np.ones(pixels.shape[:2], dtype=bool)
    return channels.mean(axis=-1), opaque


def published(spec: MapFile, shade: np.ndarray, opaque: np.ndarray) -> np.ndarray:
    """(H, W) int the values map_server publishes for pixels of ``shade`` (module doc)."""
    if spec.mode == "raw":
        value = np.round(shade * 255.0)
        return np.where(value <= OCCUPIED, value, UNKNOWN).astype(np.int16)
    occ = shade if spec.negate else 1.0 - shade
    high, low = spec.occupied_thresh, spec.free_thresh
    out = np.full(shade.shape, UNKNOWN, dtype=np.int16)
    if spec.mode == "scale" and high > low:
        between = np.rint((occ - low) / (high - low) * 100.0)
        out = np.where(opaque, between, UNKNOWN).astype(np.int16)
    out[occ < low] = FREE
    out[occ > high] = OCCUPIED
    if spec.mode == "scale":
        out[~opaque] = UNKNOWN
    return out


def rectangles(blocked: np.ndarray) -> np.ndarray:
    """(M, 4) rectangles [i0, j0, i1, j1] (columns i0 <= i < i1, rows j0 <= j < j1) that
    cover the True cells of ``blocked`` (H, W) exactly, without overlap: each row's runs of
    True cells, a run continued into the next row while that row has the same run. Sorted by
    (j0, i0)."""
    height, width = blocked.shape
    pad = np.zeros((height + 1, width + 2), dtype=np.int8)
    pad[:height, 1:-1] = blocked
    edges = np.diff(pad, axis=1)
    opened: dict[tuple[int, int], int] = {}  # a run (i0, i1) -> the row it started in
    found: list[tuple[int, int, int, int]] = []
    for j in range(height + 1):
        runs = set(
            zip(
                np.flatnonzero(edges[j] == 1).tolist(),
                np.flatnonzero(edges[j] == -1).tolist(),
                strict=True,
            )
        )
        for run in [r for r in opened if r not in runs]:
            found.append((run[0], opened.pop(run), run[1], j))
        for run in runs - opened.keys():
            opened[run] = j
    found.sort(key=lambda r: (r[1], r[0]))
    return np.array(found, dtype=np.int64).reshape(-1, 4)
