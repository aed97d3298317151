"""The tier-2 baselines' leaves alone (Side Ins., Handles): the primitive each builds from the frame."""

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.primitives import Arm, HandleFling, HeldInsert, PinPull, SideInsert
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.tree.leaves import actions as A
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context

# tests.segmentations.lying_bag: a 140 x 60 px bag centred at (128, 128), its opening the
# 10 px rim band at u 58-68 (the left end), its bottom at the right end.
LYING = S.lying_bag()


def states():
    return {**bag_states(), "lying": LYING.labels, "handles": S.bag_with_handles().labels}


def make(cls, **ports):
    """A leaf with its ports set as a tree file would set them."""
    leaf = cls()
    if ports:
        leaf.setup_ports(port_remappings={k: py_trees.ports.CONST_PREFIX + str(v) for k, v in ports.items()})
    return leaf


def leaf_on(leaf, state, **kw):
    backend = ScriptedBackend(states(), state, **kw)
    leaf.setup(context=make_context(backend))
    return leaf, backend


def tick(node, n=1):
    py_trees.tests.tick_tree(node, 1, n, print_snapshot=False)


# --- Side Ins. ---------------------------------------------------------------------------


def test_side_opening_splits_the_rim_band_into_its_outer_and_inner_halves():
    side = grasping.side_opening(LYING)
    assert side.centre == pytest.approx((128.0, 128.0), abs=1.0)
    assert side.far == pytest.approx((60.5, 128.0), abs=1.0)  # the band's outer half
    assert side.near == pytest.approx((65.5, 128.0), abs=1.0)  # its inner half
    assert side.pin == side.far
    assert side.pull == pytest.approx(((65.5 + 128.0) / 2, 128.0), abs=1.0)  # near rim and centre, midway


def test_side_opening_needs_a_rim():
    with pytest.raises(grasping.NoGraspPointError, match="no rim"):
        grasping.side_opening(S.flat_bag())


def test_pin_pull_aimed_at_a_side_opening_pins_the_far_rim_and_pulls_between_near_rim_and_centre():
    leaf, backend = leaf_on(make(A.PinPullAction, aim="side_opening", pull_arm="left"), "lying")
    tick(leaf)
    (p,) = backend.executed
    assert isinstance(p, PinPull) and p.pull_arm is Arm.LEFT
    assert p.pin == pytest.approx((60.5, 128.0), abs=1.0)
    assert p.pull == pytest.approx((96.8, 128.0), abs=1.0)
    assert leaf.status == Status.SUCCESS


def test_pin_pull_aims_at_the_handles_by_default():
    handles, _ = leaf_on(make(A.PinPullAction, pull_arm="left"), "handles")
    tick(handles)
    (p,) = handles.ctx.backend.executed
    assert p.pull == pytest.approx((88.0, 80.0), abs=2.0) and p.pin == pytest.approx((168.0, 80.0), abs=2.0)


def test_side_insert_sends_one_object_per_action_each_through_its_half_of_the_rim_toward_the_centre():
    leaf, backend = leaf_on(make(A.SideInsertAction, count=2), "lying")
    repeat = py_trees.decorators.Repeat("two", leaf, num_success=2)
    tick(repeat, 4)
    assert [type(p) for p in backend.executed] == [SideInsert, SideInsert]
    first, second = backend.executed
    assert (first.first_object, second.first_object) == (0, 1)
    for p in backend.executed:
        assert 58 <= p.entry[0] <= 68  # on the rim band
        assert p.toward[0] > p.entry[0] + 50 and p.toward[1] == pytest.approx(p.entry[1])  # level, inward (+u)
        assert (p.height, p.depth) == (PAPER.side_insert.height, PAPER.side_insert.depth)
    assert sorted(p.entry[1] < 128 for p in backend.executed) == [False, True]  # one half of the band each
    assert repeat.status == Status.SUCCESS and leaf.inserted == 2
    tick(leaf)
    assert leaf.status == Status.SUCCESS and "all 2 objects inserted" in leaf.feedback_message
    assert len(backend.executed) == 2


def test_a_failed_side_insert_fails_the_leaf_and_the_same_object_goes_next():
    leaf, backend = leaf_on(make(A.SideInsertAction, count=2), "lying", outcomes={"SideInsert": [OutcomeStatus.FAULT]})
    tick(leaf)
    assert leaf.status == Status.FAILURE and leaf.inserted == 0
    tick(leaf)
    assert leaf.status == Status.SUCCESS and [p.first_object for p in backend.executed] == [0, 0]


def test_side_insert_without_a_side_facing_out_sends_nothing():
    leaf, backend = leaf_on(make(A.SideInsertAction), "ready")  # a round opening around the bag's centre
    tick(leaf)
    assert leaf.status == Status.FAILURE and not backend.executed
    assert "no side faces out" in leaf.feedback_message


# --- Handles -----------------------------------------------------------------------------


def test_handle_fling_grasps_both_handle_centres_with_the_papers_repetitions():
    leaf, backend = leaf_on(make(A.HandleFlingAction), "handles")
    tick(leaf)
    (p,) = backend.executed
    assert isinstance(p, HandleFling) and leaf.status == Status.SUCCESS
    assert p.left == pytest.approx((88.0, 80.0), abs=2.0) and p.right == pytest.approx((168.0, 80.0), abs=2.0)
    assert (p.shake_repetitions, p.fling_repetitions) == (2, 3)


def test_handle_fling_takes_its_ports():
    leaf, backend = leaf_on(make(A.HandleFlingAction, fling_repetitions=5, shake_amplitude=0.05), "handles")
    tick(leaf)
    assert (backend.executed[0].fling_repetitions, backend.executed[0].shake_amplitude) == (5, 0.05)


def test_held_insert_drops_each_object_at_the_opening_centre_with_the_right_gripper():
    leaf, backend = leaf_on(make(A.HeldInsertAction, count=2), "ready")
    repeat = py_trees.decorators.Repeat("two", leaf, num_success=2)
    tick(repeat, 4)
    assert [type(p) for p in backend.executed] == [HeldInsert, HeldInsert]
    assert [p.first_object for p in backend.executed] == [0, 1]
    for p in backend.executed:
        assert p.release_arm is Arm.RIGHT and p.target == pytest.approx((128.0, 128.0), abs=2.0)
    assert repeat.status == Status.SUCCESS


def test_held_insert_without_an_opening_sends_nothing():
    leaf, backend = leaf_on(make(A.HeldInsertAction), "flat")
    tick(leaf)
    assert leaf.status == Status.FAILURE and not backend.executed
    assert "no grasp point" in leaf.feedback_message
