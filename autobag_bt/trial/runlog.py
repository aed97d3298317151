"""The run log: what a trial did, tick by tick and action by action.

Layout of a run directory::

    RUN_DIR/
      log.jsonl        one JSON object a line: "start", "initial" (metrics of the first
                       frame), "tick" (the nodes that tick visited and their statuses,
                       only when the visited path or a status changed), "action"
                       (primitive, parameters, outcome, metrics of the frame after it,
                       its step image), "end" (as result.json); a frame's metrics are
                       S and the rim hull's A_CH and E_CH, with the whole bag's hull's
                       A_CH and E_CH under "bag_hull" (what AB-P's checks test)
      steps/NNN_<kind>.png   overhead frame | segmentation overlay after each action
                             (initial.png: before the first); NNN_<kind>_labels.png: the
                             class map itself (uint8, 0 background, 1 bag, 2 rim, 3 handle)
      tree.dot         the tree as Graphviz DOT
      trial.mp4        the trial as a video: each step image held for STEP_HOLD_S and, from a
                       backend that records motion (robot.capabilities.MotionSource), the robot moving
                       in between, beside the last decision frame's segmentation
      result.json      summary, written last (atomically, once the log is closed and the
                       video finalised), also on Ctrl-C and on errors: a run directory
                       that holds it is complete

Every line is flushed when written, so a crash or Ctrl-C loses nothing already logged.
An interrupt (Ctrl-C, or SIGTERM turned into one) that lands while an action is logged
cuts its motion clip or step image short, never its event: the event is written first
(saying what was not written), and the interrupt goes on after it.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np
import py_trees

from autobag_bt.perception.metrics import BagMetrics
from autobag_bt.perception.overlay import overlay
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import Observation
from autobag_bt.robot.executor import ActionRecord
from autobag_bt.trial.signals import interrupts_deferred


def jsonable(v: Any) -> Any:
    """``v`` with numpy values as Python ones and non-finite floats as strings (``"inf"``).

    ``json.dumps`` would write ``Infinity``/``NaN``, which strict JSON readers refuse; an
    E_CH of a bag whose rim is hidden is infinite.
    """
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, np.generic):
        return jsonable(v.item())
    return v


VIDEO_FPS = 10.0
"""Frame rate of ``trial.mp4`` (motion frames are recorded at this rate of simulated time)."""
STEP_HOLD_S = 0.5
"""How long (s of video) each decision frame is shown."""


INTERRUPTED = "interrupted (Ctrl-C or SIGTERM)"
"""Why an image or metric was not written when an interrupt cut it short."""


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through ``<name>.tmp``, so a crash never leaves half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def metrics_fields(m: BagMetrics, bag_hull: BagMetrics | None = None) -> dict[str, Any]:
    """The metrics of a frame as the run log writes them.

    Args:
        m: The frame's metrics (the rim's hull: the paper's A_CH and E_CH).
        bag_hull: The same frame's metrics of the whole bag's hull (``hull="bag"``, what
            an opening check with ``source: bag`` tests, AB-P's); written under
            ``bag_hull`` as ``A_CH``, ``E_CH``, ``valid`` and ``reason``.
    """
    out = {
        "S": m.area_ratio,
        "A_CH": m.hull_area_ratio,
        "E_CH": m.elongation,
        "valid": m.valid,
        "reason": m.reason,
        "opening_centre": m.opening_centre,
        "handle_pixels": m.handle_pixels,
    }
    if bag_hull is not None:
        out["bag_hull"] = {
            "A_CH": bag_hull.hull_area_ratio,
            "E_CH": bag_hull.elongation,
            "valid": bag_hull.valid,
            "reason": bag_hull.reason,
        }
    return out


def _metrics_caption(m: BagMetrics | None) -> str:
    return "" if m is None else f"S={m.area_ratio:.2f} A={m.hull_area_ratio:.2f} E={m.elongation:.1f}"


def _preorder(node: py_trees.behaviour.Behaviour) -> Iterator[py_trees.behaviour.Behaviour]:
    """``node`` and its descendants, each parent before its children (the order a tree reads)."""
    yield node
    for child in node.children:
        yield from _preorder(child)


def caption_bar(width: int, text: str) -> np.ndarray:
    """A white 22-px RGB strip with a caption."""
    bar = np.full((22, width, 3), 255, np.uint8)
    cv2.putText(bar, text[:90], (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return bar


class RunLog:
    """Writes a run directory.

    The tree's ticks are seen through py_trees' own
    :class:`~py_trees.visitors.SnapshotVisitor` (:meth:`follow` attaches it), so a
    "tick" event lists the nodes that tick visited: a memory Sequence's child that
    finished on an earlier tick is not ticked again, and is not logged as visited.

    Args:
        out_dir: The run directory (created).
        images: Write step images and ``trial.mp4``.

    Attributes:
        snapshot: The visitor that records each tick's visited nodes and statuses.
    """

    def __init__(self, out_dir: Path, *, images: bool = True) -> None:
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.images = images
        if images:
            (self.dir / "steps").mkdir(exist_ok=True)
        self._log: IO[str] = open(self.dir / "log.jsonl", "w", buffering=1)  # noqa: SIM115 - closed in close()
        self.snapshot = py_trees.visitors.SnapshotVisitor()
        self._tick_logged: int | None = None
        self._actions: set[int] = set()
        self._video: cv2.VideoWriter | None = None
        self._video_frames = 0
        self._video_size: tuple[int, int] | None = None
        self.video_fps = VIDEO_FPS
        self._last_panel: np.ndarray | None = None
        self.t0 = time.time()

    def event(self, kind: str, **fields: Any) -> None:
        """Append one line."""
        self._log.write(json.dumps(jsonable({"event": kind, "t": round(time.time() - self.t0, 4), **fields})) + "\n")

    def follow(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Attach :attr:`snapshot` to ``tree``, so that :meth:`tick` can log what each tick visited."""
        tree.add_visitor(self.snapshot)

    def tick(self, tree: py_trees.trees.BehaviourTree) -> None:
        """Log the nodes the last tick visited, if the visited path or a status changed.

        The event is ``{"event": "tick", "tick": N, "tip": NAME, "visited": {NAME:
        STATUS}}``, nodes parents first. py_trees' ``SnapshotVisitor.changed`` flags a new
        node or status on the path; a path that only got shorter counts as a change too.
        A tick is logged at most once, and only while :attr:`snapshot` follows ``tree``.
        """
        snap = self.snapshot
        if tree.count == self._tick_logged or snap not in tree.visitors or not snap.visited:
            return
        if not snap.changed and snap.visited.keys() == snap.previously_visited.keys():
            return
        self._tick_logged = tree.count
        tip = tree.root.tip()
        visited = {n.name: snap.visited[n.id].value for n in _preorder(tree.root) if n.id in snap.visited}
        self.event("tick", tick=tree.count, tip=tip.name if tip else None, visited=visited)

    def initial(
        self, obs: Observation, seg: Segmentation | None, metrics: BagMetrics, bag_hull: BagMetrics | None = None
    ) -> None:
        """Log the first frame: its step image (``steps/initial.png``) and an "initial" event.

        ``bag_hull``: the frame's metrics of the whole bag's hull (:func:`metrics_fields`).
        """
        if self.images:
            self.step_image(-1, "initial", obs.rgb, seg, f"initial state  {_metrics_caption(metrics)}")
        self.event("initial", metrics=metrics_fields(metrics, bag_hull))

    def has_action(self, index: int) -> bool:
        """Whether the "action" event of action ``index`` is in ``log.jsonl``."""
        return index in self._actions

    def action(
        self,
        record: ActionRecord,
        obs: Observation | None,
        seg: Segmentation | None,
        metrics: BagMetrics | None,
        motion_frames: Sequence[np.ndarray] = (),
        *,
        error: str | None = None,
        motion_error: str | None = None,
        bag_hull: BagMetrics | None = None,
    ) -> None:
        """Log a finished action: its motion clip and step image, then its "action" event.

        The event is ``record.to_dict()`` with ``metrics_after`` (the frame after it),
        ``motion_frames`` (frames of the robot moving put into ``trial.mp4``) and
        ``image`` (the step image, relative to the run directory). What was not written
        says why: ``metrics_error``, ``motion_error``, ``image_error`` (``image`` then
        null). An interrupt in the motion clip cuts the clip, and the step image is still
        drawn; an interrupt in the step image leaves it out. Either way the event is
        written, and only then is the interrupt raised again.

        Args:
            record: The action, ended.
            obs: The frame after it; ``None`` if none could be captured.
            seg: Its segmentation (``None``: the overlay shows the frame alone).
            metrics: Its metrics; ``None`` if they could not be computed.
            motion_frames: RGB frames of the robot moving during the action, oldest first.
            error: Why ``obs`` or ``metrics`` is missing (``metrics_error``).
            motion_error: Why the motion clip could not be had (``motion_error``).
            bag_hull: The frame's metrics of the whole bag's hull (:func:`metrics_fields`).
        """
        fields: dict[str, Any] = record.to_dict()
        if metrics is not None:
            fields["metrics_after"] = metrics_fields(metrics, bag_hull)
        if error is not None:
            fields["metrics_error"] = error
        if motion_error is not None:
            fields["motion_error"] = motion_error
        interrupt: KeyboardInterrupt | None = None
        kind = record.primitive.kind
        if self.images and motion_frames:
            before = self._video_frames
            try:
                self.motion(motion_frames, f"#{record.index} {kind} ({record.node})")
            except KeyboardInterrupt as e:
                interrupt = e
                written = self._video_frames - before
                fields["motion_error"] = f"{INTERRUPTED}: {written} of {len(motion_frames)} frames written"
            except Exception as e:  # the log must not end the trial
                fields["motion_error"] = f"{type(e).__name__}: {e}"
            fields["motion_frames"] = self._video_frames - before
        if self.images:
            fields["image"] = None
            if obs is None:
                fields["image_error"] = f"no frame: {error}"
            else:
                outcome = record.outcome.status.value if record.outcome else "?"
                caption = f"#{record.index} {kind} ({record.node}): {outcome}  {_metrics_caption(metrics)}"
                try:
                    path = self.step_image(record.index, kind, obs.rgb, seg, caption)
                    fields["image"] = str(path.relative_to(self.dir))
                except KeyboardInterrupt as e:
                    interrupt = interrupt or e
                    fields["image_error"] = INTERRUPTED
                except Exception as e:  # the log must not end the trial
                    fields["image_error"] = f"{type(e).__name__}: {e}"
        with interrupts_deferred():
            self.event("action", **fields)
            self._actions.add(record.index)
        if interrupt is not None:
            raise interrupt

    def step_image(self, index: int, kind: str, rgb: np.ndarray, seg: Segmentation | None, caption: str) -> Path:
        """Write the frame after action ``index`` beside its segmentation overlay."""
        panel = np.concatenate([rgb, overlay(rgb, seg)], axis=1)
        scale = max(1, 320 // panel.shape[0])
        panel = cv2.resize(panel, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        self._last_panel = panel
        bar = caption_bar(panel.shape[1], caption)
        stem = "initial" if index < 0 else f"{index:03d}_{kind}"
        path = self.dir / "steps" / f"{stem}.png"
        if seg is not None:
            cv2.imwrite(str(self.dir / "steps" / f"{stem}_labels.png"), seg.labels)
        bgr = cv2.cvtColor(np.concatenate([bar, panel], axis=0), cv2.COLOR_RGB2BGR)
        cv2.imwrite(str(path), bgr)
        for _ in range(max(1, round(self.video_fps * STEP_HOLD_S))):
            self._video_frame(bgr)
        return path

    def motion(self, frames: Sequence[np.ndarray], caption: str) -> int:
        """Append frames of the robot moving to ``trial.mp4``.

        Each RGB frame fills the left half of the video, beside the segmentation overlay
        of the last decision frame (what the action was chosen from).

        Args:
            frames: RGB frames, oldest first (any size: they are fitted).
            caption: Caption of these frames (the running action).

        Returns:
            Frames written (0 before the first step image, which sets the video's size).
        """
        if not frames or self._last_panel is None:
            return 0
        h, w = self._last_panel.shape[:2]
        half = w // 2
        right = self._last_panel[:, half:]
        bar = caption_bar(w, caption)
        for rgb in frames:  # an interrupt may end this early: what was written stays
            left = cv2.resize(np.asarray(rgb, np.uint8), (half, h), interpolation=cv2.INTER_AREA)
            frame = np.concatenate([bar, np.concatenate([left, right], axis=1)], axis=0)
            self._video_frame(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        return len(frames)

    def _video_frame(self, bgr: np.ndarray) -> None:
        """Append a frame to ``trial.mp4`` (opened on the first frame, at that frame's size)."""
        if self._video is None:
            h, w = bgr.shape[:2]
            self._video_size = (w - w % 2, h - h % 2)  # even sizes for MPEG-4
            with interrupts_deferred():  # a writer made is a writer kept (and released by close)
                self._video = cv2.VideoWriter(
                    str(self.dir / "trial.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), self.video_fps, self._video_size
                )
        assert self._video_size is not None
        self._video.write(cv2.resize(bgr, self._video_size, interpolation=cv2.INTER_AREA))
        self._video_frames += 1

    def write_json(self, name: str, data: dict[str, Any]) -> Path:
        """Write a JSON file in the run directory (atomically)."""
        path = self.dir / name
        write_atomic(path, json.dumps(jsonable(data), indent=2) + "\n")
        return path

    def close(self) -> None:
        """Flush and close the log and finalise the video (an interrupt waits until both are done).

        A video that an interrupt left without a frame is removed: no player opens it.
        """
        with interrupts_deferred():
            try:
                if self._video is not None:
                    self._video.release()
                    self._video = None
                    if self._video_frames == 0:
                        (self.dir / "trial.mp4").unlink(missing_ok=True)
            finally:
                if not self._log.closed:
                    self._log.close()
