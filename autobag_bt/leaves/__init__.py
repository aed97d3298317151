"""Leaves of the AutoBag tree: conditions and actions (importing registers them)."""
