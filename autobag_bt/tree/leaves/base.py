"""Base classes of the leaves: context access, conditions, primitive actions.

A leaf is thin: it reads the :class:`~autobag_bt.tree.context.Context`, calls one service or
primitive, and reports one result (its status and ``feedback_message``). Parameters are
py_trees typed input ports (:class:`autobag_bt.tree.nodes.ParamInfo`) read with
``self.get_input(name)``, so the same classes load from YAML and from BehaviorTree.CPP XML.
"""

from __future__ import annotations

from typing import Any, ClassVar

import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation, PortsMixin

from autobag_bt.perception.grasping import NoGraspPointError
from autobag_bt.primitives import Primitive
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import PrimitiveHandle
from autobag_bt.tree.budget import budgets_above
from autobag_bt.tree.context import Context


class ContextError(RuntimeError):
    """A node was ticked without ``tree.setup(context=...)``."""


def context_from(node: py_trees.behaviour.Behaviour, kwargs: dict[str, Any]) -> Context:
    """Take the context out of ``setup`` keyword arguments.

    Raises:
        ContextError: If it is missing, saying how to pass it.
    """
    ctx = kwargs.get("context")
    if not isinstance(ctx, Context):
        raise ContextError(
            f"'{node.name}' ({type(node).__name__}) needs a Context: call tree.setup(context=ctx) "
            "(or node.setup(context=ctx) in a unit test) before ticking"
        )
    return ctx


class UsesContext(PortsMixin):
    """Mixin of every node that reads the :class:`~autobag_bt.tree.context.Context` (leaves, our decorators)."""

    OUTPUT_PORTS: ClassVar[dict[str, PortInformation]] = {}
    context: Context | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the context (``context=``) and make sure ports are set up."""
        self.context = context_from(self, kwargs)  # type: ignore[arg-type]
        if self._blackboard_client is None:
            self.setup_ports()

    @property
    def ctx(self) -> Context:
        """The context (after setup).

        Raises:
            ContextError: If ticked before ``setup(context=...)``.
        """
        if self.context is None:
            raise ContextError(f"'{self.name}' was ticked before setup(context=...)")
        return self.context


class ContextLeaf(UsesContext, py_trees.behaviour.Behaviour):
    """A leaf that uses the context. Subclasses declare ``INPUT_PORTS``."""

    def __init__(self, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name or type(self).__name__, **kwargs)


class Condition(ContextLeaf):
    """A check of the current frame: SUCCESS if it holds, FAILURE if not. Never RUNNING."""

    def check(self) -> tuple[bool, str]:
        """Evaluate the condition; return ``(holds, explanation)``."""
        raise NotImplementedError

    def update(self) -> Status:
        """Evaluate once; the explanation goes to ``feedback_message``."""
        holds, self.feedback_message = self.check()
        return Status.SUCCESS if holds else Status.FAILURE


class PrimitiveAction(ContextLeaf):
    """An action that runs one primitive: RUNNING while it moves, then SUCCESS or FAILURE.

    Subclasses implement :meth:`make_primitive`. On interruption (``terminate`` with
    INVALID) the running primitive is cancelled. Every :class:`~autobag_bt.tree.budget.Budget`
    above the leaf is asked before the primitive starts; if it is spent, the primitive is
    never sent and the leaf fails.
    """

    def __init__(self, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name, **kwargs)
        self.handle: PrimitiveHandle | None = None
        self._done_already: str | None = None

    def make_primitive(self) -> Primitive:
        """Build the primitive from the current frame and the parameters."""
        raise NotImplementedError

    def satisfied(self) -> str | None:
        """Why there is nothing to do (the leaf then succeeds and sends nothing), or ``None``."""
        return None

    def initialise(self) -> None:
        """Choose grasp points and start the primitive."""
        self.handle = None
        self._done_already = self.satisfied()
        if self._done_already is not None:
            self.feedback_message = f"nothing to do: {self._done_already}"
            return
        try:
            primitive = self.make_primitive()
        except NoGraspPointError as e:
            self.feedback_message = f"no grasp point: {e}"
            return
        budgets = budgets_above(self)
        spent = [b for b in budgets if not b.allows(primitive)]
        for b in spent:
            b.refuse(primitive)
        if spent:
            self.feedback_message = f"not started: {spent[0].name} spent ({spent[0].describe()})"
            return
        for b in budgets:
            b.spend(primitive)
        self.handle = self.ctx.executor.start(primitive, node=self.name)
        outcome = self.handle.outcome
        if outcome is not None and outcome.status is OutcomeStatus.REFUSED:  # the robot never moved
            for b in budgets:
                b.refund(primitive)

    def update(self) -> Status:
        """Poll the primitive."""
        if self._done_already is not None:
            return Status.SUCCESS
        if self.handle is None:
            return Status.FAILURE
        outcome = self.handle.outcome
        if outcome is None:
            self.feedback_message = f"{self.handle.record.primitive.kind} running"
            return Status.RUNNING
        self.feedback_message = f"{outcome.status.value}{': ' + outcome.message if outcome.message else ''}"
        self.ctx.action_ended()
        return Status.SUCCESS if outcome.ok else Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        """Cancel the primitive if halted while it runs."""
        if new_status == Status.INVALID and self.handle is not None and not self.handle.done:
            self.handle.cancel()
            self.feedback_message = "cancelled"
