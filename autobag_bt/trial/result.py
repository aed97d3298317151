"""What a run ended as: its status and the body of ``result.json``."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

from autobag_bt.tree.context import TrialFlags

RESET_FAILED = "reset failed"
"""How ``result.json``'s ``message`` of an ``error`` starts when the reset failed: no initial state, no trial."""


class RunStatus(str, enum.Enum):
    """How a run ended (``result.json``'s ``status``)."""

    SUCCESS = "success"
    """The tree succeeded."""
    GAVE_UP = "gave_up"
    """The tree succeeded only by giving up (e.g. the budget was spent and the formal lift done)."""
    FAILURE = "failure"
    """The tree failed."""
    INTERRUPTED = "interrupted"
    """Ctrl-C or SIGTERM stopped it."""
    TIMEOUT = "timeout"
    """The wall-time limit stopped it."""
    ERROR = "error"
    """No trial ran to its end: the reset failed, or something crashed."""

    @property
    def ended(self) -> bool:
        """Whether the run ended on its own (success, gave up, failure); only such a run is judged."""
        return self in (RunStatus.SUCCESS, RunStatus.GAVE_UP, RunStatus.FAILURE)


@dataclass
class RunResult:
    """Summary of one run (the body of ``result.json``).

    Attributes:
        status: How it ended.
        ticks: Ticks taken.
        actions: Counted actions (Recenter excluded), the paper's number of actions.
        actions_total: All primitives sent or refused, Recenter included.
        duration_s: Wall time.
        flags: Facts the nodes reported (e.g. the budget was spent).
        message: Why it ended, for humans.
        extra: Anything the caller adds (tree file, backend, seed, judge fields).
    """

    status: RunStatus
    ticks: int
    actions: int
    actions_total: int
    duration_s: float
    flags: TrialFlags = field(default_factory=TrialFlags)
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            **self.extra,
            "status": self.status.value,
            "ticks": self.ticks,
            "actions": self.actions,
            "actions_total": self.actions_total,
            "duration_s": round(self.duration_s, 3),
            "flags": self.flags.to_dict(),
            "message": self.message,
        }
