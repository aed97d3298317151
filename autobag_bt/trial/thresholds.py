"""The decision thresholds of a tree: the inputs of its condition nodes, as a trial ran them.

S1 (:class:`~autobag_bt.tree.leaves.conditions.BagAreaBelow`), A1 and E1
(:class:`~autobag_bt.tree.leaves.conditions.UpwardOpening`), A2 and E2
(:class:`~autobag_bt.tree.leaves.conditions.OpeningReady`) are read from the loaded tree,
its ``--set`` overrides applied, with the hull each opening check measures (its
``source``: ``rim``, the paper's A_CH and E_CH; ``bag``, the whole bag's hull, AB-P's).
:func:`run_record` is what ``result.json`` records under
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
HULLED = ("A1", "E1", "A2", "E2")
"""The thresholds of an opening check, which measures one hull (its ``source``)."""


def paper_values() -> dict[str, float]:
    """The paper's thresholds (:data:`~autobag_bt.params.PAPER`)."""
    t = PAPER.thresholds
    return {name: float(getattr(t, name)) for name in THRESHOLD_NAMES}


def rim_hulls() -> dict[str, str]:
    """Every opening threshold on the rim's hull (the paper's, and a tree's without ``source``)."""
    return dict.fromkeys(HULLED, "rim")


def of_tree(root: py_trees.behaviour.Behaviour) -> tuple[dict[str, float], dict[str, str], list[str]]:
    """The thresholds a tree's condition nodes test, the hull each of A1, E1, A2, E2 is of, and notes.

    A threshold no node tests is the paper's (on the rim's hull), and a note says so;
    where the tree's nodes differ on a threshold or a hull, the first in tree order is
    given, and a note lists them all.
    """
    values, hulls = paper_values(), rim_hulls()
    seen: dict[str, list[float]] = {}
    sources: dict[str, list[str]] = {}
    for node in root.iterate():
        for cls, pairs in PORTS.items():
            if isinstance(node, cls):
                for name, port in pairs:
                    seen.setdefault(name, []).append(float(node.get_input(port)))
                    if name in HULLED:
                        sources.setdefault(name, []).append(str(node.get_input("source")))
    notes = []
    for name, vs in seen.items():
        values[name] = vs[0]
        if len(set(vs)) > 1:
            notes.append(f"{name}: the tree's nodes differ ({', '.join(f'{v:g}' for v in vs)}); the first is shown")
    for name, ss in sources.items():
        hulls[name] = ss[0]
        if len(set(ss)) > 1:
            notes.append(f"{name}: the tree's nodes measure different hulls ({', '.join(ss)}); the first is shown")
    missing = [n for n in THRESHOLD_NAMES if n not in seen]
    if missing:
        notes.append(f"{', '.join(missing)}: no node of the tree tests it; the paper's value is shown")
    return values, hulls, notes


def run_record(root: py_trees.behaviour.Behaviour) -> dict[str, Any]:
    """What ``result.json`` records of a tree's thresholds.

    ``{"values": {name: value}, "hulls": {"A1": "rim" | "bag", ...}, "notes": [...]}``.
    """
    values, hulls, notes = of_tree(root)
    return {"values": values, "hulls": hulls, "notes": notes}
