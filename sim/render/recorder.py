"""Frames of the cell in motion for the trial video (:class:`autobag_bt.robot.capabilities.MotionSource`).

:class:`MotionRecorder` renders a three-quarter view of the table, both grippers and the
bag at a fixed rate of *simulated* time while primitives run, so a video plays at the
speed the robot moved whatever the machine's speed. It owns its own GL context (MuJoCo's
:class:`mujoco.Renderer`), made in the thread that renders: primitives run in the skill
runner's worker thread, the overhead camera renders in the controller's.
"""

from __future__ import annotations

import threading
from collections import deque

import mujoco
import numpy as np

from sim.render.overhead import skin_only_option

VIEW_SIZE = (320, 240)
"""Width and height (px) of a motion frame."""
VIEW = {"lookat": (0.0, 0.0, 0.12), "distance": 1.45, "azimuth": 120.0, "elevation": -32.0}
"""Free camera of the motion view: in front of the table and to the right, looking down at 32 deg."""


class MotionRecorder:
    """Renders the cell every ``1 / fps`` seconds of simulated time into a frame buffer.

    Args:
        model: The compiled scene.
        data: Its state.
        fps: Frames per second of simulated time.
        max_frames: Frames kept at most (the oldest are dropped) so a long primitive
            cannot exhaust memory.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, fps: float = 10.0, max_frames: int = 1200) -> None:
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.model, self.data = model, data
        self.period = 1.0 / float(fps)
        self.max_frames = int(max_frames)
        self._frames: deque[np.ndarray] = deque(maxlen=self.max_frames)
        self._next_t = -np.inf
        self._renderer: mujoco.Renderer | None = None
        self._thread: int | None = None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.lookat[:] = VIEW["lookat"]
        self._camera.distance = VIEW["distance"]
        self._camera.azimuth = VIEW["azimuth"]
        self._camera.elevation = VIEW["elevation"]
        self._option = skin_only_option()

    def _get_renderer(self) -> mujoco.Renderer:
        me = threading.get_ident()
        if self._renderer is None or self._thread != me:
            # A GL context is current in one thread at a time: each thread gets its own.
            self._renderer = mujoco.Renderer(self.model, VIEW_SIZE[1], VIEW_SIZE[0])
            self._thread = me
        return self._renderer

    def capture(self) -> np.ndarray:
        """Render one frame now and keep it."""
        r = self._get_renderer()
        r.update_scene(self.data, camera=self._camera, scene_option=self._option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False  # 6-20x slower on CPU
        frame = r.render().copy()
        self._frames.append(frame)  # the oldest falls out beyond max_frames
        return frame

    def on_step(self) -> None:
        """Physics-step observer: capture when the next frame time has come."""
        t = float(self.data.time)
        if t < self._next_t - 2 * self.period:  # time went back (a restored snapshot)
            self._next_t = t
        if t + 1e-9 >= self._next_t:
            self.capture()
            self._next_t = max(self._next_t + self.period, t + 0.5 * self.period)

    def restart(self) -> None:
        """Forget pending frames and the frame clock (a new trial; simulated time went back)."""
        self._frames.clear()
        self._next_t = -np.inf

    def frame_count(self) -> int:
        """Frames held now (a mark for :meth:`rewind`)."""
        return len(self._frames)

    def rewind(self, keep: int) -> None:
        """Drop the frames after the first ``keep`` and restart the frame clock.

        For a motion run again from a restored state: what the failed run filmed is not
        what happened, and simulated time went back.
        """
        while len(self._frames) > keep:
            self._frames.pop()
        self._next_t = -np.inf

    def drain(self) -> list[np.ndarray]:
        """The frames since the last call, oldest first."""
        out = list(self._frames)
        self._frames.clear()
        return out

    def release(self) -> None:
        """Free the GL context; call it from the thread that rendered (made again on the next frame).

        A context freed by the garbage collector in another thread fails there, so the
        backend releases it at the end of every primitive, in the thread that ran it.
        """
        if self._renderer is not None and self._thread == threading.get_ident():
            self._renderer.close()
            self._renderer = None
            self._thread = None

    close = release
