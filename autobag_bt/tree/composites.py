"""Composites of this package, beside py_trees' own Sequence, Selector and Parallel.

* :class:`RandomChoice` runs one of its children, drawn uniformly at random each time
  it starts, from the context's seeded generator: the data-collection policy (Method,
  "Self-Supervised Learning for Perception": "sample these primitives uniformly at
  random") is a node of the tree, and a run with the same seed draws the same children.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from autobag_bt.tree.leaves.base import context_from
from autobag_bt.tree.nodes import register_composite


@register_composite()
class RandomChoice(py_trees.composites.Composite):
    """Run one child, drawn uniformly at random each time this node starts; its result is this node's.

    The draw uses the context's generator (``Context.rng``, seeded from the run's seed),
    so a run is reproducible. While the drawn child runs, it is ticked on; once it ends
    (or this node is halted) the next start draws again. The other children are never
    ticked in between.

    Args:
        name: Node name.
        children: The choices (one or more).
    """

    def __init__(self, name: str, children: Sequence[py_trees.behaviour.Behaviour] | None = None) -> None:
        super().__init__(name, children)
        self._rng: np.random.Generator | None = None
        self.draws: list[str] = []

    def setup(self, **kwargs: Any) -> None:
        """Take the context's generator (``setup(context=ctx)``, as every node of this package)."""
        self._rng = context_from(self, kwargs).rng

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """Draw a child when starting, tick it, and take its status."""
        if self.status != Status.RUNNING:
            if self._rng is None:
                context_from(self, {})  # raises: ticked before setup(context=...)
            assert self._rng is not None
            self.current_child = self.children[int(self._rng.integers(len(self.children)))]
            self.draws.append(self.current_child.name)
            self.feedback_message = f"drew '{self.current_child.name}'"
            for child in self.children:
                if child is not self.current_child and child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.initialise()
        assert self.current_child is not None
        yield from self.current_child.tick()
        status = self.current_child.status
        if status == Status.RUNNING:
            self.status = status
        else:
            self.stop(status)
        yield self
