"""The tree layer: node types, the context leaves read, leaves, decorators and the loader.

* :mod:`~autobag_bt.tree.nodes`: the node-type registry and typed parameters.
* :mod:`~autobag_bt.tree.context`: the one object every leaf reads.
* :mod:`~autobag_bt.tree.budget`: the action-budget protocol leaves ask before acting.
* :mod:`~autobag_bt.tree.leaves`: conditions and actions of the AutoBag flowchart, and
  the data-collection capture.
* :mod:`~autobag_bt.tree.composites`: RandomChoice (the data-collection policy's draws).
* :mod:`~autobag_bt.tree.decorators`: the recentre guard and the action budget.
* :mod:`~autobag_bt.tree.loader`: YAML (and BehaviorTree.CPP XML) tree files.
* :mod:`~autobag_bt.tree.display` and :mod:`~autobag_bt.tree.catalogue`: drawings and
  the node catalogue.

Importing this package registers every node type this package defines.
"""

from autobag_bt.tree import composites, decorators, leaves

__all__ = ["composites", "decorators", "leaves"]
