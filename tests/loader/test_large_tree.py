"""A tree of 61 nodes, half of them through a subtree, loads and validates whole.

How fast: ``python benchmarks/load_and_metrics.py`` (a timed test here failed on a busy
shared machine while nothing was wrong).
"""

from __future__ import annotations

from autobag_bt.loader import load_tree, validate_file

GROUPS = 10


def sixty_one_node_tree(path) -> None:
    """Write Sequence -> 10 x Selector(Guard->Leaf, Check, Inverter->Leaf): 61 nodes, half through a subtree."""
    lines = [
        "version: 1",
        "parameters: {GAIN: 0.5, THRESHOLD: 0.25}",
        "subtrees:",
        "  guarded: {type: ProbeGuard, limit: 3, child: {type: ProbeLeaf, name: Leaf, gain: $GAIN, mode: slow}}",
        "tree:",
        "  type: Sequence",
        "  name: Root",
        "  memory: true",
        "  children:",
    ]
    for i in range(GROUPS):
        lines += [
            "    - type: Selector",
            f"      name: Group {i}",
            "      memory: false",
            "      children:",
            f"        - {{subtree: guarded, name: Guarded {i}}}",
            f"        - {{type: ProbeCheck, name: Check {i}, value: '{{area}}', threshold: $THRESHOLD}}",
            "        - type: Inverter",
            f"          name: Not {i}",
            f"          child: {{type: ProbeLeaf, name: Leaf {i}, gain: 0.{i}, count: {i + 1}, label: l{i}.x}}",
        ]
    path.write_text("\n".join(lines) + "\n")


def test_sixty_one_node_tree_loads_and_validates_whole(probes, tmp_path):
    path = tmp_path / "big.yaml"
    sixty_one_node_tree(path)
    root = load_tree(path)
    assert len(list(root.iterate())) == 6 * GROUPS + 1
    names = {n.name for n in root.iterate()}
    assert {f"Guarded {i}" for i in range(GROUPS)} <= names  # each subtree use kept its name
    assert validate_file(path) == []
