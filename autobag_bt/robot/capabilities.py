"""Optional capabilities a backend may offer besides the :class:`~autobag_bt.robot.backend.Backend` protocol.

Each is a runtime-checkable protocol: code above asks ``isinstance(backend, GroundTruth)``
rather than probing attributes, and a backend without it is simply not asked.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from autobag_bt.robot.backend import Observation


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


@runtime_checkable
class GroundTruth(Protocol):
    """Optional capability: what a backend must be able to tell for automatic judging.

    A simulator knows where the objects and the bag are; a real cell does not (there a
    person judges). :class:`autobag_bt.trial.judge.Judge` queries it at the moments the
    paper's definitions refer to.
    """

    def objects_in_opening(self) -> int:
        """Objects whose centre lies inside the bag's opening / interior now."""
        ...

    def objects_in_bag(self) -> int:
        """Objects inside the bag now (after the lift: contained)."""
        ...

    def bag_lifted(self) -> bool:
        """Whether the whole bag is off the table now."""
        ...

    def bag_in_workspace(self) -> bool:
        """Whether the bag lies within the table's footprint."""
        ...


@runtime_checkable
class TrialInfo(Protocol):
    """Optional capability: what the backend knows of the trial it reset to (bag, tier, ...).

    The fields go into ``result.json``; a simulator says which bag and initial-state tier
    the trial started from and how the tier was checked.
    """

    def trial_info(self) -> dict[str, Any]:
        """JSON-friendly facts of the current trial (empty if none)."""
        ...


@runtime_checkable
class AppearanceRandomiser(Protocol):
    """Optional capability: frames of the current state under a randomised look (domain randomisation).

    A simulator can render the same state with other lights, film and table colours and a
    slightly displaced camera; a data collector asks for a few such views per state so a
    model trained on them sees the unseen bag. A real cell has one look (not asked).
    """

    def observe_randomised(self, seed: int) -> tuple[Observation, dict[str, Any]]:
        """The current state rendered with a look drawn from ``seed``.

        Returns:
            The observation (``rgb``, ``uv`` and, where known, ``labels`` of that look;
            its ``camera`` is the undisturbed one) and the look's fields, JSON-friendly,
            for the data set's manifest. The same state and seed give the same frames.
        """
        ...
