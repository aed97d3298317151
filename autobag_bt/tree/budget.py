"""The action budget as a leaf sees it: asked before a primitive is sent.

An action leaf walks its ancestors for every node that is a :class:`Budget`
(:func:`budgets_above`) and asks each whether its primitive may start; this module sits
below both the leaves and the decorators, so neither imports the other for it.
:class:`~autobag_bt.tree.decorators.ActionBudget` is the one implementation.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import py_trees

from autobag_bt.primitives import Primitive
from autobag_bt.robot.backend import OutcomeStatus


@runtime_checkable
class Budget(Protocol):
    """A limit on the primitives started beneath a node."""

    name: str

    @property
    def remaining(self) -> int:
        """Counted primitives still allowed."""
        ...

    @property
    def first_record(self) -> int:
        """Index in the executor's records of the first primitive started since the budget started."""
        ...

    def allows(self, primitive: Primitive) -> bool:
        """Whether ``primitive`` may start now. Asking changes nothing."""
        ...

    def refuse(self, primitive: Primitive) -> None:
        """Note that a leaf was not allowed to start ``primitive``."""
        ...

    def withheld(self, primitive: Primitive, status: OutcomeStatus) -> None:
        """Note that a leaf did not send ``primitive``: its last attempts ended ``status`` the same way."""
        ...

    def spend(self, primitive: Primitive) -> None:
        """Count a started primitive."""
        ...

    def refund(self, primitive: Primitive) -> None:
        """Give back a primitive that was refused before the robot moved."""
        ...

    def describe(self) -> str:
        """Short state for messages, e.g. ``"15/15 actions"``."""
        ...


def budgets_above(node: py_trees.behaviour.Behaviour) -> list[Budget]:
    """Every :class:`Budget` among ``node``'s ancestors, nearest first."""
    out: list[Budget] = []
    parent = node.parent
    while parent is not None:
        if isinstance(parent, Budget):
            out.append(parent)
        parent = parent.parent
    return out
