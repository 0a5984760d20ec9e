"""A window over the latest samples of a measurement, in a buffer allocated once.

The simulator keeps the latest command latencies for its statistics. A deque of Python floats grows the
process by about 32 bytes per sample until it is full (3 MB for 100,000), which a soak reads as a creep; this
buffer is its full size from the start.
"""

from __future__ import annotations

import numpy as np

from protocol.errors import FieldError


class RecentSamples:
    """The latest ``size`` samples (float64) of a measurement; older ones are overwritten."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise FieldError("size", f"must be >= 1, got {size}")
        self._buffer = np.zeros(size)
        self._count = 0

    def add(self, value: float) -> None:
        self._buffer[self._count % len(self._buffer)] = value
        self._count += 1

    def __len__(self) -> int:
        return min(self._count, len(self._buffer))

    def values(self) -> np.ndarray:
        """The samples kept, (len(self),), in no particular order."""
        return self._buffer[: len(self)]
