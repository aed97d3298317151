"""The ``probes`` fixture: register the test-only nodes of probes.py in the node registry."""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
import pytest

from autobag_bt.tree import nodes

from .probes import PROBES, Counted, ProbeGuard, ProbeLeaf


@pytest.fixture
def probes() -> Iterator[type[Counted]]:
    """Register the probe nodes; yield the counters; unregister and clear the blackboard."""
    for cls, kind in PROBES.items():
        nodes.register_node(kind)(cls)
    Counted.built = Counted.ticked = 0
    ProbeLeaf.seen.clear()
    ProbeGuard.seen.clear()
    py_trees.blackboard.Blackboard.clear()
    yield Counted
    for cls in PROBES:
        nodes.NODE_TYPES.pop(cls.__name__, None)
    py_trees.blackboard.Blackboard.clear()
