"""Shared fixtures of the MuJoCo backend tests (marked ``sim``; short physics horizons)."""

import pytest

pytest.importorskip("mujoco")

from autobag_bt.robot.backend import CancelToken
from sim.backend import MujocoBackend
from sim.config import MujocoConfig


@pytest.fixture(scope="module")
def backend():
    """One backend per test module (train1, the paper's smallest bag); tests reset it."""
    b = MujocoBackend(MujocoConfig(bag="train1"))
    yield b
    b.close()


def run(b, primitive):
    """Execute a primitive with a fresh cancel token."""
    return b.execute(primitive, CancelToken())
