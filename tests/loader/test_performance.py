"""Loading and validating a tree of about 60 nodes is fast (well under 100 ms)."""

from __future__ import annotations

import time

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


def best_of(runs: int, function, *args) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        function(*args)
        times.append(time.perf_counter() - start)
    return min(times)


def test_sixty_node_tree_loads_in_well_under_100_ms(probes, tmp_path):
    path = tmp_path / "big.yaml"
    sixty_one_node_tree(path)
    root = load_tree(path)
    assert len(list(root.iterate())) == 6 * GROUPS + 1
    validate_s = best_of(5, validate_file, path)
    load_s = best_of(5, load_tree, path)
    print(f"\n61-node tree: validate_file {validate_s * 1e3:.1f} ms, load_tree {load_s * 1e3:.1f} ms (best of 5)")
    assert validate_s < 0.1
    assert load_s < 0.1
