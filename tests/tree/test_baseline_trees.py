"""The Table I tier-2 baselines as trees: ``trees/baselines/side_ins.yaml`` and ``handles.yaml``.

Each file validates and builds; on the scripted backend each sends its baseline's primitives
in the Supplement's order and goes to the formal lift when its opening step fails.
"""

from pathlib import Path

import py_trees
import pytest

from autobag_bt.cli import main
from autobag_bt.primitives import Arm
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.tree.loader import load_tree, validate_file
from autobag_bt.trial import paper_tables as paper
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context, tick_to_end

TREES = Path(__file__).resolve().parents[2] / "trees" / "baselines"
SIDE_INS, HANDLES = TREES / "side_ins.yaml", TREES / "handles.yaml"


def states():
    return {**bag_states(), "lying": S.lying_bag().labels, "handles": S.bag_with_handles().labels}


def run_tree(path, backend):
    ctx = make_context(backend)
    tree = py_trees.trees.BehaviourTree(load_tree(str(path)))
    tree.setup(context=ctx)
    tick_to_end(tree, ctx, 1000)
    return tree, ctx


@pytest.mark.parametrize("path", [SIDE_INS, HANDLES], ids=lambda p: p.stem)
def test_the_baseline_trees_validate_draw_and_map_to_the_papers_methods(path, capsys):
    assert validate_file(str(path)) == []
    assert main(["validate", str(path)]) == 0
    assert main(["dot", str(path)]) == 0
    assert "digraph" in capsys.readouterr().out
    assert paper.paper_method(path.stem) == {"side_ins": paper.SIDE_INS, "handles": paper.HANDLES}[path.stem]


def test_side_ins_pulls_the_top_layer_inserts_both_objects_from_the_side_then_lifts():
    backend = ScriptedBackend(states(), "lying")
    backend.holding = frozenset({Arm.LEFT})  # the pulling gripper keeps the top layer
    tree, ctx = run_tree(SIDE_INS, backend)
    assert backend.kinds() == ["PinPull", "SideInsert", "SideInsert", "PinPull", "Lift"]
    side_pull, _, _, lift_pull, _ = backend.executed
    assert side_pull.pull_arm is Arm.LEFT and side_pull.pin[0] < side_pull.pull[0]  # far rim pinned, inward pulled
    assert lift_pull.pull_arm is Arm.RIGHT and lift_pull.pin is None  # the left pins by holding
    assert [p.first_object for p in backend.executed[1:3]] == [0, 1]
    assert tree.root.status == py_trees.common.Status.SUCCESS and ctx.flags.gave_up is None


def test_side_ins_goes_to_the_lift_when_the_pull_misses():
    backend = ScriptedBackend(states(), "lying", outcomes={"PinPull": [OutcomeStatus.MISSED_GRASP]})
    _, ctx = run_tree(SIDE_INS, backend)
    assert "SideInsert" not in backend.kinds() and backend.kinds()[-1] == "Lift"
    assert ctx.flags.gave_up is not None


def test_handles_flings_then_inserts_both_objects_while_the_left_holds_then_lifts():
    backend = ScriptedBackend(states(), "handles", transitions={"HandleFling": "ready"})
    backend.holding = frozenset({Arm.LEFT})  # after the first insertion the right has let go
    tree, ctx = run_tree(HANDLES, backend)
    assert backend.kinds() == ["HandleFling", "HeldInsert", "HeldInsert", "Lift"]  # the left's Pin-Pull skipped
    assert all(p.release_arm is Arm.RIGHT for p in backend.executed[1:3])
    assert tree.root.status == py_trees.common.Status.SUCCESS and ctx.flags.gave_up is None


def test_handles_without_an_opening_after_the_fling_gives_up_and_lifts():
    backend = ScriptedBackend(states(), "handles", transitions={"HandleFling": "flat"})
    backend.holding = frozenset(Arm)
    _, ctx = run_tree(HANDLES, backend)
    assert backend.kinds() == ["HandleFling", "Lift"]
    assert ctx.flags.gave_up is not None
