"""The paper's primitives, executed physically in the simulated cell.

One function per primitive (Method, Action Primitives; Appendix values come in the
typed primitive's fields). Each takes a :class:`SkillContext` and the primitive, moves
the grippers through :class:`~sim.control.Controller`, and returns the measurements
that go into :attr:`autobag_bt.robot.backend.Outcome.data`. Failures are raised
(:class:`~sim.control.PlanningError`, :class:`MissedGraspError`, ...) and mapped to outcomes
by the backend, which also sends the grippers home afterwards.

Conventions shared by all primitives:

* Grasps happen at table height (the paper's rule): the TCP descends to the table with
  the fingers passing through the film, then the jaws close on whatever lies between
  them (:meth:`sim.arms.Gripper.close`).
* One-arm primitives use the gripper on the grasp point's side of the table (x < 0:
  left), unless it is holding something.
* "Outward" is away from the bag's centre: tilted grippers keep their wrists outside.
* Self-collision of the film is switched on for the phases that need the two layers
  kept apart (:data:`SELF_COLLISION_PHASES`), as the backend's policy says.
* Times not fixed by the paper (speeds, settle pauses) are module constants here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from autobag_bt.primitives import (
    Compress,
    Dilate,
    Flip,
    Fold,
    InsertObjects,
    Lift,
    PinPull,
    Primitive,
    Recenter,
    Rotate,
    Shake,
)
from autobag_bt.robot.camera import CameraModel
from sim import metrics
from sim.arms import HOME, OBJECT_GRASP_DEPTH, Gripper, rotation, tool_frame
from sim.bag import BagMesh
from sim.control import Controller, GraspLostError, PlanningError, Pose
from sim.filters import LowPass
from sim.scene import CAMERA_HEIGHT, OBJECT_HEIGHT, WRIST_OFFSET, Scene

GRASP_Z = 0.003
"""TCP height (m) of a grasp at table height: fingertips on the table top."""
SURFACE_RADIUS = 0.02
"""Radius (m) around a pixel's table point over which the film's height is read."""
RIM_SEARCH = 0.08
"""Radius (m) around a point in the opening within which the rim's height is read."""
RIM_CORRIDOR = 0.02
"""Half-width (m) of a Dilate finger's path within which the rim ahead of it is looked for."""
HANDLE_GRASP_DEPTH = 0.03
"""How far (m) below the film's top Pin-Pull's jaws close on a handle standing off the table."""
FREE_SPEED = 1.0
"""Speed (m/s) of moves with nothing held."""
CARRY_SPEED = 0.4
"""Speed (m/s) of moves holding the bag."""
SETTLE = 0.6
"""Pause (s) after letting go, so the bag comes to rest before the next frame."""
SWING_LENGTH = 0.5
"""Horizontal length (m) of Shake's closing swing."""
SWING_SPEED = 0.7
"""Speed (m/s) of Shake's closing swing."""
PIN_FORCE = 5.0
"""Normal force (N) a pinning finger presses the film onto the table with."""
PIN_RADIUS = 0.025
"""Radius (m) of the film patch a pinning finger presses."""
DILATE_SPEED = 0.05
"""Speed (m/s) of each Dilate finger."""
TORQUE_FILTER = 0.05
"""Time constant (s) of the wrist torque low-pass filter."""
DILATE_DEPTH = 0.03
"""How far (m) below the local rim Dilate's fingers go: just under the rim, which is
what they must spread (8 cm down they spread the walls and the rim stayed as it was:
a tier-1 bag's A_CH went 0.24 -> 0.30 at 8 cm, 0.24 -> 0.46 at 3 cm)."""
DILATE_EASE = 0.01
"""How far (m) Dilate's fingers move back toward the centre before they are withdrawn (at
most as far as they spread: the two must stay apart)."""
PULL_SPEED = 0.10
"""Speed (m/s) of Pin-Pull's pull."""
PULL_CLEARANCE = 0.09
"""Horizontal distance (m) the pulling wrist keeps from the wrist of a gripper already
holding the bag: the arm model's 6 cm wrist gap and 3 cm to spare."""
PULL_MIN_TILT = math.radians(45.0)
"""Least angle (rad) of the pulling tool with the table when it tilts away from the held gripper."""
DROP_TIMESTEP = 2e-3
"""Physics step (s) while a released object falls into the bag (notes: 5 ms lets it through the film)."""
LIFT_SPEED = 0.3
"""Speed (m/s) of Lift."""
COMPRESS_LOW = 0.05
"""Height (m) of Compress's grasp point at the bottom of each press."""
COMPRESS_SPEED = 0.4
"""Speed (m/s) of Compress's lifts and presses."""
COMPRESS_WEIGH = 0.3
"""Time (s) Compress holds still at the top of a lift to weigh the hanging bag."""
COMPRESS_CONTACT = 0.4
"""The bag meets the table when the wrist's pull falls below this share of its hanging weight."""
COMPRESS_DEPTH = 0.05
"""How far (m) Compress presses on past the contact."""
INSERT_SPEED = 0.3
"""Speed (m/s) at which an object is lowered into the opening."""
INSERT_RESIST = 15.0
"""Push (N) of the film on an object being lowered at which it is let go where it is.

A held object is driven like the grippers, so film that will not give (a crumpled top
over the mouth, the walls of a standing bag) is stretched by whatever force the descent
needs; the walls then buckle and the stored energy throws the 10 g bag (tier-1 seed 2:
37 N, the bag on the floor). Entering an open bag it peaks at 12 N (20 ms low-pass)."""
RESIST_FILTER = 0.02
"""Time constant (s) of the low-pass on the film's push on a lowered object."""
SELF_COLLISION_PHASES = frozenset({"Compress", "Flip", "Dilate", "PinPull", "InsertObjects", "Lift", "settle"})
"""Primitives (and the reset's settling) during which, under the ``auto`` policy, the
film collides with itself: whenever the opening or the layers' order matters."""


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

        The overhead camera is a pinhole :data:`~sim.scene.CAMERA_HEIGHT` above the table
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


def _single_grasp(ctx: SkillContext, pixel: tuple[float, float], alpha: float = math.pi / 2) -> tuple[str, np.ndarray]:
    xy = ctx.xy(pixel)
    arm = ctx.arm_for(xy)
    heading = ctx.outward(xy)
    rot = tool_frame(heading, alpha)
    ctx.grasp({arm: (xy, rot)})
    return arm, xy


def _lift(ctx: SkillContext, arm: str, height: float, speed: float = CARRY_SPEED) -> None:
    g = ctx.grippers[arm]
    ctx.go(arm, np.array([g.pos[0], g.pos[1], height]), speed=speed)


def _place(ctx: SkillContext, arm: str, xy: np.ndarray, height: float = 0.03) -> None:
    ctx.go(arm, np.array([xy[0], xy[1], height]), speed=CARRY_SPEED)
    ctx.release((arm,))


def recenter(ctx: SkillContext, p: Recenter) -> None:
    """Grasp, lift, carry the grasp point to the workspace centre, place."""
    arm, _ = _single_grasp(ctx, p.point)
    _lift(ctx, arm, p.lift_height)
    ctx.go(arm, np.array([0.0, 0.0, p.lift_height]), speed=CARRY_SPEED)
    _place(ctx, arm, np.zeros(2))


def rotate(ctx: SkillContext, p: Rotate) -> None:
    """Grasp, lift, rotate the gripper by Euler angles (x, y, z), place."""
    arm, xy = _single_grasp(ctx, p.point)
    _lift(ctx, arm, p.lift_height)
    g = ctx.grippers[arm]
    r = rotation(np.array([0, 0, 1.0]), p.gamma) @ rotation(np.array([0, 1.0, 0]), p.beta)
    r = r @ rotation(np.array([1.0, 0, 0]), p.alpha)
    ctx.ctl.move({arm: (g.pos, r @ g.rot)}, speed=CARRY_SPEED, angular_speed=1.5)
    ctx.data["rotated_deg"] = math.degrees(p.gamma)
    _place(ctx, arm, g.pos[:2])


def shake(ctx: SkillContext, p: Shake) -> None:
    """Grasp, lift, k_s side-to-side wrist swings of amplitude l at f Hz, then swing the bag down."""
    arm, xy = _single_grasp(ctx, p.point)
    _lift(ctx, arm, p.lift_height)
    g = ctx.grippers[arm]
    r0, p0 = g.rot, g.pos
    wrist = p0 + r0[:, 2] * WRIST_OFFSET
    axis = np.array([0.0, 1.0, 0.0])  # the wrist turns side to side (the swing is along x)
    period = 1.0 / p.frequency
    duration = p.repetitions * period

    def path(t: float) -> dict[str, Pose]:
        ramp = min(1.0, t / (0.25 * period), (duration - t) / (0.25 * period))
        th = p.amplitude * ramp * math.sin(2 * math.pi * t / period)
        r = rotation(axis, th) @ r0
        return {arm: (wrist - r[:, 2] * WRIST_OFFSET, r)}

    ctx.ctl.follow(path, duration)
    # The swing: come down while sweeping across the table, then draw the gripper along
    # the table top, so that the bag trails behind it and is laid out flat.
    # The swing comes down towards the table centre; the hanging bag swings ahead of the
    # gripper and lands beyond it, so the gripper stops half a bag short of the centre.
    here = g.pos[:2]
    heading = -here / np.linalg.norm(here) if np.linalg.norm(here) > 0.05 else np.array([1.0, 0.0])
    half_bag = 0.45 * ctx.scene.mesh.spec.flat_length
    end = np.array([*(-half_bag * heading), 0.03])
    start = end[:2] - SWING_LENGTH * heading
    start = np.clip(start, [-0.42, -0.32], [0.42, 0.32])
    ctx.ctl.move({arm: (np.array([*start, p.lift_height]), r0)}, speed=CARRY_SPEED)
    low = np.array([*(start + 0.6 * (end[:2] - start)), 0.08])
    ctx.ctl.move({arm: (low, r0)}, speed=SWING_SPEED)
    ctx.ctl.move({arm: (end, r0)}, speed=0.3)
    ctx.data["shake_s"] = duration
    ctx.release((arm,))


def fold(ctx: SkillContext, p: Fold) -> None:
    """Grasp, lift, move outward by d, then inward and down to fold, release."""
    arm, xy = _single_grasp(ctx, p.point)
    _lift(ctx, arm, p.lift_height)
    o = np.array(p.outward(ctx.camera))
    g = ctx.grippers[arm]
    out = np.array([*(xy + o * p.distance), p.lift_height])
    out[:2] = np.clip(out[:2], [-0.44, -0.34], [0.44, 0.34])
    ctx.go(arm, out, speed=CARRY_SPEED)
    back = np.array([*(xy - o * p.distance * 0.5), 0.03])
    ctx.go(arm, back, speed=CARRY_SPEED)
    del g
    ctx.release((arm,))


def compress(ctx: SkillContext, p: Compress) -> None:
    """Grasp at angle alpha, then k_c times: lift into midair, press down until the bag meets the table, pause.

    "Until contact with the workspace" is read off the wrist: the weight of the hanging bag
    (weighed at the top of each lift) falls as the table takes it; the press goes
    on :data:`COMPRESS_DEPTH` past that point (never below :data:`COMPRESS_LOW`), which
    squeezes the air through the opening, and the last press lets go there.
    """
    arm, xy = _single_grasp(ctx, p.point, alpha=p.alpha)
    g = ctx.grippers[arm]
    rot = g.rot
    dt = ctx.scene.model.opt.timestep
    # The weight the wrist carries, not the ties' net pull: that stayed at 0.1-0.2 N from
    # the film crumpling under the grasp, so a bag already on the table was pressed on
    # until the pinch slipped (12 N).
    contacts = []
    for _ in range(p.repetitions):
        ctx.ctl.move({arm: (np.array([xy[0], xy[1], p.lift_height]), rot)}, speed=COMPRESS_SPEED)
        weight = 0.0
        for _ in range(max(1, round(COMPRESS_WEIGH / dt))):
            ctx.ctl.step()
            weight += g.held_weight() * dt / COMPRESS_WEIGH
        load = LowPass(TORQUE_FILTER, weight)

        def touched(load: LowPass[float] = load, weight: float = weight) -> bool:
            return load.update(g.held_weight(), dt) < COMPRESS_CONTACT * weight

        ctx.ctl.move({arm: (np.array([xy[0], xy[1], COMPRESS_LOW]), rot)}, speed=COMPRESS_SPEED, stop=touched)
        contacts.append(round(float(g.pos[2]), 3))
        low = max(COMPRESS_LOW, float(g.pos[2]) - COMPRESS_DEPTH)
        ctx.ctl.move({arm: (np.array([xy[0], xy[1], low]), rot)}, speed=COMPRESS_SPEED)
        ctx.ctl.wait(p.pause)
    ctx.data["contact_heights_m"] = contacts
    ctx.data["peak_pressure_pa"] = round(float(ctx.ctl.air.pressure), 4)
    ctx.release((arm,))


def flip(ctx: SkillContext, p: Flip) -> None:
    """Grasp both ends with grippers facing each other, lift, turn both 180 deg, place."""
    lxy, rxy = ctx.xy(p.left), ctx.xy(p.right)
    axis = np.array([*(rxy - lxy), 0.0])
    if np.linalg.norm(axis) < 0.05:
        raise PlanningError("Flip grasp points are too close together")
    axis /= np.linalg.norm(axis)
    hl = math.atan2(-axis[1], -axis[0])  # left wrist away from the right grasp point
    hr = math.atan2(axis[1], axis[0])
    ctx.grasp({"left": (lxy, tool_frame(hl, p.alpha)), "right": (rxy, tool_frame(hr, p.alpha))})
    gl, gr = ctx.grippers["left"], ctx.grippers["right"]
    ctx.ctl.move(
        {"left": (np.array([*lxy, p.lift_height]), gl.rot), "right": (np.array([*rxy, p.lift_height]), gr.rot)},
        speed=CARRY_SPEED,
    )
    starts = {"left": (gl.pos, gl.rot), "right": (gr.pos, gr.rot)}
    duration = max(0.5, p.rotation / 2.0)

    def path(t: float) -> dict[str, Pose]:
        rr = rotation(axis, p.rotation * _smooth(t / duration))
        return {a: (pos, rr @ r) for a, (pos, r) in starts.items()}

    ctx.ctl.check({a: (pos, rotation(axis, p.rotation) @ r) for a, (pos, r) in starts.items()})
    ctx.ctl.follow(path, duration)
    # Place: down until the fingertips are near the table, keeping the (now lower) wrists clear.
    place = {}
    for a, g in (("left", gl), ("right", gr)):
        z = max(0.04, 0.02 - g.rot[2, 2] * WRIST_OFFSET)
        place[a] = (np.array([g.pos[0], g.pos[1], z]), g.rot)
    ctx.ctl.move(place, speed=CARRY_SPEED)
    ctx.release(("left", "right"))


def _smooth(s: float) -> float:
    s = min(1.0, max(0.0, s))
    return s * s * s * (10 - 15 * s + 6 * s * s)


def dilate(ctx: SkillContext, p: Dilate) -> None:
    """Lower both closed grippers into the opening, spread them along theta by d or until the torque limit."""
    (lxy, ltop), (rxy, rtop) = ctx.opening_xy(p.left), ctx.opening_xy(p.right)
    dl, dr = (np.array(v) for v in p.directions())
    rot = {a: tool_frame(math.atan2(v[1], v[0]), p.alpha) for a, v in (("left", dl), ("right", dr))}
    # Each finger goes in below the rim it will push: a tilted rim is lower on one side.
    depth = {}
    for arm, xy, top, d in (("left", lxy, ltop, dl), ("right", rxy, rtop, dr)):
        meet = ctx.rim_ahead(xy, d)
        depth[arm] = max(0.01, (top if meet is None else meet) - DILATE_DEPTH)
    for g in ctx.grippers.values():
        g.closed = True
    targets = {a: (np.array([*xy, depth[a]]), rot[a]) for a, xy in (("left", lxy), ("right", rxy))}
    # Fly above, then go down with the fingers touching the film.
    above = {a: (np.array([*t[0][:2], max(ctx.clearance(t[0][:2]), t[0][2])]), t[1]) for a, t in targets.items()}
    for a in above:
        g = ctx.grippers[a]
        if g.pos[2] < above[a][0][2]:
            ctx.ctl.move({a: (np.array([*g.pos[:2], above[a][0][2]]), g.rot)}, speed=FREE_SPEED)
    ctx.ctl.move(above, speed=FREE_SPEED)
    # The fingers slip into the opening (they are thin and the rim gives way); they touch
    # the film from there on, so the spread pushes the walls apart.
    ctx.ctl.move(targets, speed=0.3)
    for g in ctx.grippers.values():
        g.set_finger_contacts(True)
    ctx.ctl.wait(0.1)
    start = {a: targets[a][0].copy() for a in targets}
    # Tare the wrist sensors: the torque limit applies to what the spread adds.
    tare = {a: ctx.grippers[a].finger_wrench()[1] for a in targets}
    smooth = {a: LowPass(TORQUE_FILTER, np.zeros(3)) for a in targets}
    moved = {"left": 0.0, "right": 0.0}
    stopped = {"left": "", "right": ""}
    peak = {"left": 0.0, "right": 0.0}
    dirs = {"left": dl, "right": dr}
    dt = ctx.scene.model.opt.timestep
    while not all(stopped.values()):
        for a in ("left", "right"):
            if stopped[a]:
                continue
            _, tq = ctx.grippers[a].finger_wrench()
            # A wrist F/T sensor is low-pass filtered (here 50 ms); contacts chatter step to step.
            tau = float(np.linalg.norm(smooth[a].update(tq - tare[a], dt)))
            peak[a] = max(peak[a], tau)
            if tau >= p.torque_limit:
                stopped[a] = "torque"
                continue
            moved[a] = min(p.distance, moved[a] + DILATE_SPEED * dt)
            pos = start[a] + np.array([*dirs[a], 0.0]) * moved[a]
            ctx.ctl.check({a: (pos, rot[a])})
            ctx.grippers[a].set_target(pos, rot[a])
            if moved[a] >= p.distance - 1e-9:
                stopped[a] = "distance"
        ctx.ctl.step()
    ctx.ctl.wait(0.2)
    hull = metrics.rim_hull_px(ctx.scene.positions, ctx.scene.mesh, ctx.camera.width, ctx.camera.height)
    ctx.data["rim_hull_spread_px"] = round(hull, 1)
    for a in ("left", "right"):
        ctx.data[f"{a}_moved_m"] = round(moved[a], 4)
        ctx.data[f"{a}_stopped_on"] = stopped[a]
        ctx.data[f"{a}_peak_torque_nm"] = round(peak[a], 4)
    # Withdraw: ease the fingers back off the walls, then straight up. Pulled up while
    # still pressing on the walls, their friction lifted the whole bag and tipped it over.
    ctx.ctl.move(
        {a: (ctx.grippers[a].pos - np.array([*dirs[a], 0.0]) * min(DILATE_EASE, moved[a]), rot[a]) for a in dirs},
        speed=DILATE_SPEED,
    )
    for g in ctx.grippers.values():
        g.set_finger_contacts(False)
    ctx.ctl.move({a: (g.pos + np.array([0, 0, DILATE_DEPTH + 0.1]), g.rot) for a, g in ctx.grippers.items()}, speed=0.3)
    for g in ctx.grippers.values():
        g.closed = False
    ctx.ctl.wait(0.3)


def _pull_frame(ctx: SkillContext, pull_xy: np.ndarray, holder: Gripper | None) -> np.ndarray:
    """Tool frame of Pin-Pull's grasp: top down, or tilted away from a gripper that holds the bag close by.

    After the first Pin-Pull a folded mouth can leave the second handle ~5 cm from the
    held one (tier-1 seed 9, real-film handles): top down, the descending wrist would pass
    within the arm model's wrist gap of the holding gripper's and the pull is refused.
    Tilting the tool away from it moves the wrist out by ``WRIST_OFFSET * cos(tilt)``:
    :data:`PULL_CLEARANCE` from the held wrist, or 7 cm beyond the pull point at the
    least tilt (:data:`PULL_MIN_TILT`) where that is not enough (a pull point within 2 cm).
    """
    heading = ctx.outward(pull_xy)
    if holder is None:
        return tool_frame(heading)
    away = pull_xy - holder.wrist[:2]
    dist = float(np.linalg.norm(away))
    if dist >= PULL_CLEARANCE or dist < 1e-6:
        return tool_frame(heading)
    tilt = max(PULL_MIN_TILT, math.acos(min(1.0, (PULL_CLEARANCE - dist) / WRIST_OFFSET)))
    ctx.data["pull_tilt_deg"] = round(math.degrees(tilt), 1)
    return tool_frame(math.atan2(away[1], away[0]), tilt)


def pin_pull(ctx: SkillContext, p: PinPull) -> None:
    """One gripper pins the bag, the other grasps and lifts to h or the torque limit, and keeps holding.

    Without a pin point (``p.pin is None``: the other gripper holds the bag, or nothing to
    pin was within reach) nothing is pinned; a free other gripper stays where it is.
    """
    pull_arm, pin_arm = p.pull_arm.value, p.pull_arm.other.value
    pull_xy, pull_top = ctx.surface_point(p.pull)
    if ctx.grippers[pull_arm].grasp is not None or ctx.grippers[pull_arm].held_object is not None:
        raise PlanningError(f"the pulling ({pull_arm}) gripper already holds something")
    pin = ctx.grippers[pin_arm]
    # No pin point: the other gripper holds the bag and pins by holding, or holds nothing
    # and the pull goes unpinned.
    pin_px = p.pin if pin.grasp is None and pin.held_object is None else None
    fr = ctx.ctl.friction
    if pin_px is not None:
        # A held gripper already anchors its side; a free one presses the film onto the table.
        pin_xy = ctx.xy(pin_px)
        pin.set_finger_contacts(True)
        ctx.approach({pin_arm: (np.array([*pin_xy, 0.006]), tool_frame(0.0))})
        x = ctx.scene.positions
        under = (np.linalg.norm(x[:, :2] - pin_xy, axis=1) < PIN_RADIUS) & (x[:, 2] < 0.02)
        extra = np.zeros(len(x))
        if under.any():
            extra[under] = PIN_FORCE / under.sum()
        fr.extra_normal = extra
        ctx.data["pinned_vertices"] = int(under.sum())
    try:
        rot = _pull_frame(ctx, pull_xy, pin if pin.grasp is not None else None)
        # At table height, as in the paper, where the film lies there; a handle standing up
        # (the sim's film is stiffer than real film, so a standing bag's handles do not flop
        # onto the table) is grasped where it is, as a depth camera would place the jaws.
        grasp_z = max(GRASP_Z, pull_top - HANDLE_GRASP_DEPTH)
        ctx.grasp({pull_arm: (pull_xy, rot)}, heights={pull_arm: grasp_z})
        g = ctx.grippers[pull_arm]
        layers0 = g.grasp.n_layers if g.grasp else 0
        top = np.array([*pull_xy, grasp_z + p.height])
        reason = {"why": "height"}

        def over_limit() -> bool:
            tau = g.pull_force() * WRIST_OFFSET
            reason["tau"] = max(reason.get("tau", 0.0), tau)
            if tau >= p.torque_limit:
                reason["why"] = "torque"
                return True
            return False

        ctx.ctl.move({pull_arm: (top, g.rot)}, speed=PULL_SPEED, stop=over_limit)
        ctx.data["pull_grasp_z_m"] = round(grasp_z, 4)
        ctx.data["pull_height_m"] = round(float(g.pos[2]), 4)
        ctx.data["pull_stopped_on"] = reason["why"]
        ctx.data["pull_peak_torque_nm"] = round(float(reason.get("tau", 0.0)), 4)
        ctx.data["layers_before"] = layers0
        ctx.data["layers_after"] = g.grasp.n_layers if g.grasp else 0
    finally:
        fr.extra_normal = None
    if pin_px is not None:
        pin.set_finger_contacts(False)
        ctx.ctl.move({pin_arm: (pin.pos + np.array([0, 0, 0.1]), pin.rot)}, speed=0.5)
        ctx.home((pin_arm,))
    ctx.ctl.wait(0.3)


class _ResistanceWatch:
    """Stop condition for lowering object ``index``: the film's push on it over :data:`INSERT_RESIST`."""

    def __init__(self, scene: Scene, index: int, dt: float) -> None:
        self.scene, self.index, self.dt = scene, index, dt
        self.push = LowPass(RESIST_FILTER, 0.0)
        self.peak = 0.0

    def __call__(self) -> bool:
        f = self.push.update(self.scene.object_film_force(self.index), self.dt)
        self.peak = max(self.peak, f)
        return f > INSERT_RESIST


def insert_objects(ctx: SkillContext, p: InsertObjects) -> None:
    """Grasp each object at its known pose and lower it into the opening at its target point.

    ``targets[k]`` takes object ``p.first_object + k`` (the backend refuses indices the
    scene has no object for). Each is let go with its bottom at ``release_height``, or
    earlier where the film pushes back with more than :data:`INSERT_RESIST` (see there).
    """
    sc = ctx.scene
    placed = []
    for i, target in zip(p.objects, p.targets, strict=True):
        txy, _ = ctx.opening_xy(target)
        ob = sc.object_positions()[i]
        arm = ctx.arm_for(ob[:2])
        g = ctx.grippers[arm]
        g.set_finger_contacts(False)
        top = ob[2] + OBJECT_HEIGHT / 2
        grasp = np.array([ob[0], ob[1], top - OBJECT_GRASP_DEPTH])
        ctx.approach({arm: (grasp, tool_frame(0.0))})
        g.hold_object(i)
        ctx.ctl.must_hold.add(arm)
        bag_top = float(sc.positions[:, 2].max())
        carry = min(0.7, max(0.3, bag_top + OBJECT_HEIGHT + 0.05))
        ctx.go(arm, np.array([ob[0], ob[1], carry]), speed=CARRY_SPEED)
        ctx.go(arm, np.array([txy[0], txy[1], carry]), speed=CARRY_SPEED)
        release_tcp = p.release_height + OBJECT_HEIGHT - OBJECT_GRASP_DEPTH
        # Into the opening and the drop: a fine step while the object meets the film (the
        # stiff object-film contacts need it; 5 ms lets a dropped object through).
        m = sc.model
        coarse, m.opt.timestep = m.opt.timestep, DROP_TIMESTEP * ctx.timestep_scale
        try:
            resisted = _ResistanceWatch(ctx.scene, i, m.opt.timestep)
            ctx.go(arm, np.array([txy[0], txy[1], release_tcp]), speed=INSERT_SPEED, stop=resisted)
            ctx.data.setdefault("release_bottom_m", []).append(
                round(float(g.pos[2]) - OBJECT_HEIGHT + OBJECT_GRASP_DEPTH, 3)
            )
            ctx.data.setdefault("peak_resistance_n", []).append(round(resisted.peak, 2))
            ctx.ctl.must_hold.discard(arm)
            g.open()
            ctx.ctl.wait(0.8)
        finally:
            m.opt.timestep = coarse
        ctx.go(arm, np.array([txy[0], txy[1], carry]), speed=0.5)
        placed.append(i)
    ctx.data["released"] = placed


def lift(ctx: SkillContext, p: Lift) -> None:
    """Raise every gripper that holds the bag to ``height``."""
    holding = [a for a, g in ctx.grippers.items() if g.grasp is not None]
    if not holding:
        raise MissedGraspError("Lift: neither gripper holds the bag")
    for a in holding:
        ctx.ctl.must_hold.add(a)
    # To ``height``, or level with the highest holding gripper if that is higher already
    # (a handle grasped standing up and pulled): a Lift never lowers the bag.
    z = max(p.height, *(float(ctx.grippers[a].pos[2]) for a in holding))
    targets = {}
    for a in holding:
        g = ctx.grippers[a]
        targets[a] = (np.array([g.pos[0], g.pos[1], z]), g.rot)
    ctx.ctl.move(targets, speed=LIFT_SPEED)
    ctx.ctl.wait(1.0)
    ctx.data["holding"] = holding


SKILLS = {
    Recenter: recenter,
    Rotate: rotate,
    Shake: shake,
    Fold: fold,
    Compress: compress,
    Flip: flip,
    Dilate: dilate,
    PinPull: pin_pull,
    InsertObjects: insert_objects,
    Lift: lift,
}
"""Primitive type -> physical implementation."""


def skill_for(primitive: Primitive):  # noqa: ANN201
    """The implementation of a primitive's type."""
    return SKILLS[type(primitive)]


__all__ = ["SELF_COLLISION_PHASES", "SKILLS", "GraspLostError", "MissedGraspError", "SkillContext", "skill_for"]
