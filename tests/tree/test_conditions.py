"""Each condition leaf alone, ticked once with py_trees' test helpers over a scripted frame."""

import pytest
from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.tree.leaves.conditions import BagAreaBelow, BagOffCentre, HandlesVisible, OpeningReady, UpwardOpening
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context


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
