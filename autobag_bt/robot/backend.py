"""The robot-execution protocol every backend implements.

A backend is the *physics* in dm_control's terms: it observes and it moves. The tree
(the task) and the trial loop (the loop that owns time) sit above it. Backends are found
by name (:mod:`autobag_bt.robot.registry`); optional abilities beyond this protocol are
in :mod:`autobag_bt.robot.capabilities`.

Contract:

* :meth:`Backend.execute` is only ever called with a primitive that has passed
  :meth:`autobag_bt.robot.workspace.Workspace.check` (see :mod:`autobag_bt.robot.executor`). It blocks
  until the motion ends, fails, or ``cancel`` is set, and returns an :class:`Outcome`;
  it does not raise for failures of the motion itself (missed grasp, planning error,
  physics fault): those are outcomes.
* :meth:`Backend.stop` may be called from any thread and must leave the robot stopped.
"""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from autobag_bt.primitives import Arm, Primitive
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace


class OutcomeStatus(str, enum.Enum):
    """How an executed primitive ended."""

    DONE = "done"
    """The motion completed (this says nothing about the bag's state)."""
    MISSED_GRASP = "missed_grasp"
    """A gripper closed on nothing."""
    PLANNING_ERROR = "planning_error"
    """Unreachable, colliding or kinematically infeasible motion; the robot went home."""
    OBJECT_DROPPED = "object_dropped"
    """A held object or the bag slipped out of the gripper."""
    FAULT = "fault"
    """The backend itself failed (physics instability, controller error, lost link)."""
    REFUSED = "refused"
    """Never sent: outside the workspace or otherwise invalid."""
    CANCELLED = "cancelled"
    """Halted from above (tree interrupt, Ctrl-C); the robot is stopped."""

    @property
    def ok(self) -> bool:
        """Whether the motion completed."""
        return self is OutcomeStatus.DONE


@dataclass(frozen=True)
class Outcome:
    """Result of one primitive.

    Attributes:
        status: How it ended.
        message: Human-readable detail, e.g. the refusal reason.
        data: Backend measurements worth logging (forces, distances moved, ...).
        holding: The grippers holding the bag when it ended (a real gripper knows from
            its jaw opening), or ``None`` where the backend does not say or never moved.
            The second Pin-Pull reads it: a handle in a held gripper is hidden under it.

    """

    status: OutcomeStatus
    message: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    holding: frozenset[Arm] | None = None

    @property
    def ok(self) -> bool:
        """Whether the motion completed."""
        return self.status.ok


DONE = Outcome(OutcomeStatus.DONE)


@dataclass(frozen=True)
class BagCalibration:
    """Per-bag normalisers of the metrics (Method, Bag Opening Metrics).

    Attributes:
        max_area_px: Pixel area of the bag laid flat (denominator of S).
        max_rim_hull_px: Largest rim convex-hull area in pixels, from a bag opened by
            hand (denominator of A_CH).

    """

    max_area_px: float
    max_rim_hull_px: float

    def __post_init__(self) -> None:
        if not (self.max_area_px > 0 and self.max_rim_hull_px > 0):
            raise ValueError(f"calibration areas must be positive, got {self}")


@dataclass(frozen=True)
class Observation:
    """One overhead frame and what is known with it.

    Attributes:
        rgb: ``(H, W, 3)`` uint8 image.
        camera: Pixel-to-table mapping of this frame.
        index: Sequence number, unique per backend session (perception caches on it).
        stamp: Time of capture (s, backend clock).
        uv: Optional ``(H, W, 3)`` uint8 frame under UV light (training labels).
        labels: Optional ``(H, W)`` ground-truth class map (simulation only; for
            measuring label quality and for the oracle perception).

    """

    rgb: np.ndarray
    camera: CameraModel
    index: int
    stamp: float = 0.0
    uv: np.ndarray | None = None
    labels: np.ndarray | None = None


class CancelToken:
    """Set from above to ask a running primitive to stop; polled by backends."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def cancel(self) -> None:
        """Ask the running primitive to stop."""
        self._event.set()

    @property
    def cancelled(self) -> bool:
        """Whether cancellation was asked for."""
        return self._event.is_set()


@runtime_checkable
class Backend(Protocol):
    """What a robot (real or simulated) offers the controller."""

    name: str

    @property
    def workspace(self) -> Workspace:
        """Limits every command is checked against."""
        ...

    @property
    def camera(self) -> CameraModel:
        """Pixel-to-table mapping of the overhead camera."""
        ...

    @property
    def calibration(self) -> BagCalibration:
        """Normalisers of S and A_CH for the bag in use."""
        ...

    def reset(self, seed: int | None = None) -> Observation:
        """Start a trial (simulation: a new seeded scene; hardware: home the arms)."""
        ...

    def observe(self, *, uv: bool = False, ground_truth: bool = False) -> Observation:
        """Capture an overhead frame (optionally the UV frame and ground-truth labels)."""
        ...

    def execute(self, primitive: Primitive, cancel: CancelToken) -> Outcome:
        """Run one primitive to its end; see the module docstring for the contract."""
        ...

    def home(self) -> Outcome:
        """Move both arms to their home pose, releasing any grasp."""
        ...

    def stop(self) -> None:
        """Stop all motion now. Thread-safe; idempotent."""
        ...

    def close(self) -> None:
        """Stop and release resources."""
        ...
