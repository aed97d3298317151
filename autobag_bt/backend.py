"""The robot-execution protocol every backend implements, and the backend registry.

A backend is the *physics* in dm_control's terms: it observes and it moves. The tree
(the task) and the runner (the loop that owns time) sit above it. Two backends exist:
``mujoco`` (``sim/``) and ``yumi`` (``hardware/``); they are found by name through the
``autobag_bt.backends`` entry-point group, so this package never imports either.

Contract:

* :meth:`Backend.execute` is only ever called with a primitive that has passed
  :meth:`autobag_bt.workspace.Workspace.check` (see :mod:`autobag_bt.skills`). It blocks
  until the motion ends, fails, or ``cancel`` is set, and returns an :class:`Outcome`;
  it does not raise for failures of the motion itself (missed grasp, planning error,
  physics fault): those are outcomes.
* :meth:`Backend.stop` may be called from any thread and must leave the robot stopped.
"""

from __future__ import annotations

import difflib
import enum
import threading
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

import numpy as np

from autobag_bt.camera import CameraModel
from autobag_bt.primitives import Arm, Primitive
from autobag_bt.workspace import Workspace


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


@runtime_checkable
class MotionSource(Protocol):
    """Optional capability: frames of the robot in motion, for the trial video.

    A backend that has it records frames while it executes primitives (a simulator
    renders a view of the cell, a real cell can read a scene camera); the run log puts
    them into ``trial.mp4`` between the decision frames. Backends without it get a video
    of the decision frames only.
    """

    def motion_frames(self) -> list[np.ndarray]:
        """RGB ``(H, W, 3)`` uint8 frames recorded since the last call, oldest first (then forgotten)."""
        ...


class UnknownBackendError(LookupError):
    """No backend is registered under the requested name."""


ENTRY_POINT_GROUP = "autobag_bt.backends"


def registered_backends() -> dict[str, Any]:
    """Backends registered in the ``autobag_bt.backends`` entry-point group, by name."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def load_backend(name: str, **options: Any) -> Backend:
    """Create a backend by its registered name.

    Args:
        name: Entry-point name, e.g. ``"mujoco"``.
        **options: Passed to the backend's constructor.

    Returns:
        The backend.

    Raises:
        UnknownBackendError: If no backend has that name; the message lists the
            registered ones and how to register another.

    """
    eps = registered_backends()
    if name not in eps:
        close = difflib.get_close_matches(name, eps, n=1)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        known = ", ".join(sorted(eps)) or "(none)"
        raise UnknownBackendError(
            f"No backend named '{name}'.{hint} Registered backends: {known}. A backend is registered "
            f'in its package\'s pyproject.toml under [project.entry-points."{ENTRY_POINT_GROUP}"]; '
            "install the extra that provides it, e.g. pip install -e '.[mujoco]'."
        )
    factory = eps[name].load()
    return factory(**options)
