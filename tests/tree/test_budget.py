"""The budget protocol a leaf asks before acting: ActionBudget implements it, asking changes nothing."""

import py_trees

from autobag_bt.primitives import Recenter, Shake
from autobag_bt.tree.budget import Budget, budgets_above
from autobag_bt.tree.decorators import ActionBudget
from autobag_bt.tree.leaves.actions import ShakeAction
from tests.doubles import ScriptedBackend, bag_states, make_context

SHAKE = Shake(point=(128.0, 128.0))


def budget(n, child, name=""):
    b = ActionBudget(child=child, name=name)
    b.setup_ports(port_remappings={"max_actions": f"{py_trees.ports.CONST_PREFIX}{n}"})
    return b


def test_action_budget_is_a_budget_and_leaves_find_every_one_above_nearest_first():
    leaf = ShakeAction()
    inner = budget(3, leaf, "inner")
    outer = budget(15, py_trees.composites.Sequence("seq", memory=True, children=[inner]), "outer")
    assert isinstance(inner, Budget)
    assert [b.name for b in budgets_above(leaf)] == ["inner", "outer"]
    assert budgets_above(outer) == []


def test_asking_a_spent_budget_changes_nothing_and_refusing_is_said_apart():
    b = budget(1, ShakeAction())
    tree = py_trees.trees.BehaviourTree(b)
    tree.setup(context=make_context(ScriptedBackend(bag_states(), "crumpled"), threaded=False))
    b.initialise()
    b.spend(SHAKE)
    assert b.remaining == 0
    for _ in range(5):
        assert not b.allows(SHAKE)
        assert b.allows(Recenter(point=(128.0, 128.0)))  # never counted
    assert b.refusals == 0 and b.describe() == "1/1 actions"
    b.refuse(SHAKE)
    assert b.refusals == 1
    b.refund(SHAKE)
    assert b.remaining == 1 and b.allows(SHAKE)
