"""Decorators of the AutoBag tree: the recentre guard and the action budget.

* :class:`RecentreGuard` keeps the bag on the table: each time its child is about to
  start, if the bag is off centre it first runs Recenter (Method: "When the bag is off
  the center, perform Recenter"). Recenter is not counted by any budget.
* :class:`ActionBudget` enforces the protocol's T = 15 actions (Experiment Protocol):
  it counts the primitives started beneath it, Recenter excluded; once spent, no further
  primitive is sent, the running child is halted and the decorator fails, so that a
  selector above can go on to the formal lift.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, ClassVar

import py_trees
from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.primitives import Primitive, Recenter
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import PrimitiveHandle
from autobag_bt.tree.budget import budgets_above
from autobag_bt.tree.leaves.base import PrimitiveAction, UsesContext, in_a_row
from autobag_bt.tree.nodes import NodeKind, ParamInfo, register_node


class _ContextDecorator(UsesContext, py_trees.decorators.Decorator):
    def __init__(self, child: py_trees.behaviour.Behaviour, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name or type(self).__name__, child=child, **kwargs)

    def _tick_child(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """The second half of ``Decorator.tick``: tick the child, then settle our own status."""
        yield from self.decorated.tick()
        new_status = self.update()
        if new_status not in list(Status):
            self.logger.error(f"invalid status {new_status!r} from update(), setting INVALID")
            new_status = Status.INVALID
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self


@register_node(NodeKind.DECORATOR)
class RecentreGuard(_ContextDecorator):
    """Before its child starts, recentre the bag if it is off centre; then run the child.

    The guard looks once per start of its child (not on every tick while the child
    runs). A failed Recenter is logged and the child runs anyway: the child's own grasp
    selection works on wherever the bag is. Recenter costs no budget, so a loop whose
    child fails without acting (no grasp point once the opening is lost) would recentre
    on every pass; after ``max_failed`` Recenters in a row that did not end done, with no
    other primitive between them, the guard lets its child go on without another until
    some other primitive has run.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "max_offset": ParamInfo(
            float,
            default_value=PAPER.thresholds.off_centre,
            minimum=0.0,
            maximum=1.0,
            unit="m",
            description="Bag-centre distance from the workspace centre that triggers Recenter.",
        ),
        "lift_height": ParamInfo(
            float,
            default_value=PAPER.recenter.lift_height,
            minimum=0.0,
            maximum=0.7,
            unit="m",
            description="Recenter lift height.",
        ),
        "max_failed": ParamInfo(
            int,
            default_value=2,
            minimum=1,
            maximum=100,
            description="Failed Recenters in a row (nothing else sent between) after which no other is tried.",
        ),
    }

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str = "", **kwargs: Any) -> None:
        super().__init__(child=child, name=name, **kwargs)
        self.recenter: PrimitiveHandle | None = None
        self.recentred = 0
        self._seen = False

    def initialise(self) -> None:
        """Start Recenter if the bag is off centre (and the child may still act)."""
        self.recenter = None
        if any(b.remaining == 0 for b in budgets_above(self)):
            self.feedback_message = "budget spent: no Recenter for an action that cannot start"
            return
        m = self.ctx.metrics()
        if not m.plausible:
            self.feedback_message = f"no Recenter: perception invalid: {m.reason}"
            return
        seg = self.ctx.segmentation()
        offset = grasping.bag_offset(seg, self.ctx.camera)
        if offset is None or offset <= self.get_input("max_offset"):
            self.feedback_message = "bag centred" if offset is not None else "no bag in view"
            return
        failed = self.failed_recentres_in_a_row()
        if failed >= self.get_input("max_failed"):
            self.feedback_message = f"off centre by {offset * 100:.1f} cm, but {failed} Recenters in a row failed"
            return
        try:
            point = grasping.bag_centre(seg)
        except grasping.NoGraspPointError as e:
            self.feedback_message = f"off centre, no grasp point: {e}"
            return
        self.feedback_message = f"off centre by {offset * 100:.1f} cm: recentring"
        self._seen = False
        self.recenter = self.ctx.executor.start(
            Recenter(point=point, lift_height=self.get_input("lift_height")), node=self.name
        )
        self.recentred += 1

    def failed_recentres_in_a_row(self) -> int:
        """Recenters (by any guard) that did not end done since the last other primitive."""
        return in_a_row(
            self.ctx.executor.records,
            lambda r: isinstance(r.primitive, Recenter) and not (r.outcome is not None and r.outcome.status.ok),
        )

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """Run Recenter to its end first (RUNNING meanwhile), then tick the child."""
        if self.status != Status.RUNNING:
            self.initialise()
        if self.recenter is not None and not self.recenter.done:
            self.status = Status.RUNNING
            yield self
            return
        if self.recenter is not None and self.recenter.record.ended and not self._seen:
            self._seen = True
            self.ctx.action_ended()
        yield from self._tick_child()

    def update(self) -> Status:
        """Mirror the child."""
        return self.decorated.status

    def terminate(self, new_status: Status) -> None:
        """Cancel a running Recenter when halted."""
        if new_status == Status.INVALID and self.recenter is not None and not self.recenter.done:
            self.recenter.cancel()


@register_node(NodeKind.DECORATOR)
class ActionBudget(_ContextDecorator):
    """Allow at most ``max_actions`` counted primitives beneath; then halt the child and fail.

    Counting starts when the decorator starts. Recenter is not counted, nor is a
    primitive the workspace check refused (the robot never moved). The child keeps
    ticking after the last allowed action so that the state it left is still judged
    (the 15th action may well open the bag): the first refused primitive fails its leaf
    and lets the child's loop look once more; the second refusal ends the child. On
    exhaustion the context flag :attr:`~autobag_bt.tree.context.TrialFlags.budget_exhausted`
    is set for the run log and the judge.

    Refused primitives cost nothing, so a bag out of reach (pushed off the workspace:
    the paper's failure B) would let the child loop through refusals until its retries
    ran out. After ``max_refused``
    primitives in a row were refused by the workspace check the child is halted and the
    budget fails, with the context flag :attr:`~autobag_bt.tree.context.TrialFlags.out_of_reach`.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "max_actions": ParamInfo(
            int,
            default_value=PAPER.protocol.max_actions,
            minimum=1,
            maximum=1000,
            description="T, actions before the formal lift (Recenter not counted).",
        ),
        "max_refused": ParamInfo(
            int,
            default_value=4,
            minimum=1,
            maximum=1000,
            description="Primitives in a row refused by the workspace check (bag out of reach) that end the child.",
        ),
    }

    def __init__(self, child: py_trees.behaviour.Behaviour, name: str = "", **kwargs: Any) -> None:
        super().__init__(child=child, name=name, **kwargs)
        self.spent = 0
        self.refusals = 0
        self._first_record = 0
        self._withheld = 0
        self._withheld_at = -1

    def initialise(self) -> None:
        """Start counting from zero."""
        self.spent = 0
        self.refusals = 0
        self._first_record = len(self.context.executor.records) if self.context is not None else 0
        self._withheld, self._withheld_at = 0, -1

    @property
    def first_record(self) -> int:
        """Index in the executor's records of the first primitive started since this budget started."""
        return self._first_record

    def refused_in_a_row(self) -> int:
        """Primitives the workspace check refused since the last one that was sent, under this budget.

        A primitive a leaf withheld because the workspace refused it the same way before
        (:meth:`withheld`) counts as refused again: the bag is no nearer.
        """
        if self.context is None:
            return 0
        records = self.context.executor.records
        refused = in_a_row(
            records[self._first_record :],
            lambda r: r.outcome is not None and r.outcome.status is OutcomeStatus.REFUSED,
        )
        return refused + (self._withheld if refused and self._withheld_at == len(records) else 0)

    def withheld(self, primitive: Primitive, status: OutcomeStatus) -> None:
        """Count a primitive a leaf did not send again after the workspace refused it (see :meth:`refused_in_a_row`)."""
        if status is not OutcomeStatus.REFUSED or self.context is None:
            return
        n = len(self.context.executor.records)
        self._withheld = self._withheld + 1 if self._withheld_at == n else 1
        self._withheld_at = n

    @property
    def remaining(self) -> int:
        """Counted primitives still allowed."""
        return max(0, self.get_input("max_actions") - self.spent)

    def describe(self) -> str:
        """Short state for messages."""
        return f"{self.spent}/{self.get_input('max_actions')} actions"

    def allows(self, primitive: Primitive) -> bool:
        """Whether ``primitive`` may start now (Recenter always may). Asking changes nothing."""
        return not primitive.counts_toward_budget or self.remaining > 0

    def refuse(self, primitive: Primitive) -> None:
        """Remember that a leaf was not allowed to start ``primitive``: the second refusal ends the child."""
        self.refusals += 1

    def spend(self, primitive: Primitive) -> None:
        """Count a started primitive."""
        if primitive.counts_toward_budget:
            self.spent += 1

    def refund(self, primitive: Primitive) -> None:
        """Give back a primitive that was refused before the robot moved."""
        if primitive.counts_toward_budget:
            self.spent = max(0, self.spent - 1)

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """After a second refusal, with nothing moving, halt the child and fail; otherwise tick it."""
        if self.status != Status.RUNNING:
            self.initialise()
        if self.refusals >= 2 and not _action_running(self.decorated):
            self.feedback_message = f"budget spent ({self.describe()}): halting"
            self._flag()
            self.stop(Status.FAILURE)
            yield self
            return
        refused = self.refused_in_a_row()
        if refused >= self.get_input("max_refused") and not _action_running(self.decorated):
            self.feedback_message = f"{refused} primitives in a row refused by the workspace check: bag out of reach"
            if self.context is not None:
                self.context.flags.out_of_reach = True
            self.stop(Status.FAILURE)
            yield self
            return
        yield from self._tick_child()

    def update(self) -> Status:
        """Mirror the child; a failure after a refusal is the budget's."""
        status = self.decorated.status
        if status == Status.FAILURE and self.refusals:
            self._flag()
        return status

    def _flag(self) -> None:
        if self.context is not None:
            self.context.flags.budget_exhausted = True


def _action_running(node: py_trees.behaviour.Behaviour) -> bool:
    """Whether a primitive is in flight anywhere below ``node``."""
    for n in node.iterate():
        if n.status == Status.RUNNING:
            if isinstance(n, PrimitiveAction) and n.handle is not None and not n.handle.done:
                return True
            if isinstance(n, RecentreGuard) and n.recenter is not None and not n.recenter.done:
                return True
    return False
