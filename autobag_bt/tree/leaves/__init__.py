"""Leaves of the AutoBag tree: conditions, actions and the data-collection capture (importing registers them)."""

from autobag_bt.tree.leaves import actions, capture, conditions

__all__ = ["actions", "capture", "conditions"]
