"""Base classes of the leaves: context access, conditions, primitive actions.

A leaf is thin: it reads the :class:`~autobag_bt.tree.context.Context`, calls one service or
primitive, and reports one result (its status and ``feedback_message``). Parameters are
py_trees typed input ports (:class:`autobag_bt.tree.nodes.ParamInfo`) read with
``self.get_input(name)``, so the same classes load from YAML and from BehaviorTree.CPP XML.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation, PortsMixin

from autobag_bt.perception.grasping import REGRASP_DISTANCE, NoGraspPointError
from autobag_bt.primitives import Pixel, Primitive
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import ActionRecord, PrimitiveHandle
from autobag_bt.tree.budget import budgets_above
from autobag_bt.tree.context import Context

SAME_FAILURE_LIMIT = 2
"""Attempts of a leaf in a row that ended the same way (refused, or a planning error, with
one message) after which it sends no other within its budget."""

_NOT_SENT_AGAIN = (OutcomeStatus.REFUSED, OutcomeStatus.PLANNING_ERROR)


def in_a_row(records: Sequence[ActionRecord], like: Callable[[ActionRecord], bool]) -> int:
    """How many of the last ``records`` in a row are ``like`` (0 if the last one is not)."""
    n = 0
    for r in reversed(records):
        if not like(r):
            break
        n += 1
    return n


def same_grasp(a: Primitive, b: Primitive, within_px: float) -> bool:
    """Whether two primitives are one kind grasping at the same points: each nearer than ``within_px`` to its own."""
    pa, pb = a.grasp_pixels(), b.grasp_pixels()
    if a.kind != b.kind or len(pa) != len(pb):
        return False
    return all(math.dist(p, q) < within_px for p, q in zip(pa, pb, strict=True))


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

    A leaf does not repeat what has just failed. Its attempts are the primitives it sent
    since its nearest budget started (since ``setup`` without one). When the last
    :data:`SAME_FAILURE_LIMIT` of them were refused, or ended in a planning error, with one
    and the same message, it fails without sending another (the tree's choice moves on).
    After a missed grasp its next primitive must grasp elsewhere than every grasp that
    missed in a row: a point within :data:`~autobag_bt.perception.grasping.REGRASP_DISTANCE`
    on the table of one that missed is the same grasp (:func:`same_grasp`). Where the frame
    gives the same grasp again, :meth:`regrasp` picks another, or the leaf fails without
    sending.
    """

    reads_perception: ClassVar[bool] = True
    """Whether the primitive is chosen from the frame. Such a leaf sends nothing on a frame
    whose segmentation is implausible (:attr:`~autobag_bt.perception.metrics.BagMetrics.plausible`)."""

    def __init__(self, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name, **kwargs)
        self.handle: PrimitiveHandle | None = None
        self.attempts: list[ActionRecord] = []
        self._done_already: str | None = None

    def setup(self, **kwargs: Any) -> None:
        """Take the context; no attempt made yet."""
        super().setup(**kwargs)
        self.attempts = []

    def make_primitive(self) -> Primitive:
        """Build the primitive from the current frame and the parameters."""
        raise NotImplementedError

    def regrasp(self, primitive: Primitive, missed: Sequence[Pixel]) -> Primitive:
        """Another primitive for this frame that grasps at least :meth:`regrasp_px` from every point of ``missed``.

        Called when :meth:`make_primitive` gave ``primitive``, which grasps where an
        attempt that missed did. This default has no other rule.

        Raises:
            NoGraspPointError: If there is no other grasp point (the leaf then fails unsent).
        """
        raise NoGraspPointError(f"{primitive.kind}'s rule gives the grasp that just missed again")

    def regrasp_px(self) -> float:
        """:data:`~autobag_bt.perception.grasping.REGRASP_DISTANCE` in pixels (grasps are at table height)."""
        return self.ctx.metres_to_pixels(REGRASP_DISTANCE)

    def satisfied(self) -> str | None:
        """Why there is nothing to do (the leaf then succeeds and sends nothing), or ``None``."""
        return None

    def recent_attempts(self) -> list[ActionRecord]:
        """The primitives this leaf sent since its nearest budget started (since ``setup`` without one)."""
        since = max((b.first_record for b in budgets_above(self)), default=0)
        return [r for r in self.attempts if r.index >= since]

    def repeated_failure(self) -> tuple[OutcomeStatus, str] | None:
        """How the leaf's last attempts failed the same way, and why it sends nothing more; ``None`` if not."""
        recent = self.recent_attempts()
        last = recent[-1] if recent else None
        if last is None or last.outcome is None or last.outcome.status not in _NOT_SENT_AGAIN:
            return None
        status, message, kind = last.outcome.status, last.outcome.message, last.primitive.kind
        n = in_a_row(
            recent,
            lambda r: (
                r.primitive.kind == kind
                and r.outcome is not None
                and r.outcome.status is status
                and r.outcome.message == message
            ),
        )
        if n < SAME_FAILURE_LIMIT:
            return None
        return status, f"its last {n} {kind} attempts ended {status.value}{': ' + message if message else ''}"

    def missed_grasps(self) -> list[Primitive]:
        """The primitives of this leaf's last attempts in a row that missed their grasp (oldest first)."""
        recent = self.recent_attempts()
        n = in_a_row(recent, lambda r: r.outcome is not None and r.outcome.status is OutcomeStatus.MISSED_GRASP)
        return [r.primitive for r in recent[len(recent) - n :]]

    def _next_primitive(self) -> Primitive:
        primitive = self.make_primitive()
        missed = self.missed_grasps()
        if not missed:
            return primitive
        px = self.regrasp_px()
        if any(same_grasp(primitive, m, px) for m in missed):
            primitive = self.regrasp(primitive, [p for m in missed for p in m.grasp_pixels()])
            if any(same_grasp(primitive, m, px) for m in missed):
                raise NoGraspPointError(f"{primitive.kind} found no grasp but one that just missed")
        return primitive

    def initialise(self) -> None:
        """Choose grasp points and start the primitive."""
        self.handle = None
        self._done_already = self.satisfied()
        if self._done_already is not None:
            self.feedback_message = f"nothing to do: {self._done_already}"
            return
        repeated = self.repeated_failure()
        if repeated is not None:
            status, why = repeated
            self.feedback_message = f"not sent again: {why}"
            for b in budgets_above(self):  # a workspace refusal withheld still counts toward "out of reach"
                b.withheld(self.attempts[-1].primitive, status)
            return
        if self.reads_perception:
            m = self.ctx.metrics()
            if not m.plausible:
                self.feedback_message = f"not started: perception invalid: {m.reason}"
                return
        try:
            primitive = self._next_primitive()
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
        self.attempts.append(self.handle.record)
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
