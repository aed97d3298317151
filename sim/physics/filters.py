"""First-order low-pass filter for the simulated sensors.

A wrist force/torque sensor and the controller reading it smooth what contact forces do
step to step (the solver's contacts chatter); the skills and the slip test read their
sensors through one of these.
"""

from __future__ import annotations

from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T", float, np.ndarray)


class LowPass(Generic[T]):
    """Exponential smoothing ``y += (x - y) * min(1, dt / tau)``, for scalars or arrays.

    Args:
        time_constant: ``tau`` (s).
        initial: Starting output.

    Raises:
        ValueError: If ``time_constant`` is not positive.

    """

    def __init__(self, time_constant: float, initial: T) -> None:
        if time_constant <= 0:
            raise ValueError(f"time_constant must be > 0 s, got {time_constant}")
        self.time_constant = time_constant
        self.value: T = initial

    def update(self, x: T, dt: float) -> T:
        """Feed one reading taken ``dt`` seconds after the last; return the filtered value."""
        self.value = self.value + (x - self.value) * min(1.0, dt / self.time_constant)
        return self.value


__all__ = ["LowPass"]
