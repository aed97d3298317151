"""The decision thresholds of a tree: the inputs of its condition nodes, as a trial ran them.

S1 (:class:`~autobag_bt.tree.leaves.conditions.BagAreaBelow`), A1 and E1
(:class:`~autobag_bt.tree.leaves.conditions.UpwardOpening`), A2 and E2
(:class:`~autobag_bt.tree.leaves.conditions.OpeningReady`) are read from the loaded tree,
its ``--set`` overrides applied. :func:`run_record` is what ``result.json`` records under
``thresholds`` when a trial starts (:func:`~autobag_bt.trial.compose.run_trial`), so a
report reads the thresholds the trial decided on, wherever it is made and whatever
became of the tree file since.
"""

from __future__ import annotations

from typing import Any

import py_trees

from autobag_bt.params import PAPER
from autobag_bt.tree.leaves.conditions import BagAreaBelow, OpeningReady, UpwardOpening

THRESHOLD_NAMES = ("S1", "A1", "E1", "A2", "E2")
"""The thresholds, in the flowchart's order."""
PORTS: dict[type, tuple[tuple[str, str], ...]] = {
    BagAreaBelow: (("S1", "threshold"),),
    UpwardOpening: (("A1", "min_hull_area"), ("E1", "max_elongation")),
    OpeningReady: (("A2", "min_hull_area"), ("E2", "max_elongation")),
}
"""The condition node classes and the input port each threshold is."""


def paper_values() -> dict[str, float]:
    """The paper's thresholds (:data:`~autobag_bt.params.PAPER`)."""
    t = PAPER.thresholds
    return {name: float(getattr(t, name)) for name in THRESHOLD_NAMES}


def of_tree(root: py_trees.behaviour.Behaviour) -> tuple[dict[str, float], list[str]]:
    """The thresholds a tree's condition nodes test, and notes on them.

    A threshold no node tests is the paper's, and a note says so; where the tree's nodes
    differ on one, the first in tree order is given, and a note lists them all.
    """
    values = paper_values()
    seen: dict[str, list[float]] = {}
    for node in root.iterate():
        for cls, pairs in PORTS.items():
            if isinstance(node, cls):
                for name, port in pairs:
                    seen.setdefault(name, []).append(float(node.get_input(port)))
    notes = []
    for name, vs in seen.items():
        values[name] = vs[0]
        if len(set(vs)) > 1:
            notes.append(f"{name}: the tree's nodes differ ({', '.join(f'{v:g}' for v in vs)}); the first is shown")
    missing = [n for n in THRESHOLD_NAMES if n not in seen]
    if missing:
        notes.append(f"{', '.join(missing)}: no node of the tree tests it; the paper's value is shown")
    return values, notes


def run_record(root: py_trees.behaviour.Behaviour) -> dict[str, Any]:
    """What ``result.json`` records of a tree's thresholds: ``{"values": {name: value}, "notes": [...]}``."""
    values, notes = of_tree(root)
    return {"values": values, "notes": notes}
