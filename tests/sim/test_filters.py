"""The sensors' low-pass filter."""

import numpy as np
import pytest

from sim.physics.filters import LowPass


def test_step_response_reaches_63_percent_after_one_time_constant():
    lp = LowPass(0.05, 0.0)
    dt = 1e-3
    for _ in range(50):
        y = lp.update(1.0, dt)
    assert 0.60 < y < 0.66  # discrete exponential: 1 - (1 - dt/tau)^(tau/dt)


def test_a_step_longer_than_the_time_constant_passes_the_reading_through():
    lp = LowPass(0.02, np.zeros(3))
    out = lp.update(np.array([1.0, -2.0, 3.0]), dt=0.05)
    np.testing.assert_array_equal(out, [1.0, -2.0, 3.0])


def test_filters_vectors_without_changing_the_callers_array():
    start = np.zeros(3)
    lp = LowPass(0.05, start)
    lp.update(np.ones(3), 0.01)
    np.testing.assert_allclose(lp.value, 0.2)
    np.testing.assert_array_equal(start, 0.0)


def test_rejects_a_non_positive_time_constant():
    with pytest.raises(ValueError, match="time_constant"):
        LowPass(0.0, 0.0)
