"""trees/autobag.yaml driven by the scripted backend follows the AutoBag flowchart (Fig. 4)."""

from pathlib import Path

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.tree.loader import load_tree
from tests.doubles import ScriptedBackend, bag_states, make_context, tick_to_end

TREE = Path(__file__).resolve().parents[2] / "trees" / "autobag.yaml"
LIFT = ["PinPull", "PinPull", "Lift"]
FINISH = ["InsertObjects", "InsertObjects", *LIFT]  # one object per action


def run(initial, transitions, max_ticks=500, threaded=False, **kw):
    backend = ScriptedBackend(bag_states(), initial, transitions=transitions, **kw)
    ctx = make_context(backend, threaded=threaded)
    tree = py_trees.trees.BehaviourTree(load_tree(str(TREE)))
    tree.setup(context=ctx)
    tick_to_end(tree, ctx, max_ticks)
    return tree, backend, ctx


def test_initial_opening_skips_stage_1():
    tree, backend, _ = run("upward", {"Rotate": "upward", "Dilate": "ready"})
    assert backend.kinds() == ["Rotate", "Dilate", *FINISH]
    assert tree.root.status == Status.SUCCESS


@pytest.mark.parametrize("threaded", [False, True], ids=["instant", "threaded"])
def test_stage_1_loop_shakes_small_bags_and_resets_after_a_failed_flip(threaded):
    transitions = {
        "Shake": "flat",
        "Compress": "flat",
        "Flip": ["sideways", "upward"],
        "Rotate": "upward",
        "Dilate": "ready",
    }
    tree, backend, _ = run("crumpled", transitions, max_ticks=5000, threaded=threaded)
    assert backend.kinds() == [
        "Shake",  # S < S1: shake to expand
        "Compress",
        "Flip",  # lands sideways: A_CH < A1
        "Shake",  # reset
        "Compress",
        "Flip",  # upward opening
        "Rotate",
        "Dilate",
        *FINISH,
    ]
    assert tree.root.status == Status.SUCCESS


def test_stage_2_repeats_rotate_and_dilate_until_ready():
    tree, backend, _ = run("upward", {"Rotate": "upward", "Dilate": ["upward", "upward", "ready"]})
    assert backend.kinds() == ["Rotate", "Dilate"] * 3 + FINISH


def test_a_rotate_that_leaves_the_opening_ready_is_not_followed_by_dilate():
    tree, backend, ctx = run("upward", {"Rotate": "ready", "Dilate": "upward"})
    assert backend.kinds() == ["Rotate", *FINISH]
    assert tree.root.status == Status.SUCCESS


def test_the_check_before_dilate_sees_the_state_after_recentring():
    # Rotate throws the bag off centre; the Dilate's guard recentres, which leaves it ready.
    tree, backend, _ = run("upward", {"Rotate": "off_centre", "Recenter": "ready", "Dilate": "upward"})
    assert backend.kinds() == ["Rotate", "Recenter", *FINISH]


def test_a_rotate_that_leaves_the_opening_ready_off_centre_is_not_followed_by_recentring():
    # A Recenter carries the bag and can close the opening again: insert where it is.
    tree, backend, ctx = run("upward", {"Rotate": "ready_off_centre", "Recenter": "upward", "Dilate": "upward"})
    assert backend.kinds() == ["Rotate", *FINISH]
    # The premise: that state is ready and off centre (the guard would recentre it).
    seg = Segmentation(bag_states()["ready_off_centre"], index=0)
    assert grasping.bag_offset(seg, ctx.camera) > PAPER.thresholds.off_centre


def test_a_failed_second_insertion_still_lifts_the_bag_with_the_first_object():
    tree, backend, ctx = run(
        "upward",
        {"Rotate": "upward", "Dilate": "ready"},
        outcomes={"InsertObjects": [OutcomeStatus.DONE, OutcomeStatus.FAULT]},
    )
    assert backend.kinds() == ["Rotate", "Dilate", "InsertObjects", "InsertObjects", *LIFT]
    assert [p.first_object for p in backend.executed if p.kind == "InsertObjects"] == [0, 1]
    assert "object not inserted" in ctx.flags.gave_up


def test_budget_exhaustion_goes_to_the_formal_lift():
    tree, backend, ctx = run("flat", {"Shake": "flat", "Compress": "flat", "Flip": "sideways"})
    kinds = backend.kinds()
    assert kinds[-3:] == LIFT
    assert "InsertObjects" not in kinds
    assert len(kinds) - 3 == 15  # exactly T = 15 actions before the lift
    assert ctx.flags.budget_exhausted is True
    assert kinds[:4] == ["Compress", "Flip", "Shake", "Compress"]


def test_recentring_interleaves_without_counting():
    transitions = {
        "Recenter": "flat",
        "Shake": "off_centre",  # every shake throws the bag off centre
        "Compress": "flat",
        "Flip": "sideways",
    }
    tree, backend, ctx = run("off_centre", transitions)
    kinds = backend.kinds()
    assert kinds[0] == "Recenter"  # guard before the first guarded action
    counted = [k for k in kinds if k != "Recenter"]
    assert kinds.count("Recenter") >= 2
    assert len(counted) - 3 == 15  # Recenter did not eat into the budget
    for i, k in enumerate(kinds[:-4]):  # the last shake is followed by the lift
        if k == "Shake":
            # the bag was off centre after every shake: the next guarded action recentred first
            assert kinds[i + 1] == "Recenter"


def test_the_fifteenth_action_may_still_open_the_bag():
    # four Stage-1 rounds (Compress, Flip, Shake) = 12, then Compress (13), Flip up (14),
    # Rotate (15) leaves the opening ready: the tree looks once more and inserts.
    transitions = {
        "Compress": "flat",
        "Flip": ["sideways"] * 4 + ["upward"],
        "Shake": "flat",
        "Rotate": "ready",
    }
    tree, backend, ctx = run("flat", transitions)
    kinds = backend.kinds()
    assert kinds[: -len(FINISH)] == ["Compress", "Flip", "Shake"] * 4 + ["Compress", "Flip", "Rotate"]
    assert kinds[-len(FINISH) :] == FINISH
    assert not ctx.flags.budget_exhausted and ctx.flags.gave_up is None


def test_a_lost_opening_in_stage_2_falls_back_to_stage_1():
    # Dilate destroys the rim ("flat": no rim, so Rotate has nothing to align); the tree
    # starts over and Stage 1 (Compress + Flip) brings an opening back.
    transitions = {"Rotate": "upward", "Dilate": ["flat", "ready"], "Compress": "flat", "Flip": "upward"}
    tree, backend, _ = run("upward", transitions)
    assert backend.kinds() == ["Rotate", "Dilate", "Compress", "Flip", "Rotate", "Dilate", *FINISH]
    assert tree.root.status == Status.SUCCESS
