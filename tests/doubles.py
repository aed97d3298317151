"""A scripted backend for tests: named bag states, and what each primitive does to them.

The bag's state is a label map (see :mod:`tests.segmentations`); the frame the tree
sees is that map coloured, with the map itself as ground truth, so the oracle
perception reads it back exactly. ``transitions`` says which state a primitive kind
leads to (a fixed name, or a queue consumed one call at a time); ``outcomes`` scripts
failures the same way. Everything sent is kept in :attr:`ScriptedBackend.executed`.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from autobag_bt.params import PAPER, Parameters
from autobag_bt.perception.oracle import OraclePerception
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.perception.service import PerceptionService
from autobag_bt.primitives import Arm, Primitive
from autobag_bt.robot.backend import BagCalibration, CancelToken, Observation, Outcome, OutcomeStatus
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.options import option
from autobag_bt.robot.workspace import Workspace
from autobag_bt.tree.context import Context
from tests import segmentations as S

_PALETTE = np.array([[30, 30, 30], [200, 200, 210], [220, 120, 120], [120, 220, 120]], np.uint8)


class ScriptedBackend:
    """A backend whose bag moves between scripted states.

    Args:
        states: Label maps (or Segmentations) by state name.
        initial: Name of the first state.
        transitions: Primitive kind -> next state name, or a list consumed per call
            (the last entry repeats).
        outcomes: Primitive kind -> list of outcome statuses (or whole outcomes, to script
            a message) consumed per call (``DONE`` once empty). A non-DONE outcome leaves
            the state unchanged.
        block: Make ``execute`` wait until cancelled (interrupt tests).

    Attributes:
        holding: Reported as :attr:`Outcome.holding` of every executed primitive (set it
            to script which grippers hold the bag; ``None``: not reported).
    """

    name = "scripted"

    def __init__(
        self,
        states: Mapping[str, np.ndarray | Segmentation],
        initial: str,
        transitions: Mapping[str, str | list[str]] | None = None,
        outcomes: Mapping[str, list[OutcomeStatus | Outcome]] | None = None,
        calibration: BagCalibration | None = None,
        block: bool = False,
    ) -> None:
        self.states = {k: (v.labels if isinstance(v, Segmentation) else v) for k, v in states.items()}
        self.state = initial
        self.transitions = {k: (list(v) if isinstance(v, list) else v) for k, v in (transitions or {}).items()}
        self.outcomes = {k: list(v) for k, v in (outcomes or {}).items()}
        self._calibration = calibration or S.calibration()
        h, w = self.states[initial].shape
        # Square pixels (3.5 mm): the image spans the table's 90 cm width and sees past its 70 cm depth.
        self._camera = CameraModel.top_down(w, h, 0.90, 0.90 * h / w)
        self._workspace = Workspace()
        self.block = block
        self.executed: list[Primitive] = []
        self.holding: frozenset[Arm] | None = None
        self.history: list[str] = [initial]
        self.stopped = 0
        self.homed = 0
        self.frames = 0
        self.started = threading.Event()
        self._rgb: dict[str, np.ndarray] = {}

    @property
    def workspace(self) -> Workspace:
        return self._workspace

    @property
    def camera(self) -> CameraModel:
        return self._camera

    @property
    def calibration(self) -> BagCalibration:
        return self._calibration

    def reset(self, seed: int | None = None) -> Observation:
        return self.observe()

    def observe(self, *, uv: bool = False, ground_truth: bool = False) -> Observation:
        labels = self.states[self.state]
        if self.state not in self._rgb:
            self._rgb[self.state] = _PALETTE[labels]
        self.frames += 1
        return Observation(rgb=self._rgb[self.state], camera=self._camera, index=self.frames, labels=labels)

    def execute(self, primitive: Primitive, cancel: CancelToken) -> Outcome:
        self.executed.append(primitive)
        self.started.set()
        if self.block:
            while not cancel.cancelled:
                threading.Event().wait(0.005)
            return Outcome(OutcomeStatus.CANCELLED, "cancelled")
        queue = self.outcomes.get(primitive.kind)
        scripted = queue.pop(0) if queue else OutcomeStatus.DONE
        status, message = (scripted.status, scripted.message) if isinstance(scripted, Outcome) else (scripted, "")
        if status is OutcomeStatus.DONE:
            nxt = self.transitions.get(primitive.kind)
            if isinstance(nxt, list):
                nxt = nxt.pop(0) if len(nxt) > 1 else nxt[0]
            if nxt is not None:
                self.state = nxt
                self.history.append(nxt)
        return Outcome(status, message, holding=self.holding)

    def home(self) -> Outcome:
        self.homed += 1
        self.holding = None if self.holding is None else frozenset()  # home opens the grippers
        return Outcome(OutcomeStatus.DONE, holding=self.holding)

    def stop(self) -> None:
        self.stopped += 1

    def close(self) -> None:
        self.stop()

    def kinds(self) -> list[str]:
        """Kinds of every primitive executed, in order."""
        return [p.kind for p in self.executed]


class TruthBackend(ScriptedBackend):
    """A scripted backend that also answers the judge (:class:`autobag_bt.robot.capabilities.GroundTruth`)."""

    def __init__(self, *args, placed: int = 2, contained: int = 2, lifted: bool = True, **kw) -> None:
        super().__init__(*args, **kw)
        self.answers = {"placed": placed, "contained": contained, "lifted": lifted}

    def objects_in_opening(self) -> int:
        return self.answers["placed"]

    def objects_in_bag(self) -> int:
        return self.answers["contained"]

    def bag_lifted(self) -> bool:
        return self.answers["lifted"]

    def bag_in_workspace(self) -> bool:
        return True


def make_context(
    backend: ScriptedBackend, *, threaded: bool = False, seed: int = 0, params: Parameters = PAPER
) -> Context:
    """A context over the scripted backend with the oracle perception."""
    return Context(
        backend=backend,
        perception=PerceptionService(OraclePerception()),
        executor=PrimitiveExecutor(backend, threaded=threaded),
        params=params,
        rng=np.random.default_rng(seed),
    )


def tick_to_end(tree: py_trees.trees.BehaviourTree, ctx: Context, max_ticks: int = 500) -> None:
    """Tick ``tree`` until its root ends (or ``max_ticks``), waiting for each threaded primitive; close the executor."""
    for _ in range(max_ticks):
        tree.tick()
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            break
        if ctx.executor.active is not None:
            ctx.executor.active.wait(1.0)
    ctx.executor.close()


def bag_states() -> dict[str, np.ndarray]:
    """Named states spanning the flowchart, drawn on the 256 x 256 test maps.

    With :func:`tests.segmentations.calibration` (flat area 10,000 px, rim hull 5,000 px):

    * ``crumpled``: small bag, S well below S1 = 0.55.
    * ``flat``: S above S1, no rim (Stage 1 must Compress + Flip).
    * ``sideways``: S above S1, rim band along one end (elongated hull: no upward opening).
    * ``upward``: a small round-ish opening, A_CH between A1 and A2 (Stage 2 needed).
    * ``ready``: a large round opening, A_CH above A2 and E_CH below E2.
    * ``off_centre``: ``flat`` shifted far to the right.
    * ``ready_off_centre``: ``ready`` shifted to the right, off centre.
    """
    return {
        "crumpled": S.flat_bag(size=(60, 50)).labels,
        "flat": S.flat_bag(size=(120, 60)).labels,
        "sideways": S.lying_bag(size=(120, 60)).labels,
        "upward": S.open_bag(rim_axes=(32, 14)).labels,
        "ready": S.open_bag(rim_axes=(40, 32)).labels,
        "off_centre": S.flat_bag(centre=(215, 128), size=(60, 50)).labels,
        "ready_off_centre": S.open_bag(centre=(200, 128), rim_axes=(40, 32)).labels,
    }


@dataclass(frozen=True)
class DoubleConfig:
    """The options a scripted backend takes from the command line (the ones a test sets are passed on)."""

    bag: str | None = option(None, help="bag name")
    seed: int | None = option(None, help="default seed", minimum=0)
    tier: int | None = option(None, help="initial-state tier", minimum=1, maximum=3)
    friction: str | None = option(None, help="table friction model")


class BackendEntryPoint:
    """An ``autobag_bt.backends`` entry point whose class calls ``factory`` with the options that were set."""

    Config = DoubleConfig

    def __init__(self, factory: Callable[..., Any]) -> None:
        self.factory = factory

    def load(self) -> BackendEntryPoint:
        return self

    def __call__(self, config: DoubleConfig) -> Any:
        return self.factory(**{k: v for k, v in dataclasses.asdict(config).items() if v is not None})


_UV_PAINT = np.array([[8, 4, 18], [14, 10, 30], [235, 30, 25], [40, 235, 60]], np.uint8)


class PaintedBackend(ScriptedBackend):
    """A scripted backend with UV lights: its UV frame shows the rim red and the handles green on a dark scene.

    Every ``seed`` resets to ``initial``. ``interrupt_after`` sends this process SIGINT
    (a Ctrl-C, which Python raises in the main thread) when that many primitives were
    executed, and then runs the primitive on; ``delay`` sleeps in every
    primitive (a slow robot, for kill tests). ``observe_randomised`` returns the state
    again with a darker regular frame (a simulator's randomised look).
    """

    name = "painted"

    def __init__(self, *args: Any, interrupt_after: int | None = None, delay: float = 0.0, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.initial = self.state
        self.interrupt_after = interrupt_after
        self.delay = delay
        self.resets: list[int | None] = []

    def reset(self, seed: int | None = None) -> Observation:
        self.resets.append(seed)
        self.state = self.initial
        return self.observe()

    def observe(self, *, uv: bool = False, ground_truth: bool = False) -> Observation:
        obs = super().observe()
        labels = self.states[self.state]
        return dataclasses.replace(obs, uv=_UV_PAINT[labels] if uv else None, labels=labels)

    def execute(self, primitive: Primitive, cancel: CancelToken) -> Outcome:
        if self.interrupt_after is not None and len(self.executed) == self.interrupt_after:
            os.kill(os.getpid(), signal.SIGINT)
        if self.delay:
            threading.Event().wait(self.delay)
        return super().execute(primitive, cancel)

    def observe_randomised(self, seed: int) -> tuple[Observation, dict[str, Any]]:
        gain = float(np.random.default_rng(seed).uniform(0.6, 0.9))
        obs = self.observe(uv=True, ground_truth=True)
        return dataclasses.replace(obs, rgb=(obs.rgb * gain).astype(np.uint8)), {"gain": gain}


def painted_states() -> dict[str, np.ndarray]:
    """The bag states a data-collection tree moves a :class:`PaintedBackend` through."""
    states = bag_states()
    return {k: states[k] for k in ("crumpled", "flat", "sideways", "upward")}


PAINTED_TRANSITIONS = {
    "Rotate": "sideways",
    "Shake": "flat",
    "Fold": "crumpled",
    "Compress": "crumpled",
    "Flip": "upward",
    "Recenter": "flat",
}
