"""RecentreGuard and ActionBudget on small trees, tick by tick."""

import py_trees
from py_trees.common import Status

from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.tree.decorators import ActionBudget, RecentreGuard
from autobag_bt.tree.leaves.actions import ShakeAction
from tests import segmentations as S
from tests.doubles import ScriptedBackend, bag_states, make_context


def setup(root, backend, threaded=False):
    ctx = make_context(backend, threaded=threaded)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(context=ctx)
    return tree, ctx


def budget(n, child):
    b = ActionBudget(child=child)
    b.setup_ports(port_remappings={"max_actions": f"{py_trees.ports.CONST_PREFIX}{n}"})
    return b


def test_guard_recentres_an_off_centre_bag_first():
    backend = ScriptedBackend(bag_states(), "off_centre", transitions={"Recenter": "crumpled"})
    guard = RecentreGuard(child=ShakeAction())
    tree, _ = setup(guard, backend)
    tree.tick()
    assert backend.kinds() == ["Recenter", "Shake"]
    assert guard.status == Status.SUCCESS
    assert guard.recentred == 1


def test_guard_stops_recentring_after_failed_recenters_with_nothing_between():
    # The child fails without acting (as Rotate does once the opening is lost) and each
    # Recenter faults: without the cap every pass of a loop above recentres again.
    backend = ScriptedBackend(bag_states(), "off_centre", outcomes={"Recenter": [OutcomeStatus.FAULT] * 10})
    guard = RecentreGuard(child=py_trees.behaviours.Failure())
    tree, _ = setup(guard, backend)
    for _ in range(6):
        tree.tick()
    assert backend.kinds() == ["Recenter", "Recenter"]
    assert "2 Recenters in a row failed" in guard.feedback_message
    # Another primitive in between earns the next Recenter its try.
    shake = RecentreGuard(child=ShakeAction())
    tree2, ctx2 = setup(shake, backend)
    ctx2.executor.records.extend(tree.root.ctx.executor.records)
    tree2.tick()
    assert backend.kinds() == ["Recenter", "Recenter", "Shake"]
    tree2.tick()
    assert backend.kinds() == ["Recenter", "Recenter", "Shake", "Recenter", "Shake"]


def test_guard_leaves_a_centred_bag_alone():
    backend = ScriptedBackend(bag_states(), "crumpled")
    guard = RecentreGuard(child=ShakeAction())
    tree, _ = setup(guard, backend)
    tree.tick()
    assert backend.kinds() == ["Shake"]
    assert guard.recentred == 0


def test_guard_is_running_while_recenter_runs_then_runs_child():
    backend = ScriptedBackend(bag_states(), "off_centre", transitions={"Recenter": "crumpled"})
    guard = RecentreGuard(child=ShakeAction())
    tree, ctx = setup(guard, backend, threaded=True)
    for _ in range(200):
        tree.tick()
        if guard.status != Status.RUNNING:
            break
        ctx.executor.active and ctx.executor.active.wait(1.0)
    ctx.executor.close()
    assert backend.kinds() == ["Recenter", "Shake"]
    assert guard.status == Status.SUCCESS


def test_budget_stops_after_max_actions_and_flags_it():
    backend = ScriptedBackend(bag_states(), "crumpled")
    root = budget(3, py_trees.decorators.Repeat(name="forever", child=ShakeAction(), num_success=100))
    tree, ctx = setup(root, backend)
    for _ in range(10):
        tree.tick()
        if root.status != Status.RUNNING:
            break
    assert backend.kinds() == ["Shake"] * 3
    assert root.status == Status.FAILURE
    assert ctx.flags.budget_exhausted is True
    assert root.decorated.status != Status.RUNNING  # the child ended (its refused Shake failed it)


def test_budget_refuses_an_action_starting_in_the_same_tick():
    backend = ScriptedBackend(bag_states(), "crumpled")
    seq = py_trees.composites.Sequence(
        name="four", memory=True, children=[ShakeAction(name=f"Shake {i}") for i in range(4)]
    )
    root = budget(3, seq)
    tree, ctx = setup(root, backend)
    tree.tick()
    assert len(backend.executed) == 3
    assert root.status == Status.FAILURE
    assert "spent" in seq.children[3].feedback_message


def test_recenter_is_not_counted():
    backend = ScriptedBackend(
        bag_states(), "off_centre", transitions={"Recenter": "crumpled", "Shake": ["off_centre", "crumpled"]}
    )
    seq = py_trees.composites.Sequence(
        name="two",
        memory=True,
        children=[RecentreGuard(name=f"guard {i}", child=ShakeAction(name=f"Shake {i}")) for i in range(2)],
    )
    root = budget(2, seq)
    tree, ctx = setup(root, backend)
    tree.tick()
    assert backend.kinds() == ["Recenter", "Shake", "Recenter", "Shake"]
    assert root.status == Status.SUCCESS
    assert root.spent == 2
    assert not ctx.flags.budget_exhausted


def test_a_refused_primitive_does_not_spend_the_budget():
    from autobag_bt.tree.leaves.actions import FoldAction

    edge = {"edge": S.flat_bag(centre=(225, 128), size=(50, 40)).labels}
    backend = ScriptedBackend(edge, "edge")
    root = budget(2, FoldAction())  # 28 cm outward from the right edge leaves the table: refused
    tree, ctx = setup(root, backend)
    tree.tick()
    assert backend.executed == [] and root.spent == 0
    assert ctx.executor.records[0].outcome.status.value == "refused" and not ctx.executor.records[0].counted


def test_guard_does_not_recentre_for_an_action_the_budget_will_refuse():
    backend = ScriptedBackend(bag_states(), "off_centre", transitions={"Recenter": "crumpled", "Shake": "off_centre"})
    seq = py_trees.composites.Sequence(
        name="two",
        memory=True,
        children=[RecentreGuard(name=f"guard {i}", child=ShakeAction(name=f"Shake {i}")) for i in range(2)],
    )
    root = budget(1, seq)
    tree, _ = setup(root, backend)
    tree.tick()
    assert backend.kinds() == ["Recenter", "Shake"]  # no Recenter before the refused second Shake


def test_halting_the_guard_cancels_its_recenter():
    backend = ScriptedBackend(bag_states(), "off_centre", block=True)
    guard = RecentreGuard(child=ShakeAction())
    tree, ctx = setup(guard, backend, threaded=True)
    tree.tick()
    assert backend.started.wait(2.0) and guard.status == Status.RUNNING
    guard.stop(Status.INVALID)
    outcome = guard.recenter.wait(2.0)
    ctx.executor.close()
    assert outcome is not None and outcome.status.value == "cancelled"
    assert backend.kinds() == ["Recenter"]


def test_budget_ends_the_child_when_the_bag_is_out_of_reach():
    from autobag_bt.tree.leaves.actions import FoldAction

    edge = {"edge": S.flat_bag(centre=(225, 128), size=(50, 40)).labels}
    backend = ScriptedBackend(edge, "edge")  # every Fold from the right edge leaves the table: refused
    # A loop that would go on through refusals, which cost nothing.
    loop = py_trees.decorators.Retry(name="retry", child=FoldAction(), num_failures=1000)
    root = budget(15, loop)
    tree, ctx = setup(root, backend)
    for _ in range(50):
        tree.tick()
        if root.status != Status.RUNNING:
            break
    assert root.status == Status.FAILURE
    assert len(ctx.executor.records) == 4 and backend.executed == []  # max_refused (4) in a row, then halted
    assert ctx.flags.out_of_reach is True and not ctx.flags.budget_exhausted
    assert "out of reach" in root.feedback_message


def test_a_leaf_that_withholds_a_refused_primitive_still_lets_the_budget_see_the_bag_out_of_reach():
    from autobag_bt.robot.workspace import Workspace
    from autobag_bt.tree.leaves.actions import CompressAction

    backend = ScriptedBackend(bag_states(), "flat")
    backend._workspace = Workspace(max_height=0.3)  # each Compress (lifting to 0.6 m) is refused
    loop = py_trees.decorators.Retry(name="retry", child=CompressAction(), num_failures=1000)
    root = budget(15, loop)
    tree, ctx = setup(root, backend)
    for _ in range(50):
        tree.tick()
        if root.status != Status.RUNNING:
            break
    # Two refusals, then the leaf withholds the same Compress: those count toward max_refused (4).
    assert [r.outcome.status for r in ctx.executor.records] == [OutcomeStatus.REFUSED] * 2
    assert root.status == Status.FAILURE and ctx.flags.out_of_reach is True
    assert "4 primitives in a row refused" in root.feedback_message
