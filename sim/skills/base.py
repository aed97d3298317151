"""What every physical primitive shares: the skill context, grasps, releases and the homing move.

The primitives themselves are grouped by the paper's stages (:mod:`sim.skills.stage1`,
:mod:`sim.skills.stage2`, :mod:`sim.skills.insertion`, :mod:`sim.skills.recenter`), one
function a primitive (Method, Action Primitives; Appendix values come in the typed
primitive's fields). Each takes a :class:`SkillContext` and the primitive, moves the
grippers through :class:`~sim.physics.control.Controller`, and records the measurements
that go into :attr:`autobag_bt.robot.backend.Outcome.data` in ``ctx.data``. Failures are
raised (:class:`~sim.physics.control.PlanningError`, :class:`MissedGraspError`, ...) and
mapped to outcomes by the backend, which also sends the grippers home afterwards.

Conventions shared by all primitives:

* Grasps happen at table height (the paper's rule): the TCP descends to the table with
  the fingers passing through the film, then the jaws close on whatever lies between
  them (:meth:`sim.physics.arms.Gripper.close`).
* One-arm primitives use the gripper on the grasp point's side of the table (x < 0:
  left), unless it is holding something.
* "Outward" is away from the bag's centre: tilted grippers keep their wrists outside.
* Self-collision of the film is switched on for the phases that need the two layers
  kept apart (:data:`sim.physics.world.SELF_COLLISION_PHASES`), as the backend's policy says.
* Times not fixed by the paper (speeds, settle pauses) are module constants here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from autobag_bt.robot.camera import CameraModel
from sim.physics.arms import HOME, Gripper, tool_frame
from sim.physics.bag import BagMesh
from sim.physics.control import Controller, PlanningError, Pose
from sim.physics.scene import CAMERA_HEIGHT, Scene

GRASP_Z = 0.003
"""TCP height (m) of a grasp at table height: fingertips on the table top."""
SURFACE_RADIUS = 0.02
"""Radius (m) around a pixel's table point over which the film's height is read."""
RIM_SEARCH = 0.08
"""Radius (m) around a point in the opening within which the rim's height is read."""
RIM_CORRIDOR = 0.02
"""Half-width (m) of a Dilate finger's path within which the rim ahead of it is looked for."""
FREE_SPEED = 1.0
"""Speed (m/s) of moves with nothing held."""
CARRY_SPEED = 0.4
"""Speed (m/s) of moves holding the bag."""
SETTLE = 0.6
"""Pause (s) after letting go, so the bag comes to rest before the next frame."""
TORQUE_FILTER = 0.05
"""Time constant (s) of the wrist torque low-pass filter."""


class MissedGraspError(RuntimeError):
    """A gripper closed on nothing."""


def rim_height(positions: np.ndarray, mesh: BagMesh, xy: np.ndarray, radius: float = RIM_SEARCH) -> float:
    """Height (m) of the rim's top within ``radius`` of ``xy`` (the whole rim's where none is near).

    What a depth camera reads on the rim around an opening.
    """
    rim = positions[mesh.rim_ring]
    near = np.linalg.norm(rim[:, :2] - xy, axis=1) < radius
    return float(rim[near, 2].max()) if near.any() else float(rim[:, 2].max())


@dataclass
class SkillContext:
    """What a primitive needs.

    Attributes:
        scene: The scene.
        ctl: The controller (stepping, motions).
        grippers: Both grippers by name.
        camera: Pixel <-> table mapping of the primitive's pixels.
        data: Measurements collected for the outcome.
        timestep_scale: Factor on the physics steps a skill sets itself (the insertion's
            drop step); below 1 when the backend runs a faulted primitive again.

    """

    scene: Scene
    ctl: Controller
    grippers: dict[str, Gripper]
    camera: CameraModel
    data: dict[str, Any] = field(default_factory=dict)
    timestep_scale: float = 1.0

    # ------------------------------------------------------------- geometry

    def xy(self, pixel: tuple[float, float]) -> np.ndarray:
        """Table point (m) of an image pixel."""
        return np.asarray(self.camera.pixel_to_table(pixel), dtype=float)

    def ray_xy(self, pixel: tuple[float, float], z: float) -> np.ndarray:
        """Where the camera ray through ``pixel`` is at height ``z`` (m): its ``(x, y)`` (m).

        The overhead camera is a pinhole :data:`~sim.physics.scene.CAMERA_HEIGHT` above the table
        centre, so a point at height ``z`` seen at a pixel lies ``1 - z / H`` of the way
        from the optical axis to the pixel's table point. The rim of a standing bag (34 cm
        high) 10 cm off the axis has its pixel's table point 12.9 cm off: 2.9 cm out, more
        than Dilate's 2 cm finger offset. A real cell reads ``z`` from its depth camera.
        """
        return self.xy(pixel) * (1.0 - z / CAMERA_HEIGHT)

    def rim_height(self, xy: np.ndarray, radius: float = RIM_SEARCH) -> float:
        """Height (m) of the rim's top around ``xy`` (see :func:`rim_height`)."""
        return rim_height(self.scene.positions, self.scene.mesh, xy, radius)

    def rim_ahead(self, xy: np.ndarray, direction: np.ndarray, width: float = RIM_CORRIDOR) -> float | None:
        """Height (m) of the rim where a finger at ``xy`` moving along ``direction`` meets it.

        The nearest rim vertex ahead within ``width`` of the finger's path; ``None`` if there is none.
        """
        rim = self.scene.positions[self.scene.mesh.rim_ring]
        rel = rim[:, :2] - xy
        along = rel @ direction
        across = np.abs(rel @ np.array([-direction[1], direction[0]]))
        ahead = (along > 0) & (across < width)
        if not ahead.any():
            return None
        return float(rim[ahead, 2][np.argmin(along[ahead])])

    def opening_xy(self, pixel: tuple[float, float]) -> tuple[np.ndarray, float]:
        """A pixel inside the opening as a point at the rim's height: ``((x, y), z)``.

        The opening is where the rim is, up to the rim's height above the table; the pixel's
        table point is off by the camera's parallax (:meth:`ray_xy`), so the height is read
        around the table point and the point taken on the ray at that height.
        """
        z = self.rim_height(self.xy(pixel))
        xy = self.ray_xy(pixel, z)
        z = self.rim_height(xy)
        return self.ray_xy(pixel, z), z

    def surface_point(self, pixel: tuple[float, float], radius: float = SURFACE_RADIUS) -> tuple[np.ndarray, float]:
        """The film a pixel sees: ``((x, y), z)`` of the topmost film within ``radius`` of its camera ray.

        What a depth camera reads at the pixel; the table point and height 0 where the ray
        meets no film.
        """
        ground = self.xy(pixel)
        x = self.scene.positions
        s = np.clip(1.0 - x[:, 2] / CAMERA_HEIGHT, 0.0, None)  # the ray at each vertex's height
        near = np.linalg.norm(x[:, :2] - ground * s[:, None], axis=1) < radius
        if not near.any():
            return ground, 0.0
        z = float(x[near, 2].max())
        return self.ray_xy(pixel, z), z

    def bag_centre(self) -> np.ndarray:
        """Centre (x, y) of the bag's vertices."""
        return self.scene.positions[:, :2].mean(axis=0)

    def clearance(self, xy: np.ndarray, radius: float = 0.08) -> float:
        """Height (m) above which the gripper is clear of the bag near ``xy``."""
        return max(0.12, self.surface_height(xy, radius) + 0.06)

    def outward(self, xy: np.ndarray) -> float:
        """Heading (rad) pointing from the bag's centre through ``xy``."""
        d = xy - self.bag_centre()
        if np.linalg.norm(d) < 0.02:
            d = np.array([math.copysign(1.0, xy[0]) or 1.0, 0.0])
        return math.atan2(d[1], d[0])

    def arm_for(self, xy: np.ndarray) -> str:
        """The free gripper on the side of ``xy``."""
        order = ("left", "right") if xy[0] < 0 else ("right", "left")
        for arm in order:
            g = self.grippers[arm]
            if g.grasp is None and g.held_object is None:
                return arm
        raise PlanningError("both grippers are holding something")

    # -------------------------------------------------------------- motions

    def go(
        self,
        arm: str,
        pos: np.ndarray,
        rot: np.ndarray | None = None,
        speed: float = FREE_SPEED,
        stop: Callable[[], bool] | None = None,
    ) -> None:
        """Move one gripper (until ``stop()`` is true, if given)."""
        g = self.grippers[arm]
        self.ctl.move({arm: (np.asarray(pos, float), g.rot if rot is None else rot)}, speed=speed, stop=stop)

    def approach(self, targets: dict[str, Pose]) -> None:
        """Fly grippers to above their targets (at the bag's clearance), then descend onto them."""
        above = {}
        for arm, (p, r) in targets.items():
            h = max(self.clearance(p[:2]), p[2])
            g = self.grippers[arm]
            if g.pos[2] < h - 1e-3:
                self.ctl.move({arm: (np.array([*g.pos[:2], h]), g.rot)}, speed=FREE_SPEED)
            above[arm] = (np.array([p[0], p[1], h]), r)
        self.ctl.move(above, speed=FREE_SPEED)
        self.ctl.move(targets, speed=0.4)

    def surface_height(self, xy: np.ndarray, radius: float = SURFACE_RADIUS) -> float:
        """Height (m) of the film's top within ``radius`` of ``xy`` (0 where there is none).

        What a depth camera over the table reads at that pixel.
        """
        x = self.scene.positions
        near = np.linalg.norm(x[:, :2] - xy, axis=1) < radius
        return float(x[near, 2].max()) if near.any() else 0.0

    def grasp(
        self, arms: dict[str, tuple[np.ndarray, np.ndarray]], heights: dict[str, float] | None = None
    ) -> dict[str, int]:
        """Approach grasps and close; raise :class:`MissedGraspError` on an empty grasp.

        Args:
            arms: ``{arm: (xy, rotation)}``.
            heights: TCP height (m) per arm; table height (:data:`GRASP_Z`) where not given.

        Returns:
            Tied vertices per arm.

        """
        heights = heights or {}
        targets = {a: (np.array([xy[0], xy[1], heights.get(a, GRASP_Z)]), r) for a, (xy, r) in arms.items()}
        for a in arms:
            self.grippers[a].set_finger_contacts(False)
        self.approach(targets)
        self.ctl.wait(0.05)
        result = {}
        for a in arms:
            g = self.grippers[a].close()
            if g is None:
                self.data[f"{a}_grasped_vertices"] = 0
                raise MissedGraspError(f"the {a} gripper closed on nothing at {np.round(arms[a][0], 3).tolist()}")
            result[a] = len(g.vertices)
            self.data[f"{a}_grasped_vertices"] = len(g.vertices)
            self.data[f"{a}_grasped_layers"] = g.n_layers
            self.ctl.must_hold.add(a)
        return result

    def release(self, arms: tuple[str, ...], settle: float = SETTLE) -> None:
        """Open grippers, back them off along their tool axes and let the bag settle."""
        for a in arms:
            self.ctl.must_hold.discard(a)
            self.grippers[a].open()
        backs = {}
        for a in arms:
            g = self.grippers[a]
            tool = g.rot[:, 2]
            away = tool if tool[2] > 0.1 else np.array([0.0, 0.0, 1.0])  # back off, never into the table
            backs[a] = (g.pos + away * 0.06 + np.array([0, 0, 0.02]), g.rot)
        self.ctl.move(backs, speed=0.5)
        if settle > 0:
            self.ctl.wait(settle)

    def home(self, arms: tuple[str, ...] = ("left", "right")) -> None:
        """Send free grippers home (up first, then across)."""
        moving = [a for a in arms if self.grippers[a].grasp is None and self.grippers[a].held_object is None]
        if not moving:
            return
        up = {}
        for a in moving:
            g = self.grippers[a]
            up[a] = (np.array([*g.pos[:2], max(g.pos[2], 0.3)]), g.rot)
        self.ctl.move(up, speed=FREE_SPEED)
        self.ctl.move({a: (np.array(HOME[a]), tool_frame(0.0)) for a in moving}, speed=FREE_SPEED)


def single_grasp(ctx: SkillContext, pixel: tuple[float, float], alpha: float = math.pi / 2) -> tuple[str, np.ndarray]:
    """Grasp at ``pixel`` with the free gripper on its side, wrist outward at ``alpha``: the arm and the point."""
    xy = ctx.xy(pixel)
    arm = ctx.arm_for(xy)
    heading = ctx.outward(xy)
    rot = tool_frame(heading, alpha)
    ctx.grasp({arm: (xy, rot)})
    return arm, xy


def lift_grasped(ctx: SkillContext, arm: str, height: float, speed: float = CARRY_SPEED) -> None:
    """Raise ``arm``'s gripper straight up to ``height`` (m)."""
    g = ctx.grippers[arm]
    ctx.go(arm, np.array([g.pos[0], g.pos[1], height]), speed=speed)


def place(ctx: SkillContext, arm: str, xy: np.ndarray, height: float = 0.03) -> None:
    """Carry ``arm``'s gripper down to ``xy`` at ``height`` (m) and let go."""
    ctx.go(arm, np.array([xy[0], xy[1], height]), speed=CARRY_SPEED)
    ctx.release((arm,))
