"""When a grasped layer slips out of the jaws (sim.physics.arms.Gripper.slip)."""

import numpy as np
import pytest

from sim.physics.arms import Grasp, Gripper, tool_frame
from sim.physics.bag import get_bag
from sim.physics.world import Physics


@pytest.fixture(scope="module")
def physics():
    ph = Physics(get_bag("train1"))
    ph.clear()
    return ph


def _held(g: Gripper, force: np.ndarray, monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Hold one single-layer tie pulling the jaws with ``force`` (N) long enough for the average to settle."""
    g.grasp = Grasp(vertices=np.array([0]), slots=np.array([0]), layers=np.array([0]), pull=np.zeros(1))
    monkeypatch.setattr(Gripper, "tie_vectors", lambda self: force[None, :])
    released: list[int] = []
    monkeypatch.setattr(Gripper, "release_layer", lambda self, k: released.append(k))
    for _ in range(50):
        g.slip(0.01)
    g.grasp = None
    return sorted(set(released))


@pytest.mark.parametrize("alpha", [np.pi / 2, np.pi / 7])
def test_film_pushed_in_toward_the_palm_does_not_slip_however_hard(physics, monkeypatch, alpha):
    g = physics.grippers["left"]
    g.teleport(np.array([0.0, 0.0, 0.3]), tool_frame(0.0, alpha))
    palm = g.actual_rot[:, 2]
    assert _held(g, 20.0 * palm, monkeypatch) == []


@pytest.mark.parametrize("alpha", [np.pi / 2, np.pi / 7])
def test_film_pulled_out_of_the_jaws_or_sideways_slips_past_the_hold(physics, monkeypatch, alpha):
    g = physics.grippers["left"]
    g.teleport(np.array([0.0, 0.0, 0.3]), tool_frame(0.0, alpha))
    rot = g.actual_rot
    hold = g.params.layer_hold_force
    assert _held(g, -1.5 * hold * rot[:, 2], monkeypatch) == [0]  # out through the fingertips
    assert _held(g, 1.5 * hold * rot[:, 0], monkeypatch) == [0]  # sideways
    # a push into the palm does not hide a sideways pull
    assert _held(g, 1.5 * hold * rot[:, 0] + 30.0 * rot[:, 2], monkeypatch) == [0]
    assert _held(g, 0.5 * hold * rot[:, 0], monkeypatch) == []
