"""The one object every leaf reads: backend, services, parameters, current frame.

A tree is set up with ``tree.setup(context=ctx)`` (py_trees passes keyword arguments
of :meth:`py_trees.trees.BehaviourTree.setup` to every node's ``setup``). The context
keeps the current overhead frame and derives its segmentation and metrics lazily, once
per frame; any action that moves the robot makes the frame stale, so the next leaf that
looks sees the new state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from autobag_bt.params import PAPER, Parameters
from autobag_bt.perception.metrics import BagMetrics, compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.perception.service import PerceptionService
from autobag_bt.primitives import Arm
from autobag_bt.robot.backend import Backend, BagCalibration, Observation, OutcomeStatus
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.executor import ActionRecord, PrimitiveExecutor


class SampleSink(Protocol):
    """Where a data-collection tree's captured frames go (:class:`~autobag_bt.tree.leaves.capture.CaptureSample`).

    ``autobag-bt collect`` gives one that writes the perception dataset.
    """

    def capture(self, observation: Observation, actions: Sequence[ActionRecord]) -> int:
        """Keep the state shown by ``observation``, reached by ``actions``; return the samples kept.

        A state already kept (no primitive moved the robot since) is not kept again (0).
        """
        ...


@dataclass
class TrialFlags:
    """Facts the tree's nodes report about a trial, for the trial loop, the run log and the judge.

    Attributes:
        budget_exhausted: The action budget was spent (:class:`~autobag_bt.tree.decorators.ActionBudget`):
            the paper's failure (A) if the bag was not opened.
        out_of_reach: The workspace check refused primitive after primitive: the bag is out
            of the arms' reach (the paper's failure (B)).
        gave_up: Why the tree gave up (:class:`~autobag_bt.tree.leaves.conditions.GiveUp`), or
            ``None``; a run that succeeds after giving up ends as ``gave_up``.
    """

    budget_exhausted: bool = False
    out_of_reach: bool = False
    gave_up: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The flags that were raised, for ``result.json`` (empty when none was)."""
        out: dict[str, Any] = {}
        if self.budget_exhausted:
            out["budget_exhausted"] = True
        if self.out_of_reach:
            out["out_of_reach"] = True
        if self.gave_up is not None:
            out["gave_up"] = self.gave_up
        return out


@dataclass
class Context:
    """Everything the tree's leaves may use.

    Attributes:
        backend: The robot.
        perception: Segmentation service.
        executor: The one path to the backend (workspace-checked).
        params: Paper parameters (defaults of leaves and skills).
        rng: Seeded generator for sampled grasp points.
        calibration: Metric normalisers; defaults to the backend's.
        flags: Facts nodes report for the run log and the judge.
        on_frame: Called with each newly captured frame (the run log uses it to record
            the state after each action).
        observe_after_actions: Capture a frame as soon as each action ends, even if no
            leaf looks before the next action (the run log sets it, so every action is
            logged with the state it left).
        observe_uv: Capture every frame with its UV-light frame too (data collection;
            a model that reads the UV frame asks for it itself).
        observe_ground_truth: Capture every frame with the backend's ground-truth labels
            where it has them (data collection measures its labels with them).
        sink: Where :class:`~autobag_bt.tree.leaves.capture.CaptureSample` leaves put the
            states they capture; ``None`` outside data collection.
    """

    backend: Backend
    perception: PerceptionService
    executor: PrimitiveExecutor
    params: Parameters = PAPER
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    calibration: BagCalibration | None = None
    flags: TrialFlags = field(default_factory=TrialFlags)
    on_frame: list[Callable[[Observation], None]] = field(default_factory=list)
    observe_after_actions: bool = False
    observe_uv: bool = False
    observe_ground_truth: bool = False
    sink: SampleSink | None = None
    _observation: Observation | None = field(default=None, init=False, repr=False)
    _metrics: tuple[int, BagMetrics] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.calibration is None:
            self.calibration = self.backend.calibration
        self.executor.on_end.append(self._invalidate)

    def _invalidate(self, _record: ActionRecord) -> None:
        self._observation = None

    def invalidate(self) -> None:
        """Forget the current frame (the next look captures a new one)."""
        self._observation = None

    def observation(self) -> Observation:
        """The current overhead frame, captured if stale.

        Raises:
            RuntimeError: If asked while a primitive runs (the frame would show the
                robot mid-motion, and a simulator cannot render while it steps). Trees
                avoid this with ``memory: true`` composites above action leaves.
        """
        if self._observation is None:
            active = self.executor.active
            if active is not None:
                raise RuntimeError(
                    f"a new frame was asked for while {active.record.primitive.kind} ('{active.record.node}') "
                    "runs: use memory: true on composites above action leaves"
                )
            self._observation = self.backend.observe(
                uv=self.observe_uv or self.perception.needs_uv,
                ground_truth=self.observe_ground_truth or self.perception.needs_ground_truth,
            )
            for cb in self.on_frame:
                cb(self._observation)
        return self._observation

    def action_ended(self) -> None:
        """Called by a node when it sees its primitive end (main thread, between primitives)."""
        if self.observe_after_actions and self.executor.active is None:
            self.observation()

    def segmentation(self) -> Segmentation:
        """Segmentation of the current frame (computed once per frame)."""
        return self.perception.segment(self.observation())

    def metrics(self) -> BagMetrics:
        """S, A_CH, E_CH and geometry of the current frame (computed once per frame)."""
        seg = self.segmentation()
        if self._metrics is None or self._metrics[0] != seg.index:
            assert self.calibration is not None
            self._metrics = (seg.index, compute_metrics(seg, self.calibration, self.params.plausibility))
        return self._metrics[1]

    def holding(self) -> frozenset[Arm]:
        """The grippers holding the bag after the latest action that moved the robot.

        Refused actions never moved it and are skipped. An action whose outcome does not
        say (``Outcome.holding`` is ``None``: a backend that does not report it, a fault,
        a cancelled motion) leaves it unknown, which reads as none held, as does a trial
        with no action yet: leaves then choose as the paper does.

        Returns:
            The holding grippers; empty if none or unknown.

        """
        for record in reversed(self.executor.records):
            outcome = record.outcome
            if outcome is None or outcome.status is OutcomeStatus.REFUSED:
                continue
            return outcome.holding or frozenset()
        return frozenset()

    @property
    def camera(self) -> CameraModel:
        """Pixel-to-table mapping of the current backend."""
        return self.backend.camera

    def metres_to_pixels(self, metres: float) -> float:
        """Convert a table distance to pixels at the image centre."""
        return metres / self.backend.camera.metres_per_pixel()
