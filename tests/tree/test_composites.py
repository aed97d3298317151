"""RandomChoice: one child drawn per start from the context's seeded generator."""

from collections import Counter

import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.tree.composites import RandomChoice
from autobag_bt.tree.leaves.base import ContextError
from autobag_bt.tree.loader import load_tree
from autobag_bt.tree.nodes import NodeKind, get_node_type
from tests.doubles import ScriptedBackend, bag_states, make_context


def choice(seed: int, children=None) -> tuple[RandomChoice, py_trees.trees.BehaviourTree]:
    kids = children or [py_trees.behaviours.Success(name=f"c{i}") for i in range(3)]
    node = RandomChoice("choice", kids)
    tree = py_trees.trees.BehaviourTree(node)
    tree.setup(context=make_context(ScriptedBackend(bag_states(), "flat"), seed=seed))
    return node, tree


def draws(seed: int, n: int = 30) -> list[str]:
    node, tree = choice(seed)
    for _ in range(n):
        tree.tick()
    return node.draws


def test_the_same_seed_draws_the_same_children():
    assert draws(3) == draws(3)
    assert draws(3) != draws(4)


def test_draws_are_uniform_over_the_children():
    counts = Counter(draws(0, n=600))
    assert set(counts) == {"c0", "c1", "c2"}
    assert all(150 < c < 250 for c in counts.values()), counts


def test_only_the_drawn_child_is_ticked_and_its_status_is_the_nodes():
    kids = [py_trees.behaviours.Failure(name="fail"), py_trees.behaviours.Success(name="ok")]
    node, tree = choice(1, kids)
    for _ in range(20):
        tree.tick()
        drawn = node.draws[-1]
        expected = Status.FAILURE if drawn == "fail" else Status.SUCCESS
        assert node.status == expected
        other = kids[1] if drawn == "fail" else kids[0]
        assert other.status == Status.INVALID


def test_a_running_child_is_ticked_on_without_a_new_draw():
    running = py_trees.behaviours.StatusQueue(
        name="slow", queue=[Status.RUNNING, Status.RUNNING, Status.SUCCESS], eventually=Status.SUCCESS
    )
    node, tree = choice(0, [running])
    for _ in range(3):
        tree.tick()
    assert node.draws == ["slow"]
    assert node.status == Status.SUCCESS
    tree.tick()
    assert node.draws == ["slow", "slow"]


def test_halting_stops_the_running_child():
    running = py_trees.behaviours.Running(name="forever")
    node, tree = choice(0, [running])
    tree.tick()
    assert running.status == Status.RUNNING
    node.stop(Status.INVALID)
    assert running.status == Status.INVALID


def test_ticking_without_a_context_says_how_to_set_it_up():
    node = RandomChoice("choice", [py_trees.behaviours.Success()])
    with pytest.raises(ContextError, match="setup"):
        next(node.tick())


def test_registered_as_a_composite_and_loads_from_yaml(tmp_path):
    assert get_node_type("RandomChoice").kind is NodeKind.COMPOSITE
    f = tmp_path / "t.yaml"
    f.write_text(
        "version: 1\ntree:\n  type: RandomChoice\n  name: pick\n  children:\n"
        "    - {type: Success, name: a}\n    - {type: Failure, name: b}\n"
    )
    root = load_tree(str(f))
    assert isinstance(root, RandomChoice)
    assert [c.name for c in root.children] == ["a", "b"]
