"""Position broadcasts over WLAN (paper Section 4.2): each robot knows what it last received."""

from __future__ import annotations

from collections import deque

import numpy as np


class Broadcasts:
    """Every robot broadcasts its position each step; messages arrive ``delay`` steps later
    and each (sender, receiver) message is lost with probability ``drop``.

    Before the run the robots exchange their start positions, so every view is defined.
    """

    def __init__(
        self, positions: np.ndarray, delay: int, drop: float, rng: np.random.Generator
    ) -> None:
        n = len(positions)
        self._view = np.broadcast_to(positions, (n, n, 2)).copy()
        self._queue: deque[np.ndarray] = deque()
        self._delay = delay
        self._drop = drop
        self._rng = rng
        self._off_diagonal = ~np.eye(n, dtype=bool)

    def exchange(self, positions: np.ndarray) -> np.ndarray:
        """Send this step's ``positions`` (N, 2); return the views (N, N, 2) after delivery."""
        self._queue.append(positions.copy())
        n = len(positions)
        own = np.arange(n)
        self._view[own, own] = positions
        if len(self._queue) > self._delay:
            sent = self._queue.popleft()
            deliver = self._off_diagonal
            if self._drop > 0:
                deliver = deliver & (self._rng.random((n, n)) >= self._drop)
            self._view = np.where(deliver[..., None], sent[None, :, :], self._view)
        return self._view
