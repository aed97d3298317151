"""A generated tree of 61 real nodes, half of them through a subtree (loader tests, benchmark)."""

from __future__ import annotations

from pathlib import Path

GROUPS = 10


def sixty_one_node_tree(path: Path) -> None:
    """Write Sequence -> 10 x Selector(Guard->Rotate, OpeningReady, Inverter->BagAreaBelow): 61 nodes."""
    lines = [
        "version: 1",
        "parameters: {A2: 0.45, E2: 2.88, S1: 0.55}",
        "subtrees:",
        "  guarded: {type: RecentreGuard, child: {type: Rotate, mode: align_minor_axis}}",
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
            f"        - {{type: OpeningReady, name: Ready {i}, min_hull_area: $A2, max_elongation: $E2}}",
            "        - type: Inverter",
            f"          name: Not {i}",
            f"          child: {{type: BagAreaBelow, name: Small {i}, threshold: $S1}}",
        ]
    path.write_text("\n".join(lines) + "\n")
