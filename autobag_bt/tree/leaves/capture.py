"""The data-collection leaf: keep the current bag state for the perception dataset.

A data-collection tree (``trees/collect.yaml``) ticks :class:`CaptureSample` before each
primitive and once at the end. The frame it keeps is the one every leaf sees, captured
with its UV-light frame (``Context.observe_uv``) and, where the backend has it, the
ground-truth labels; the context's :class:`~autobag_bt.tree.context.SampleSink` decides
what is written (``autobag-bt collect``: the dataset of :mod:`autobag_bt.perception.dataset`).
"""

from __future__ import annotations

from typing import ClassVar

from py_trees.common import Status

from autobag_bt.tree.leaves.base import ContextError, ContextLeaf
from autobag_bt.tree.nodes import NodeKind, ParamInfo, register_node


@register_node(NodeKind.LEAF)
class CaptureSample(ContextLeaf):
    """Keep the current state (regular and UV frame) as a dataset sample; SUCCESS (also when it was kept already).

    A state is kept once: ticked again with no primitive run since, it keeps nothing.
    It never moves the robot, so it costs no action budget.

    Raises:
        ContextError: If the context has no sample sink (the tree was run by
            ``autobag-bt run`` rather than ``autobag-bt collect``).
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {}

    def update(self) -> Status:
        """Hand the current frame to the sink."""
        sink = self.ctx.sink
        if sink is None:
            raise ContextError(
                f"'{self.name}' (CaptureSample) has no sample sink: data-collection trees run with "
                "autobag-bt collect, which writes the dataset"
            )
        kept = sink.capture(self.ctx.observation(), self.ctx.executor.records)
        self.feedback_message = f"kept {kept} sample(s)" if kept else "state already kept"
        return Status.SUCCESS
