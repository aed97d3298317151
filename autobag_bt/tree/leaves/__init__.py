"""Leaves of the AutoBag tree: conditions and actions (importing registers them)."""

from autobag_bt.tree.leaves import actions, conditions

__all__ = ["actions", "conditions"]
