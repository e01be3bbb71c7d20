"""The law's random draws: each trial's ``U(0, 1)`` stream, taken :data:`CHUNK` steps at a time.

Shared by the numpy step loop of :func:`planner.executor.engine.run` (one block of every
trial per :data:`CHUNK` steps) and the compiled kernel of :mod:`planner.executor.compiled`
(all of a trial's blocks in one draw: the same stream).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CHUNK", "Uniforms", "blocks"]

CHUNK = 64  # [steps] random draws are taken from each trial's stream this many steps at once


def blocks(steps: int) -> int:
    """The :data:`CHUNK`-step blocks a run of ``steps`` steps draws."""
    return -(-steps // CHUNK)


class Uniforms:
    """The law's ``U(0, 1)`` draws, ``(batch, n, k)`` per step, from each trial's stream."""

    def __init__(self, rngs, n: int, k: int):
        self._rngs, self._n, self._k = rngs, n, k
        self._block = None
        self._empty = np.empty((len(rngs), n, 0))

    def at(self, step: int) -> np.ndarray:
        if not self._k:
            return self._empty
        if step % CHUNK == 0:
            self._block = np.stack([g.random((CHUNK, self._n, self._k)) for g in self._rngs],
                                   axis=1)
        return self._block[step % CHUNK]
