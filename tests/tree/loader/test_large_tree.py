"""A tree of 61 nodes, half of them through a subtree, loads and validates whole.

How fast: ``python benchmarks/load_and_metrics.py`` (a timed test here failed on a busy
shared machine while nothing was wrong).
"""

from __future__ import annotations

from autobag_bt.tree.loader import load_tree, validate_file
from tests.big_tree import GROUPS, sixty_one_node_tree


def test_sixty_one_node_tree_loads_and_validates_whole(tmp_path):
    path = tmp_path / "big.yaml"
    sixty_one_node_tree(path)
    root = load_tree(path)
    assert len(list(root.iterate())) == 6 * GROUPS + 1
    names = {n.name for n in root.iterate()}
    assert {f"Guarded {i}" for i in range(GROUPS)} <= names  # each subtree use kept its name
    assert validate_file(path) == []
