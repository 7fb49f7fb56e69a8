"""Position broadcasts over WLAN (paper Section 4.2): each robot knows what it last received."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np


class Broadcasts:
    """Every robot broadcasts its position each step; messages arrive ``delay`` steps later
    and each (sender, receiver) message is lost with probability ``drop``.

    Before the run the robots exchange their start positions, so every view is defined.
    Positions (N, 2) with one ``rng``, or (R, N, 2) for R independent runs with one rng per
    run (each run's losses are drawn from its own stream, as if it ran alone).
    """

    def __init__(
        self,
        positions: np.ndarray,
        delay: int,
        drop: float,
        rng: np.random.Generator | Sequence[np.random.Generator],
    ) -> None:
        self._batched = positions.ndim == 3
        runs = positions if self._batched else positions[None]
        n_runs, n = runs.shape[:2]
        self._view = np.broadcast_to(runs[:, None], (n_runs, n, n, 2)).copy()
        self._queue: deque[np.ndarray] = deque()
        self._delay = delay
        self._drop = drop
        self._rngs: list[np.random.Generator] = list(rng) if isinstance(rng, Sequence) else [rng]
        self._own = np.arange(n)
        self._deliver = np.broadcast_to(~np.eye(n, dtype=bool), (n_runs, n, n))  # not to oneself

    def exchange(self, positions: np.ndarray) -> np.ndarray:
        """Send this step's ``positions`` (N, 2) or (R, N, 2); return the views (N, N, 2) or
        (R, N, N, 2) after delivery: ``[i, j]`` is robot j's position as robot i knows it."""
        runs = positions if self._batched else positions[None]
        self._queue.append(runs.copy())
        if len(self._queue) > self._delay:  # the messages sent ``delay`` steps ago arrive
            sent = self._queue.popleft()
            deliver = self._deliver
            if self._drop > 0:
                kept = np.stack([g.random(deliver.shape[1:]) >= self._drop for g in self._rngs])
                deliver = deliver & kept
            view = np.where(deliver[..., None], sent[:, None, :, :], self._view)
        else:
            view = self._view.copy()  # a view handed out earlier stays as it was
        view[:, self._own, self._own] = runs  # each robot knows where it is
        self._view = view
        return self._view if self._batched else self._view[0]
