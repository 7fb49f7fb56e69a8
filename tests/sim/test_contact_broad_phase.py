"""The contact kernel's broad phase changes no bit: against the kernel without it.

The reference below is ``resolve_contacts`` as it was before the broad phase (every robot
against every segment, in every pass), in plain Python: the same IEEE operations in the same
order, so its results must equal the kernel's bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.sim.contact import CHUNK, PASSES, chunk_bounds, resolve_contacts
from fpfm_cli.sim.geometry import Shapes

R = 0.105


def _towards_segment(px, py, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    ex, ey = x2 - x1, y2 - y1
    length2 = ex * ex + ey * ey
    s = 0.0 if length2 == 0.0 else min(max(((px - x1) * ex + (py - y1) * ey) / length2, 0.0), 1.0)
    dx, dy = x1 + s * ex - px, y1 + s * ey - py
    d = math.sqrt(dx * dx + dy * dy)
    if d == 0.0:
        return 0.0, 0.0, 0.0
    return d, dx / d, dy / d


def _constraints(px, py, i, pose, radius, circles, segments):  # type: ignore[no-untyped-def]
    out = []
    for j in range(len(pose)):
        if j != i:
            dx, dy = pose[j, 0] - px, pose[j, 1] - py
            d = math.sqrt(dx * dx + dy * dy)
            if d > 0.0:
                out.append((dx / d, dy / d, d - 2.0 * radius))
    for cx, cy, r in circles:
        dx, dy = cx - px, cy - py
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            out.append((dx / d, dy / d, d - r - radius))
    for x1, y1, x2, y2 in segments:
        d, nx, ny = _towards_segment(px, py, x1, y1, x2, y2)
        if d > 0.0:
            out.append((nx, ny, d - radius))
    return out


def _push_out(i, out, radius, circles, segments):  # type: ignore[no-untyped-def]
    moved = False
    for _ in range(PASSES):
        changed = False
        for nx, ny, g in _constraints(out[i, 0], out[i, 1], i, out, radius, circles, segments):
            if g < 0.0:
                out[i, 0] += g * nx
                out[i, 1] += g * ny
                changed = True
        if not changed:
            break
        moved = True
    return moved


def reference(pose, moved, radius, circles, segments):  # type: ignore[no-untyped-def]
    """resolve_contacts without the broad phase."""
    circles, segments = circles.tolist(), segments.tolist()
    out = pose.copy()
    for i in range(len(pose)):
        px, py = pose[i, 0], pose[i, 1]
        dx, dy = moved[i, 0] - px, moved[i, 1] - py
        cons = _constraints(px, py, i, out, radius, circles, segments)
        touched = False
        for _ in range(PASSES):
            changed = False
            for nx, ny, g in cons:
                excess = dx * nx + dy * ny - g
                if excess > 0.0:
                    dx -= excess * nx
                    dy -= excess * ny
                    changed = touched = True
            if not changed:
                break
        out[i, 2] = moved[i, 2]
        if touched:
            out[i, 0], out[i, 1] = px + dx, py + dy
        else:
            out[i, 0], out[i, 1] = moved[i, 0], moved[i, 1]
        _push_out(i, out, radius, circles, segments)
    for _ in range(PASSES):
        changed = False
        for i in range(len(pose)):
            changed |= _push_out(i, out, radius, circles, segments)
        if not changed:
            break
    return out


def post(x: float, y: float, r: float, k: int = 64) -> np.ndarray:
    a = np.arange(k) * (2 * np.pi / k)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


SHAPES = Shapes.build(
    circles=[(1.2, -0.4, 0.1)],
    segments=[(-1.0, 1.2, 1.5, 1.2)],
    polygons=[
        post(0.0, 0.0, 0.15),
        post(0.6, 0.5, 0.12, 20),
        box_polygon((0.5, -0.6), (0.8, 0.3), 0.4),
        box_polygon((-0.6, 0.6), (0.3, 0.3), 0.0),
    ],
)


def test_chunk_bounds_hold_every_end_point() -> None:
    segments = SHAPES.segments
    bounds = chunk_bounds(segments)
    assert len(bounds) == -(-len(segments) // CHUNK)
    for k, (cx, cy, r) in enumerate(bounds):
        ends = segments[k * CHUNK : (k + 1) * CHUNK].reshape(-1, 2)
        assert (np.hypot(ends[:, 0] - cx, ends[:, 1] - cy) <= r * (1 + 1e-15)).all()  # rounding


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    step=st.sampled_from([0.002, 0.022, 0.3]),
)
def test_the_broad_phase_gives_the_full_kernels_bits(seed: int, n: int, step: float) -> None:
    # robots scattered among the obstacles, some starting in an overlap (a push out, and a
    # projection that can lengthen the move), each moved by up to `step` in any direction
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(-1, 1.5, n), rng.uniform(-1, 1.3, n)])
    pose = np.column_stack([xy, rng.uniform(-3, 3, n)])
    moved = pose + np.column_stack([rng.uniform(-step, step, (n, 2)), rng.uniform(-0.3, 0.3, n)])
    got = resolve_contacts(pose, moved, R, SHAPES.circles, SHAPES.segments)
    want = reference(pose, moved, R, SHAPES.circles, SHAPES.segments)
    assert got.tobytes() == want.tobytes()


def test_a_robot_pressed_into_a_post_matches_too() -> None:
    # deep overlaps and moves into the post: the fallback to every constraint is taken
    centre = np.array([0.0, 0.0])
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    for depth in (0.0, 0.01, 0.1, 0.2):
        dist = 0.15 + R - depth
        pose = np.column_stack([centre[0] + dist * np.cos(angles), dist * np.sin(angles), angles])
        for k in range(len(pose)):
            one = pose[k : k + 1]
            moved = one - [[0.05 * np.cos(angles[k]), 0.05 * np.sin(angles[k]), 0.0]]
            got = resolve_contacts(one, moved, R, SHAPES.circles, SHAPES.segments)
            want = reference(one, moved, R, SHAPES.circles, SHAPES.segments)
            assert got.tobytes() == want.tobytes()
