"""Each action leaf alone: it builds the right primitive from the frame and reports its outcome."""

import dataclasses
import math
import threading

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.primitives import Arm, Lift
from autobag_bt.robot.backend import Outcome, OutcomeStatus
from autobag_bt.tree.decorators import ActionBudget
from autobag_bt.tree.leaves import actions as A
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context

BIG_BAG = S.calibration(max_area_px=30_000.0)
"""For the 140 x 200 px bags of the table-edge tests: laid flat, a bag covers at least what it covers here."""


def run_leaf(leaf, state="flat", states=None, **kw):
    backend = ScriptedBackend(states or bag_states(), state, **kw)
    leaf.setup(context=make_context(backend))
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    return leaf, backend


@pytest.mark.parametrize(
    ("leaf_cls", "state", "kind"),
    [
        (A.RecenterAction, "off_centre", "Recenter"),
        (A.RotateAction, "upward", "Rotate"),
        (A.ShakeAction, "crumpled", "Shake"),
        (A.FoldAction, "crumpled", "Fold"),
        (A.CompressAction, "sideways", "Compress"),
        (A.FlipAction, "flat", "Flip"),
        (A.DilateAction, "upward", "Dilate"),
        (A.PinPullAction, "flat", "PinPull"),
        (A.InsertObjectsAction, "ready", "InsertObjects"),
        (A.LiftAction, "flat", "Lift"),
    ],
)
def test_each_action_sends_its_primitive_and_succeeds(leaf_cls, state, kind):
    leaf, backend = run_leaf(leaf_cls(), state)
    assert backend.kinds() == [kind]
    assert leaf.status == Status.SUCCESS


def test_failed_outcome_fails_the_leaf():
    leaf, backend = run_leaf(A.ShakeAction(), "crumpled", outcomes={"Shake": [OutcomeStatus.MISSED_GRASP]})
    assert leaf.status == Status.FAILURE
    assert "missed_grasp" in leaf.feedback_message


def test_shake_defaults_are_the_appendix_values():
    leaf, backend = run_leaf(A.ShakeAction(), "crumpled")
    shake = backend.executed[0]
    assert (shake.repetitions, shake.amplitude, shake.frequency) == (3, 0.7, 0.4)
    assert shake.repetitions == PAPER.shake.repetitions


def test_shake_grasps_a_handle_when_one_is_visible():
    states = {"h": S.bag_with_handles(handle_centres=((88, 80),)).labels}
    _, backend = run_leaf(A.ShakeAction(), "h", states)
    u, v = backend.executed[0].point
    assert abs(u - 88) <= 2 and abs(v - 80) <= 2


def test_compress_and_dilate_defaults():
    _, backend = run_leaf(A.CompressAction(), "sideways")
    c = backend.executed[0]
    assert (c.repetitions, c.pause) == (4, 0.9)
    _, backend = run_leaf(A.DilateAction(), "upward")
    d = backend.executed[0]
    assert (d.theta, d.distance, d.torque_limit) == (0.0, 0.10, 0.02)
    # both grippers start near the opening centre (128, 128), left of it and right of it
    assert d.left[0] < 128 < d.right[0]


def test_rotate_aligns_the_minor_axis():
    states = {"tilted": S.open_bag(rim_axes=(40, 14), angle_deg=30).labels}
    _, backend = run_leaf(A.RotateAction(), "tilted", states)
    # major axis drawn 30 deg clockwise on screen: the minor axis is 60 deg counter-clockwise
    # of horizontal, so the smallest rotation about +z is -60 deg
    assert abs(backend.executed[0].gamma + math.pi / 3) < 0.03


def test_pin_pull_arm_parameter_chooses_the_pulling_side():
    leaf = A.PinPullAction()
    leaf.setup_ports(port_remappings={"pull_arm": py_trees.ports.CONST_PREFIX + "right"})
    _, backend = run_leaf(leaf, "flat")
    p = backend.executed[0]
    assert p.pull_arm is Arm.RIGHT and p.pull[0] > p.pin[0]


def _second_pull(holding):
    """The right Pin-Pull after a left one, with one handle in view (the held one hidden)."""
    states = {"one": S.bag_with_handles(handle_centres=((120, 100),)).labels}
    backend = ScriptedBackend(states, "one")
    backend.holding = holding
    ctx = make_context(backend)
    leaves = [A.PinPullAction(name="left"), A.PinPullAction(name="right")]
    leaves[1].setup_ports(port_remappings={"pull_arm": py_trees.ports.CONST_PREFIX + "right"})
    for leaf in leaves:
        leaf.setup(context=ctx)
        py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    return backend.executed[1]


def test_second_pin_pull_takes_the_free_handle_when_the_other_gripper_holds():
    p = _second_pull(frozenset({Arm.LEFT}))
    assert p.pull_arm is Arm.RIGHT
    assert abs(p.pull[0] - 120) <= 2 and abs(p.pull[1] - 100) <= 2
    assert p.pin is None  # the holding gripper pins by holding: its point is not sent


def test_second_pin_pull_takes_the_bag_end_when_nothing_is_held():
    # The paper's rule: fewer than two handles in view -> the bag's ends (here the right one).
    p = _second_pull(None)
    assert p.pull[0] > 190 and p.pin is not None and p.pin[0] < 70


def test_pin_pull_by_an_arm_that_already_holds_sends_nothing_and_succeeds():
    # A retried lift whose second pull failed without homing: the first arm still holds.
    backend = ScriptedBackend(bag_states(), "flat")
    backend.holding = frozenset({Arm.LEFT})
    ctx = make_context(backend)
    ctx.executor.run(Lift())  # any action that reports the left gripper holding
    leaf = A.PinPullAction()
    leaf.setup(context=ctx)
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    assert leaf.status == Status.SUCCESS and "already holds" in leaf.feedback_message
    assert backend.kinds() == ["Lift"]


def test_pin_point_past_the_table_edge_moves_in_within_reach():
    # The frame sees past the table's 70 cm depth: the right handle (the left arm's pin)
    # lies beyond it, out of reach, while the left one (the pull) is within.
    states = {"edge": S.bag_with_handles(handle_centres=((88, 80), (168, 240)), size=(140, 200)).labels}
    backend = ScriptedBackend(states, "edge", calibration=BIG_BAG)
    reach = backend.workspace.depth / 2 - backend.workspace.margin
    assert abs(backend.camera.pixel_to_table((168, 240))[1]) > reach  # the premise
    leaf, backend = run_leaf(A.PinPullAction(), "edge", states, calibration=BIG_BAG)
    assert leaf.status == Status.SUCCESS
    p = backend.executed[0]
    assert abs(p.pull[0] - 88) <= 2 and abs(p.pull[1] - 80) <= 2
    y = abs(backend.camera.pixel_to_table(p.pin)[1])
    assert reach - 0.01 < y <= reach  # moved in toward the pull, just within reach
    assert S.seg(states["edge"]).bag[round(p.pin[1]), round(p.pin[0])]


@pytest.mark.parametrize("holding", [None, frozenset({Arm.RIGHT})], ids=["first-pull", "other-holds"])
def test_pull_point_past_the_table_edge_moves_in_within_reach(holding):
    # The left arm's pull (the left handle, at the far edge) lies beyond reach; it is taken
    # in toward the pin (or the bag's centre when the other gripper holds) onto the bag.
    states = {"edge": S.bag_with_handles(handle_centres=((88, 240), (168, 80)), size=(140, 200)).labels}
    backend = ScriptedBackend(states, "edge", calibration=BIG_BAG)
    backend.holding = holding
    reach = backend.workspace.depth / 2 - backend.workspace.margin
    assert abs(backend.camera.pixel_to_table((88, 240))[1]) > reach  # the premise
    ctx = make_context(backend)
    if holding:
        ctx.executor.run(Lift())  # any action that reports the right gripper holding
    leaf = A.PinPullAction()
    leaf.setup(context=ctx)
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    assert leaf.status == Status.SUCCESS
    p = backend.executed[-1]
    assert p.kind == "PinPull" and p.pull_arm is Arm.LEFT
    y = abs(backend.camera.pixel_to_table(p.pull)[1])
    assert reach - 0.01 < y <= reach  # just within reach
    assert S.seg(states["edge"]).bag[round(p.pull[1]), round(p.pull[0])]
    if holding:
        assert p.pin is None
    else:
        assert abs(p.pin[0] - 168) <= 2 and abs(p.pin[1] - 80) <= 2  # the pin was in reach: unmoved


def test_pin_point_with_nothing_in_reach_is_left_out_and_the_pull_goes_alone():
    # The bag in a corner: the pin handle 43 cm out and even halfway to the pull 34.3 cm,
    # past the 34 cm reach; refusing the Pin-Pull would leave the trial without a lift.
    states = {
        "corner": S.bag_with_handles(handle_centres=((88, 200), (168, 250)), centre=(128, 150), size=(140, 200)).labels
    }
    backend = ScriptedBackend(states, "corner", calibration=BIG_BAG)
    reach = backend.workspace.depth / 2 - backend.workspace.margin
    assert abs(backend.camera.pixel_to_table((128, 225))[1]) > reach  # the premise: halfway is out
    leaf, backend = run_leaf(A.PinPullAction(), "corner", states, calibration=BIG_BAG)
    assert leaf.status == Status.SUCCESS
    (p,) = backend.executed
    assert p.pin is None and abs(p.pull[0] - 88) <= 2 and abs(p.pull[1] - 200) <= 2


def test_insert_targets_lie_inside_the_opening():
    _, backend = run_leaf(A.InsertObjectsAction(), "ready")
    targets = backend.executed[0].targets
    assert len(targets) == 2
    for u, v in targets:
        assert (u - 128) ** 2 / 40**2 + (v - 128) ** 2 / 32**2 < 1


def _insert_each(states, state, **kw):
    """InsertNextObject under a Repeat of two, as trees/autobag.yaml has it, ticked to its end."""
    leaf = A.InsertNextObjectAction(name="Insert next object")
    root = py_trees.decorators.Repeat(name="Insert the objects", child=leaf, num_success=2)
    backend = ScriptedBackend(states, state, **kw)
    ctx = make_context(backend)
    py_trees.trees.setup(root, context=ctx)
    for _ in range(10):
        root.tick_once()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            break
    return root, leaf, backend


def test_insert_next_object_aims_each_object_from_the_frame_before_it():
    # The first object pushes the bag 40 px to the right; the second follows the opening.
    states = {"ready": S.open_bag(rim_axes=(40, 32)).labels, "pushed": S.open_bag((168, 128), (40, 32)).labels}
    root, leaf, backend = _insert_each(states, "ready", transitions={"InsertObjects": "pushed"})
    assert root.status == Status.SUCCESS
    first, second = backend.executed
    assert (first.first_object, second.first_object) == (0, 1)
    assert len(first.targets) == len(second.targets) == 1
    (u0, v0), (u1, v1) = first.targets[0], second.targets[0]
    # Each is its region of the hull it was cut from: the left slab of the first frame,
    # the right slab of the pushed opening (aimed from the first frame it would lie at u1 - 40).
    assert u0 < 128 and 168 < u1 < 168 + 40 and abs(v0 - 128) < 2 and abs(v1 - 128) < 2
    assert leaf.inserted == 2


def test_insert_next_object_that_fails_does_not_move_on():
    root, leaf, backend = _insert_each(
        bag_states(), "ready", outcomes={"InsertObjects": [OutcomeStatus.DONE, OutcomeStatus.FAULT]}
    )
    assert root.status == Status.FAILURE
    assert [p.first_object for p in backend.executed] == [0, 1]
    assert leaf.inserted == 1  # object 1 is still to go in


def test_insert_next_object_with_every_object_in_sends_nothing():
    leaf = A.InsertNextObjectAction()
    leaf.setup_ports(port_remappings={"count": py_trees.ports.CONST_PREFIX + "1"})
    leaf, backend = run_leaf(leaf, "ready")
    assert [p.first_object for p in backend.executed] == [0] and leaf.status == Status.SUCCESS
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    assert len(backend.executed) == 1 and leaf.status == Status.SUCCESS
    assert "all 1 objects inserted" in leaf.feedback_message


def test_no_bag_means_no_primitive_and_failure():
    states = {"empty": S.blank()}
    leaf, backend = run_leaf(A.FlipAction(), "empty", states)
    assert backend.executed == []
    assert leaf.status == Status.FAILURE
    assert "no grasp point" in leaf.feedback_message


def test_refused_primitive_is_never_sent():
    leaf = A.FoldAction()  # 28 cm outward from a point near the right edge leaves the table
    states = {"edge": S.flat_bag(centre=(225, 128), size=(50, 40)).labels}
    leaf, backend = run_leaf(leaf, "edge", states)
    assert backend.executed == []
    assert leaf.status == Status.FAILURE
    assert "outside the workspace" in leaf.feedback_message


def test_interrupt_cancels_the_running_skill():
    backend = ScriptedBackend(bag_states(), "crumpled", block=True)
    ctx = make_context(backend, threaded=True)
    leaf = A.ShakeAction()
    leaf.setup(context=ctx)
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert backend.started.wait(2.0)
    leaf.stop(Status.INVALID)  # what py_trees does to a running leaf on interrupt / priority change
    outcome = leaf.handle.wait(timeout=2.0)
    assert outcome is not None and outcome.status is OutcomeStatus.CANCELLED
    ctx.executor.close()
    assert not any(t.name.startswith("skill") and t.is_alive() for t in threading.enumerate())


def _attempts(leaf, state, n, states=None, **kw):
    """``n`` ticks of one leaf (each tick after a failure is a new attempt); the backend."""
    backend = ScriptedBackend(states or bag_states(), state, **kw)
    leaf.setup(context=make_context(backend))
    for _ in range(n):
        py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    return backend


COLLIDE = Outcome(OutcomeStatus.PLANNING_ERROR, "grippers would collide: TCPs 0.030 m apart")


def test_a_leaf_that_failed_twice_the_same_way_sends_no_third():
    leaf = A.DilateAction()
    backend = _attempts(leaf, "upward", 4, outcomes={"Dilate": [COLLIDE] * 4})
    assert backend.kinds() == ["Dilate", "Dilate"]
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message == (
        "not sent again: its last 2 Dilate attempts ended planning_error: grippers would collide: TCPs 0.030 m apart"
    )


def test_failures_with_other_messages_or_between_successes_are_sent_again():
    other = Outcome(OutcomeStatus.PLANNING_ERROR, "grippers would collide: TCPs 0.029 m apart")
    done = Outcome(OutcomeStatus.DONE)
    backend = _attempts(A.DilateAction(), "upward", 4, outcomes={"Dilate": [COLLIDE, other, COLLIDE, done]})
    assert backend.kinds() == ["Dilate"] * 4
    backend = _attempts(A.DilateAction(), "upward", 4, outcomes={"Dilate": [COLLIDE, done, COLLIDE, COLLIDE]})
    assert backend.kinds() == ["Dilate"] * 4


def test_the_same_refusal_twice_is_not_sent_a_third_time():
    # Compress's bottom point is fixed by the frame; its lift leaves the workspace (a
    # 0.7 m ceiling lowered to 0.5 m), refused before it is sent, the same way each time.
    leaf = A.CompressAction()
    backend = ScriptedBackend(bag_states(), "sideways")
    backend._workspace = dataclasses.replace(backend.workspace, max_height=0.5)
    ctx = make_context(backend)
    leaf.setup(context=ctx)
    for _ in range(4):
        py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    assert [r.outcome.status for r in ctx.executor.records] == [OutcomeStatus.REFUSED] * 2
    assert backend.executed == [] and leaf.feedback_message.startswith(
        "not sent again: its last 2 Compress attempts ended refused"
    )


def test_the_limit_holds_within_a_budget_and_a_new_budget_starts_afresh():
    leaf = A.DilateAction()
    root = ActionBudget(child=py_trees.decorators.Retry(name="loop", child=leaf, num_failures=10))
    backend = ScriptedBackend(bag_states(), "upward", outcomes={"Dilate": [COLLIDE] * 6})
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(context=make_context(backend))
    for _ in range(3):
        tree.tick()
    assert backend.kinds() == ["Dilate"] * 2 and root.spent == 2 and root.status == Status.RUNNING
    root.stop(Status.INVALID)  # the budget starts over on its next tick
    tree.tick()
    assert backend.kinds() == ["Dilate"] * 3


def test_a_missed_compress_is_grasped_again_further_along_the_walk_to_the_centre():
    leaf = A.CompressAction()
    backend = _attempts(leaf, "sideways", 3, outcomes={"Compress": [OutcomeStatus.MISSED_GRASP] * 2})
    first, second, third = (p.point for p in backend.executed)
    d = leaf.regrasp_px()
    assert math.dist(first, second) >= d and math.dist(first, third) >= d and math.dist(second, third) >= d
    centre = grasping.bag_centre(S.seg(bag_states()["sideways"]))
    assert math.dist(third, centre) < math.dist(second, centre) < math.dist(first, centre)
    assert leaf.status == Status.SUCCESS


def test_a_missed_handle_is_shaken_from_the_boundary_instead():
    states = {"h": S.bag_with_handles(handle_centres=((88, 80),)).labels}
    leaf = A.ShakeAction()
    backend = _attempts(leaf, "h", 2, states, outcomes={"Shake": [OutcomeStatus.MISSED_GRASP]})
    first, second = (p.point for p in backend.executed)
    assert math.dist(first, (88, 80)) <= 2 and math.dist(first, second) >= leaf.regrasp_px()
    assert second in {tuple(map(float, p)) for p in grasping._boundary(S.seg(states["h"]).bag.view("uint8"))}


def test_a_missed_rotate_grasps_elsewhere_on_the_bag_with_the_same_turn():
    leaf = A.RotateAction()
    backend = _attempts(leaf, "upward", 2, outcomes={"Rotate": [OutcomeStatus.MISSED_GRASP]})
    first, second = backend.executed
    assert second.gamma == first.gamma and math.dist(first.point, second.point) >= leaf.regrasp_px()
    assert S.seg(bag_states()["upward"]).bag[round(second.point[1]), round(second.point[0])]


def test_a_missed_flip_is_not_sent_again_at_the_same_points():
    # Flip has one rule: the same frame gives the same ends, so the leaf fails unsent.
    leaf = A.FlipAction()
    backend = _attempts(leaf, "flat", 2, outcomes={"Flip": [OutcomeStatus.MISSED_GRASP]})
    assert backend.kinds() == ["Flip"]
    assert leaf.status == Status.FAILURE and leaf.feedback_message.startswith("no grasp point: Flip's rule")


def test_a_missed_grasp_in_another_frame_is_free_to_grasp_anew():
    # The bag moved (the miss pushed it): the rule's point is elsewhere, and sent as it is.
    states = {"flat": S.flat_bag(size=(120, 60)).labels, "moved": S.flat_bag(centre=(168, 128), size=(120, 60)).labels}
    leaf = A.FlipAction()
    backend = ScriptedBackend(states, "flat", outcomes={"Flip": [OutcomeStatus.MISSED_GRASP]})
    leaf.setup(context=make_context(backend))
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    backend.state = "moved"
    py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
    assert backend.kinds() == ["Flip", "Flip"] and leaf.status == Status.SUCCESS
