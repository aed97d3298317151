"""Each condition leaf alone, ticked once with py_trees' test helpers over a scripted frame."""

from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.params import PAPER, Plausibility
from autobag_bt.tree.decorators import RecentreGuard
from autobag_bt.tree.leaves.actions import CompressAction, LiftAction, RecenterAction, ShakeAction
from autobag_bt.tree.leaves.conditions import BagAreaBelow, BagOffCentre, HandlesVisible, OpeningReady, UpwardOpening
from autobag_bt.tree.loader import load_tree
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context, tick_to_end


def tick(leaf, state: str, states=None):
    backend = ScriptedBackend(states or bag_states(), state)
    leaf.setup(context=make_context(backend))
    py_trees_tick(leaf)
    return leaf


def py_trees_tick(node):
    import py_trees

    py_trees.tests.tick_tree(node, 1, 1, print_snapshot=False)


@pytest.mark.parametrize(("state", "expected"), [("crumpled", Status.SUCCESS), ("flat", Status.FAILURE)])
def test_bag_area_below_s1(state, expected):
    leaf = tick(BagAreaBelow(), state)
    assert leaf.status == expected
    assert "S=" in leaf.feedback_message


def test_bag_area_threshold_is_a_parameter():
    leaf = BagAreaBelow()
    leaf.setup_ports(port_remappings={"threshold": "/thr"})
    import py_trees

    bb = py_trees.blackboard.Client(name="t")
    bb.register_key("/thr", access=py_trees.common.Access.WRITE)
    bb.set("/thr", 0.9)
    tick(leaf, "flat")  # S = 0.74 < 0.9
    assert leaf.status == Status.SUCCESS


@pytest.mark.parametrize(
    ("state", "expected"),
    [("upward", Status.SUCCESS), ("ready", Status.SUCCESS), ("sideways", Status.FAILURE), ("flat", Status.FAILURE)],
)
def test_upward_opening(state, expected):
    assert tick(UpwardOpening(), state).status == expected


@pytest.mark.parametrize(("state", "expected"), [("ready", Status.SUCCESS), ("upward", Status.FAILURE)])
def test_opening_ready(state, expected):
    assert tick(OpeningReady(), state).status == expected


def test_defaults_are_the_papers():
    assert UpwardOpening.INPUT_PORTS["min_hull_area"].default_value == PAPER.thresholds.A1 == 0.15
    assert UpwardOpening.INPUT_PORTS["max_elongation"].default_value == 4.5
    assert OpeningReady.INPUT_PORTS["min_hull_area"].default_value == 0.45
    assert OpeningReady.INPUT_PORTS["max_elongation"].default_value == 2.88
    assert BagAreaBelow.INPUT_PORTS["threshold"].default_value == 0.55


def test_handles_visible():
    states = {"handles": S.bag_with_handles().labels, "none": S.flat_bag().labels}
    assert tick(HandlesVisible(), "handles", states).status == Status.SUCCESS
    assert tick(HandlesVisible(), "none", states).status == Status.FAILURE


def test_bag_off_centre():
    assert tick(BagOffCentre(), "off_centre").status == Status.SUCCESS
    assert tick(BagOffCentre(), "flat").status == Status.FAILURE


def test_conditions_share_one_segmentation_per_frame():
    backend = ScriptedBackend(bag_states(), "upward")
    ctx = make_context(backend)
    leaves = [UpwardOpening(), OpeningReady(), BagAreaBelow()]
    for leaf in leaves:
        leaf.setup(context=ctx)
        leaf.tick_once()
    assert ctx.perception.calls == 1
    assert backend.frames == 1


def test_tick_without_context_says_how_to_fix():
    from autobag_bt.tree.leaves.base import ContextError

    with pytest.raises(ContextError, match="tree.setup\\(context=ctx\\)"):
        UpwardOpening().setup()


# --- implausible frames --------------------------------------------------------------------

GARBAGE = {
    "all_rim": S.all_rim,
    "noise": S.noise,
    "checkerboard": S.checkerboard,
    "one_pixel_bag": S.one_pixel_bag,
    "rim_beside_bag": S.rim_beside_bag,
}
CONDITIONS = [BagAreaBelow, UpwardOpening, OpeningReady, HandlesVisible, BagOffCentre]


@pytest.mark.parametrize("condition", CONDITIONS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("name", sorted(GARBAGE))
def test_every_condition_fails_on_an_implausible_frame_and_says_why(name, condition):
    leaf = tick(condition(), name, {name: GARBAGE[name]().labels})
    assert leaf.status == Status.FAILURE
    assert leaf.feedback_message.startswith("perception invalid: implausible segmentation: ")


def test_a_one_pixel_bag_is_not_a_small_bag():
    leaf = tick(BagAreaBelow(), "dot", {"dot": S.one_pixel_bag().labels})
    assert leaf.status == Status.FAILURE
    assert "bag too small: 1 px" in leaf.feedback_message


def test_an_all_rim_frame_is_no_opening():
    for condition in (UpwardOpening, OpeningReady):
        leaf = tick(condition(), "rim", {"rim": S.all_rim().labels})
        assert leaf.status == Status.FAILURE
        assert "S 6.55 above the maximum 2" in leaf.feedback_message
        assert "A_CH 13.01 above the maximum 2" in leaf.feedback_message


def test_an_opening_check_on_a_frame_without_rim_says_so():
    leaf = tick(UpwardOpening(), "flat")
    assert leaf.status == Status.FAILURE and leaf.feedback_message.endswith(": no rim pixels")


def test_no_bag_in_view_is_still_judged():
    # no bag pixel is a fact about the scene, not a perception failure
    states = {"empty": S.blank()}
    assert tick(BagOffCentre(), "empty", states).feedback_message == "no bag in view"
    assert tick(BagAreaBelow(), "empty", states).status == Status.SUCCESS


TREE = Path(__file__).resolve().parents[2] / "trees" / "autobag.yaml"


def run_tree(labels, max_ticks=2000):
    backend = ScriptedBackend({"garbage": labels}, "garbage")  # every frame the same garbage
    ctx = make_context(backend)
    tree = py_trees.trees.BehaviourTree(load_tree(str(TREE)))
    tree.setup(context=ctx)
    tick_to_end(tree, ctx, max_ticks)
    return tree, backend, ctx


@pytest.mark.parametrize("name", sorted(GARBAGE))
def test_the_tree_does_not_open_insert_and_lift_on_garbage(name):
    tree, backend, ctx = run_tree(GARBAGE[name]().labels)
    assert tree.root.status in (Status.SUCCESS, Status.FAILURE)
    assert "InsertObjects" not in backend.kinds()
    assert ctx.flags.gave_up is not None  # whatever was lifted, the run is no success
    nodes = {n.name: n for n in tree.root.iterate()}
    assert nodes["Initial opening?"].feedback_message.startswith("perception invalid: ")
    # Stage 1 never took garbage for a small bag (a one-pixel bag drew 15 Shakes to expand)
    assert not [r for r in ctx.executor.records if r.node == "Shake to expand"]
    # No leaf acts on a frame it cannot trust: only the formal lift moves (no grasp, no Recenter).
    assert set(backend.kinds()) <= {"Lift"}


@pytest.mark.parametrize("name", sorted(GARBAGE))
def test_an_action_or_the_guard_sends_nothing_on_an_implausible_frame(name):
    states = {"garbage": GARBAGE[name]().labels}
    for leaf in (ShakeAction(), CompressAction(), RecenterAction(), RecentreGuard(child=ShakeAction())):
        backend = ScriptedBackend(states, "garbage")
        leaf.setup(context=make_context(backend))
        for n in leaf.iterate():
            n.setup(context=leaf.context)
        py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
        assert leaf.status == Status.FAILURE and backend.kinds() == []
        assert "perception invalid: implausible segmentation" in " ".join(n.feedback_message for n in leaf.iterate())
    lift = LiftAction()  # chosen from nothing in the frame: it still runs
    backend = ScriptedBackend(states, "garbage")
    lift.setup(context=make_context(backend))
    py_trees.tests.tick_tree(lift, 1, 1, print_snapshot=False)
    assert backend.kinds() == ["Lift"]


def test_the_context_judges_plausibility_by_its_own_parameters():
    backend = ScriptedBackend(bag_states(), "crumpled")
    strict = PAPER.replace("plausibility", max_area_ratio=0.1)
    assert isinstance(strict.plausibility, Plausibility)
    assert make_context(backend).metrics().plausible
    ctx = make_context(backend, params=strict)
    m = ctx.metrics()
    assert not m.plausible and "above the maximum 0.1" in m.reason
