"""The run log: what a trial did, tick by tick and action by action.

Layout of a run directory::

    RUN_DIR/
      log.jsonl        one JSON object a line: "start", "initial" (metrics of the first
                       frame), "tick" (the nodes that tick visited and their statuses,
                       only when the visited path or a status changed), "action"
                       (primitive, parameters, outcome, metrics of the frame after it),
                       "end" (as result.json)
      steps/NNN_<kind>.png   overhead frame | segmentation overlay after each action
                             (initial.png: before the first); NNN_<kind>_labels.png: the
                             class map itself (uint8, 0 background, 1 bag, 2 rim, 3 handle)
      tree.dot         the tree as Graphviz DOT
      trial.mp4        the trial as a video: each step image held for STEP_HOLD_S and, from a
                       backend that records motion (robot.capabilities.MotionSource), the robot moving
                       in between, beside the last decision frame's segmentation
      result.json      summary (written last, also on Ctrl-C and on errors)

Every line is flushed when written, so a crash or Ctrl-C loses nothing already logged.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np
import py_trees

from autobag_bt.perception.overlay import overlay
from autobag_bt.perception.segmentation import Segmentation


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
        images: Write a step image per action.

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
        self._video: cv2.VideoWriter | None = None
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

    def motion(self, frames: list[np.ndarray], caption: str) -> int:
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
        for rgb in frames:
            left = cv2.resize(np.asarray(rgb, np.uint8), (half, h), interpolation=cv2.INTER_AREA)
            frame = np.concatenate([bar, np.concatenate([left, right], axis=1)], axis=0)
            self._video_frame(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        return len(frames)

    def _video_frame(self, bgr: np.ndarray) -> None:
        """Append a frame to ``trial.mp4`` (opened on the first frame, at that frame's size)."""
        if self._video is None:
            h, w = bgr.shape[:2]
            self._video_size = (w - w % 2, h - h % 2)  # even sizes for MPEG-4
            self._video = cv2.VideoWriter(
                str(self.dir / "trial.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), self.video_fps, self._video_size
            )
        assert self._video_size is not None
        self._video.write(cv2.resize(bgr, self._video_size, interpolation=cv2.INTER_AREA))

    def write_json(self, name: str, data: dict[str, Any]) -> Path:
        """Write a JSON file in the run directory (atomically)."""
        path = self.dir / name
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(jsonable(data), indent=2) + "\n")
        tmp.replace(path)
        return path

    def close(self) -> None:
        """Flush and close the log and the video."""
        if self._video is not None:
            self._video.release()
            self._video = None
        if not self._log.closed:
            self._log.close()
