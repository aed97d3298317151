"""Judging a trial in the paper's terms (Experiments: Protocol; Results: failure modes).

Per trial the paper reports: Open Bag (the robot proceeded to insertion), #Placed
(objects inside the opening before the lift), #Contained (objects in the bag when
lifted), n >= 1 and n = 2 success, the number of actions (Recenter excluded), and for
failures the mode that ended the trial:

(A) the action budget was reached, (B) the bag was pushed out of the workspace,
(C) an object was not placed inside the opening, (D) an object fell out when lifting,
(E) the lift failed.

Counting objects needs ground truth, which a simulator has and a real robot does not
(there a person judges). A backend that can judge implements
:class:`~autobag_bt.robot.capabilities.GroundTruth`;
:class:`Judge` queries it at the moments the paper's definitions refer to: right after
insertion (#Placed) and after the lift (#Contained).
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass
from typing import Any

from autobag_bt.robot.capabilities import GroundTruth
from autobag_bt.robot.executor import ActionRecord
from autobag_bt.tree.context import TrialFlags


class FailureMode(str, enum.Enum):
    """The paper's failure modes (A)-(E)."""

    A = "A"
    """Number of actions reached the maximum limit."""
    B = "B"
    """Bag pushed out of the workspace."""
    C = "C"
    """Objects not placed inside the opening."""
    D = "D"
    """Objects fell out when lifting the bag."""
    E = "E"
    """Failed to lift the bag."""

    @property
    def description(self) -> str:
        """The paper's wording."""
        return {
            "A": "action budget reached",
            "B": "bag pushed out of the workspace",
            "C": "object not placed inside the opening",
            "D": "object fell out when lifting",
            "E": "lift failed",
        }[self.value]


@dataclass(frozen=True)
class Verdict:
    """One trial, judged.

    Attributes:
        open_bag: The tree reached insertion.
        placed: #Placed.
        contained: #Contained.
        success_n1: At least one object contained when lifted.
        success_n2: All (both) objects contained when lifted.
        actions: Actions, Recenter excluded.
        failure_mode: The mode that ended a trial that is not an n = 2 success; ``None``
            for an n = 2 success, for a trial none of the modes describes
            (:func:`failure_mode`) and for one that did not run to its end (interrupted,
            timed out).
        objects: Objects the trial tried to insert.
    """

    open_bag: bool
    placed: int
    contained: int
    success_n1: bool
    success_n2: bool
    actions: int
    failure_mode: FailureMode | None
    objects: int

    def to_dict(self) -> dict[str, Any]:
        """The ``result.json`` fields."""
        d = asdict(self)
        d["failure_mode"] = None if self.failure_mode is None else self.failure_mode.value
        return d


VERDICT_FIELDS = ("open_bag", "placed", "contained", "success_n1", "success_n2", "failure_mode")
"""The paper's measures in ``result.json`` (besides ``actions``); null where no trial ran."""


def failure_mode(
    *,
    open_bag: bool,
    placed: int,
    contained: int,
    objects: int,
    lifted: bool,
    in_workspace: bool,
    budget_exhausted: bool,
    out_of_reach: bool = False,
) -> FailureMode | None:
    """The mode that ended the trial.

    A bag off the table, or out of the arms' reach (the budget ended the tree after the
    workspace check refused primitive after primitive), ends everything (B). A bag never
    opened ran out of actions (A) if the action budget was spent. An opened bag that did
    not come off the table is a failed lift (E). Of a lifted bag, objects lost on the way
    up are (D); an object that never went into the opening is (C).

    Returns:
        ``None`` for an n = 2 success (every object contained), and for a trial that none
        of (A)-(E) describes: a tree that stopped without opening the bag, spending its
        budget or losing the bag (the run's status and message say why).
    """
    if contained >= objects:
        return None
    if not in_workspace or out_of_reach:
        return FailureMode.B
    if not open_bag:
        return FailureMode.A if budget_exhausted else None
    if not lifted:
        return FailureMode.E
    if contained < placed:
        return FailureMode.D
    return FailureMode.C


class Judge:
    """Collects the facts of one trial from the action stream and a :class:`GroundTruth`.

    Attach :meth:`on_action` to :attr:`autobag_bt.robot.executor.PrimitiveExecutor.on_end`.

    Args:
        truth: The backend's ground truth.
        objects: Objects to insert (the protocol's two bottles).
    """

    def __init__(self, truth: GroundTruth, objects: int) -> None:
        self.truth = truth
        self.objects = objects
        self.open_bag = False
        self.placed = 0
        self.contained = 0
        self.lifted = False
        self.in_workspace = True
        self.actions = 0

    def on_action(self, record: ActionRecord) -> None:
        """Update the facts after an action ends (called in the executor thread; no rendering)."""
        kind = record.primitive.kind
        self.actions += int(record.counted)
        if record.primitive.inserts_objects:  # InsertObjects, and the baselines' SideInsert and HeldInsert
            self.open_bag = True
            self.placed = self.truth.objects_in_opening()
        elif kind == "Lift":
            self.lifted = self.truth.bag_lifted()
            self.contained = self.truth.objects_in_bag() if self.lifted else 0
        if kind != "Lift":  # where the bag lay before the lift; a recentred bag is back in
            self.in_workspace = self.truth.bag_in_workspace()

    def verdict(self, flags: TrialFlags, *, ended: bool = True) -> Verdict:
        """The verdict of the trial so far.

        Args:
            flags: What the tree's nodes reported (:attr:`autobag_bt.tree.context.Context.flags`:
                ``budget_exhausted``, ``out_of_reach``).
            ended: The trial ran to its end. One cut short (interrupted, timed out) has
                its measures so far and no failure mode: nothing ended it but the cut.
        """
        mode = failure_mode(
            open_bag=self.open_bag,
            placed=self.placed,
            contained=self.contained,
            objects=self.objects,
            lifted=self.lifted,
            in_workspace=self.in_workspace,
            budget_exhausted=flags.budget_exhausted,
            out_of_reach=flags.out_of_reach,
        )
        if not ended:
            mode = None
        return Verdict(
            open_bag=self.open_bag,
            placed=self.placed,
            contained=self.contained,
            success_n1=self.contained >= 1,
            success_n2=self.contained >= self.objects,
            actions=self.actions,
            failure_mode=mode,
            objects=self.objects,
        )
