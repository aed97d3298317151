"""The tier-2 baselines' primitives on a real MuJoCo bag (train1, tier 2, short horizons).

SideInsert after a side-aimed Pin-Pull, HandleFling, and HeldInsert after it, each built
from the oracle frame as the tree's leaves build them (:mod:`autobag_bt.perception.grasping`).
"""

import numpy as np
import pytest

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.primitives import ALL_PRIMITIVES, Arm, HandleFling, HeldInsert, PinPull, SideInsert
from autobag_bt.robot.backend import OutcomeStatus
from sim.physics.scene import OBJECT_POSES
from sim.skills import SKILLS
from tests.sim.conftest import run

pytestmark = pytest.mark.sim


def frame(b):
    obs = b.observe(ground_truth=True)
    return Segmentation(obs.labels, obs.index)


def test_every_primitive_has_a_simulator_skill():
    assert set(SKILLS) == set(ALL_PRIMITIVES)


def test_side_insert_pushes_the_object_level_into_the_opening_while_the_pull_holds_the_top_layer(backend):
    backend.reset(seed=0, tier=2)
    side = grasping.side_opening(frame(backend))
    out = run(backend, PinPull(pin=side.pin, pull=side.pull, pull_arm=Arm.LEFT))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.holding == frozenset({Arm.LEFT})
    entry, toward = grasping.side_insertion_target(frame(backend), 2, 0)
    p = SideInsert(entry=entry, toward=toward, first_object=0)
    out = run(backend, p)
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["arm"] == "right" and out.holding == frozenset({Arm.LEFT})  # the top layer still held
    assert 0.0 < out.data["front_past_entry_m"] <= p.depth + 1e-3
    # The object left its known pose and was let go near the rim, low on the table, not held.
    ob = backend.scene.object_positions()[0]
    assert np.linalg.norm(ob[:2] - np.array(OBJECT_POSES[0])) > 0.2
    e = np.asarray(backend.camera.pixel_to_table(entry))
    d = np.asarray(p.direction(backend.camera))
    centre_along = (ob[:2] - e) @ d  # the bottle's middle is half its held reach behind the front
    assert -0.15 < centre_along < p.depth + 0.05
    assert ob[2] < 0.15 and all(g.held_object is None for g in backend.grippers.values())


def test_side_insert_without_a_direction_is_a_planning_error(backend):
    backend.reset(seed=0, tier=2)
    out = run(backend, SideInsert(entry=(80.0, 60.0), toward=(80.0, 60.0)))
    assert out.status is OutcomeStatus.PLANNING_ERROR and "no direction" in out.message


def test_handle_fling_holds_the_bag_in_midair_then_held_insert_lets_one_handle_go(backend):
    backend.reset(seed=0, tier=2)
    pts = grasping.pin_pull_points(frame(backend))
    out = run(backend, HandleFling(left=pts.left_point, right=pts.right_point))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.holding == frozenset(Arm) and backend.bag_lifted()  # both hold it, nothing on the table
    assert out.data["sim_time_s"] >= 2 / 1.0 + 3 / 1.0  # 2 shakes and 3 flings at 1 Hz took their time
    tops = [g.pos[2] for g in backend.grippers.values()]
    assert tops == pytest.approx([PAPER.handle_fling.lift_height] * 2, abs=0.01)  # back at the lift height
    m = compute_metrics(frame(backend), backend.calibration, PAPER.plausibility)
    (target,) = grasping.insertion_targets(m, 1)
    out = run(backend, HeldInsert(target=target, first_object=0))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["let_go"] is True
    assert Arm.RIGHT not in out.holding  # the right let go of its handle to fetch the object
    ob = backend.scene.object_positions()[0]
    assert np.linalg.norm(ob[:2] - np.array(OBJECT_POSES[0])) > 0.1  # carried over to the opening
    assert all(g.held_object is None for g in backend.grippers.values())
