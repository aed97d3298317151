"""trees/autobag.yaml driven by the scripted backend follows the AutoBag flowchart (Fig. 4)."""

from pathlib import Path

import py_trees
from py_trees.common import Status

from autobag_bt.loader import load_tree
from tests.doubles import ScriptedBackend, bag_states, make_context

TREE = Path(__file__).resolve().parents[1] / "trees" / "autobag.yaml"
LIFT = ["PinPull", "PinPull", "Lift"]
FINISH = ["InsertObjects", *LIFT]


def run(initial, transitions, max_ticks=500, **kw):
    backend = ScriptedBackend(bag_states(), initial, transitions=transitions, **kw)
    ctx = make_context(backend)
    tree = py_trees.trees.BehaviourTree(load_tree(str(TREE)))
    tree.setup(context=ctx)
    for _ in range(max_ticks):
        tree.tick()
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            break
    return tree, backend, ctx


def test_initial_opening_skips_stage_1():
    tree, backend, _ = run("upward", {"Rotate": "upward", "Dilate": "ready"})
    assert backend.kinds() == ["Rotate", "Dilate", *FINISH]
    assert tree.root.status == Status.SUCCESS


def test_stage_1_loop_shakes_small_bags_and_resets_after_a_failed_flip():
    transitions = {
        "Shake": "flat",
        "Compress": "flat",
        "Flip": ["sideways", "upward"],
        "Rotate": "upward",
        "Dilate": "ready",
    }
    tree, backend, _ = run("crumpled", transitions)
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


def test_budget_exhaustion_goes_to_the_formal_lift():
    tree, backend, ctx = run("flat", {"Shake": "flat", "Compress": "flat", "Flip": "sideways"})
    kinds = backend.kinds()
    assert kinds[-3:] == LIFT
    assert "InsertObjects" not in kinds
    assert len(kinds) - 3 == 15  # exactly T = 15 actions before the lift
    assert ctx.flags.get("budget_exhausted") is True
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
