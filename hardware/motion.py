"""The YuMi motion planner: one primitive of the paper becomes a :class:`~hardware.steps.Plan`, then is checked.

:func:`plan` turns a primitive (:mod:`autobag_bt.primitives`, pixels of the overhead
image) into steps in the robot's BASE frame with the primitive's own parameters (the
paper's, :data:`autobag_bt.params.PAPER`, by default), mirroring the simulator's motion
sequences (:mod:`sim.skills`). :func:`check` then finds the first reason a plan must not
be sent; a backend sends a plan only when ``check`` answers ``None``.

Errors, one rule: :func:`plan` raises :class:`PlanError` (a ``ValueError``, one-line
message naming the primitive) only where the primitive cannot be turned into steps at
all — an unknown primitive type, a repetition count that is not a whole number in
``0 .. MAX_REPETITIONS``, a finite angle beyond what one wrist motion can express
(Shake's amplitude beyond +-pi/2, Flip's rotation beyond one turn), an object index the
cell knows no position for, or an arm that is needed but holds the bag. Every numeric
problem of the geometry — NaN, inf, huge or negative pixels and parameters, targets off
the table or out of reach, speeds over the limits — is planned as it is, and
:func:`check` refuses the plan. :func:`plan` raises nothing else.

Conventions shared by every plan:

* Grasps happen at table height: the gripper opens to ``gripper.open_mm``, comes down to
  ``motion.approach_height`` above the grasp point, descends at :data:`DESCENT_SPEED`
  to ``motion.grasp_height`` and closes with ``gripper.grip_force``
  (``expect_object=True``). A release opens the gripper and backs straight up by
  ``approach_height``.
* One-arm primitives use the free arm (not in ``holding``) whose shoulder is nearer the
  grasp point, preferring one that reaches it; the other arm gets no step.
* Top-down grasps lean the wrist away from the table centre (jaws across that
  direction), as the simulator's grasps lean away from the bag's centre.
* Ordinary moves go at ``motion.tcp_speed`` and ``motion.ori_speed``; the speeds each
  primitive derives (Shake's swing, the guarded moves) are written into its steps, and
  :func:`check` holds them to ``max_tcp_speed`` / ``max_ori_speed``.
* Reorientations larger than 90 deg are split into moves of at most 90 deg each, so the
  controller's shortest-path interpolation turns the way the plan means.

``holding`` is the set of arms that hold the bag when the plan starts (Pin-Pull's
pulling arms): they get no step except in :class:`~autobag_bt.primitives.Lift`, which
raises exactly them, and they stay in the plan's ``holds_after``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from autobag_bt.primitives import (
    Arm,
    Compress,
    Dilate,
    Flip,
    Fold,
    InsertObjects,
    Lift,
    PinPull,
    PixelToTable,
    Primitive,
    Recenter,
    Rotate,
    Shake,
)
from hardware import kinematics
from hardware.config import CellConfig, MotionConfig
from hardware.frames import (
    base_to_table,
    gripper_orientation,
    jaw_axis,
    quat_angle,
    quat_conjugate,
    quat_from_axis_angle,
    quat_multiply,
    quat_norm_error,
    quat_slerp,
    table_to_base,
    table_vector_to_base,
)
from hardware.steps import Grip, Guarded, Joints, Move, Pause, Plan, Pose, Quat, Rise, Step, SyncMove, Vec3

# --------------------------------------------------------------------------- constants

MAX_REPETITIONS = 20
"""Most repetitions (Shake's k_s, Compress's k_c) one plan may hold."""
DESCENT_SPEED = 0.05
"""TCP speed (m/s) of the last ``approach_height`` down to a grasp and of the retreat after a release."""
NO_CROSS_Y = 0.05
"""No-crossing rule: an arm moving on its own keeps its TCP on its side of the base's
x-z plane, the left at base ``y >= -NO_CROSS_Y``, the right at ``y <= NO_CROSS_Y``.
Synchronised moves (:class:`~hardware.steps.SyncMove`, a two-arm Guarded or Rise) are
exempt; instead their TCPs keep :data:`MIN_TCP_GAP` apart and the left TCP lies no more
than ``NO_CROSS_Y`` to the right (base -y) of the right TCP: the arms never cross."""
MIN_TCP_GAP = 0.04
"""Least distance (m) between the two TCPs in a synchronised move (Dilate's fingers go
in 2 cm either side of the opening's centre)."""
GAP_CLEARANCE = 0.005
"""Extra gap (m) Dilate's fingers are spread to, symmetrically, where their pixels lie
nearer than :data:`MIN_TCP_GAP`."""
MAX_REORIENT = math.pi / 2
"""Largest reorientation (rad) of one move."""
SHAKE_LOW_Z = 0.10
"""Table height (m) half-way through Shake's swing down to the table centre."""
SHAKE_PLACE_Z = 0.03
"""Table height (m) at which Shake lets go after its swing."""
SWING_SPEED = 0.5
"""TCP speed (m/s) of Shake's swing down (capped by ``motion.max_tcp_speed``)."""
FOLD_BACK = 0.5
"""Fold goes back inward past the grasp point by this share of d (the simulator's fold)."""
FOLD_PLACE_Z = 0.03
"""Table height (m) at which Fold lets go."""
FLIP_PLACE_Z = 0.04
"""Table height (m) at which Flip lets go."""
DILATE_HEIGHT = 0.02
"""Table height (m) of Dilate's closed fingers where the backend gives none (``heights``):
the rim's height is known only from depth."""
DILATE_SPEED = 0.05
"""TCP speed (m/s) of Dilate's guarded spread."""
DILATE_WITHDRAW = 0.10
"""How far (m) Dilate's fingers rise out of the opening after the spread."""
PULL_SPEED = 0.10
"""TCP speed (m/s) of Pin-Pull's guarded pull."""
OBJECT_GRASP_Z = 0.10
"""Table height (m) of the TCP when it grasps an object standing at its known position
(2 cm below the top of a 12 cm, 2 oz spray bottle)."""
UNIT_TOL = 1e-6
"""Tolerance of a unit quaternion's or direction's length."""
MAX_GUARDED_TARGETS = 10_000
"""Most intermediate targets one guarded move may have."""
GRIP_MAX_MM = 25.0
"""SmartGripper stroke (mm)."""
GRIP_MAX_N = 20.0
"""SmartGripper's largest hold force (N)."""
PAUSE_MAX_S = 10.0
"""Longest pause (s)."""


class PlanError(ValueError):
    """A primitive that cannot be turned into steps; the one-line message names it and why."""


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class _Ctx:
    cell: CellConfig
    camera: PixelToTable
    holding: frozenset[Arm]
    kind: str

    @property
    def m(self) -> MotionConfig:
        return self.cell.motion

    def xy(self, pixel: tuple[float, float]) -> tuple[float, float]:
        with np.errstate(all="ignore"):
            try:
                x, y = self.camera.pixel_to_table(pixel)
            except (OverflowError, TypeError, ValueError):
                return (math.nan, math.nan)
        return float(x), float(y)

    def pose(self, xy: tuple[float, float], z: float, q: Quat) -> Pose:
        return Pose(table_to_base(self.cell.table, (xy[0], xy[1], z)), q)

    def move(self, arm: Arm, xy: tuple[float, float], z: float, q: Quat, speed: float | None = None) -> Move:
        return Move(arm, self.pose(xy, z, q), self.m.tcp_speed if speed is None else speed, self.m.ori_speed)

    def sync(self, left: Pose, right: Pose, speed: float | None = None, ori: float | None = None) -> SyncMove:
        return SyncMove(
            left, right, self.m.tcp_speed if speed is None else speed, self.m.ori_speed if ori is None else ori
        )

    def free(self) -> list[Arm]:
        return [a for a in (Arm.LEFT, Arm.RIGHT) if a not in self.holding]

    def arm_for(self, xy: tuple[float, float], z: float) -> Arm:
        free = self.free()
        if not free:
            raise PlanError(f"{self.kind}: both arms hold the bag; no arm is free")
        arm = kinematics.nearer_arm(self.cell.arms, table_to_base(self.cell.table, (xy[0], xy[1], z)), free)
        if arm is None:
            raise PlanError(f"{self.kind}: the cell configures no free arm ({', '.join(a.value for a in free)})")
        return arm

    def need_free(self, *arms: Arm) -> None:
        busy = [a.value for a in arms if a in self.holding]
        if busy:
            raise PlanError(f"{self.kind}: the {' and '.join(busy)} arm holds the bag; this primitive needs it free")

    def grasp(self, arm: Arm, xy: tuple[float, float], q: Quat, z: float | None = None) -> list[Step]:
        z = self.m.grasp_height if z is None else z
        return [
            Grip(arm, "open", self.cell.gripper.open_mm),
            self.move(arm, xy, z + self.m.approach_height, q),
            self.move(arm, xy, z, q, speed=min(DESCENT_SPEED, self.m.tcp_speed)),
            Grip(arm, "close", self.cell.gripper.grip_force, expect_object=True),
        ]

    def release(self, arm: Arm, xy: tuple[float, float], z: float, q: Quat) -> list[Step]:
        return [
            Grip(arm, "open", self.cell.gripper.open_mm),
            self.move(arm, xy, z + self.m.approach_height, q, speed=min(DESCENT_SPEED, self.m.tcp_speed)),
        ]


def _outward_heading(xy: tuple[float, float]) -> float:
    """Table-frame heading (rad) from the table centre through ``xy``: +x at the centre, NaN for a non-finite point."""
    x, y = xy
    if not (math.isfinite(x) and math.isfinite(y)):
        return math.nan
    return math.atan2(y, x) if math.hypot(x, y) > 1e-6 else 0.0


def _fmax(*v: float) -> float:
    """``max`` that answers NaN when any value is NaN."""
    return math.nan if any(math.isnan(x) for x in v) else max(v)


def _count(value: object, kind: str, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise PlanError(f"{kind}: {name} must be a whole number, got {value!r}")
    if not isinstance(value, Integral) and not (math.isfinite(float(value)) and float(value).is_integer()):
        raise PlanError(f"{kind}: {name} must be a whole number, got {value!r}")
    n = int(value)
    if not 0 <= n <= MAX_REPETITIONS:
        raise PlanError(f"{kind}: {name} {n} is out of range; valid: 0 to {MAX_REPETITIONS}")
    return n


def _angle_steps(angle: float) -> int:
    """Moves needed to turn by ``angle`` (rad) at most :data:`MAX_REORIENT` a move (1 for non-finite)."""
    a = abs(angle)
    return max(1, math.ceil(a / MAX_REORIENT - 1e-9)) if math.isfinite(a) else 1


def _turn(q0: Quat, q1: Quat) -> list[Quat]:
    """Orientations from ``q0`` (excluded) to ``q1`` (included) at most :data:`MAX_REORIENT` apart."""
    n = _angle_steps(quat_angle(q0, q1))
    return [quat_slerp(q0, q1, k / n) for k in range(1, n)] + [q1]


def _recenter(c: _Ctx, p: Recenter) -> Plan:
    xy = c.xy(p.point)
    arm = c.arm_for(xy, c.m.grasp_height)
    q = gripper_orientation(c.cell.table, _outward_heading(xy))
    centre = (0.0, 0.0)
    steps = [
        *c.grasp(arm, xy, q),
        c.move(arm, xy, p.lift_height, q),
        c.move(arm, centre, p.lift_height, q),
        c.move(arm, centre, c.m.grasp_height, q, speed=min(DESCENT_SPEED, c.m.tcp_speed)),
        *c.release(arm, centre, c.m.grasp_height, q),
    ]
    return Plan(p.kind, steps, frozenset({arm}), c.holding)


def _rotate(c: _Ctx, p: Rotate) -> Plan:
    xy = c.xy(p.point)
    arm = c.arm_for(xy, c.m.grasp_height)
    q0 = gripper_orientation(c.cell.table, _outward_heading(xy))
    # Euler angles about the table's x, y, z (z last), applied in the table frame, as the simulator does.
    rel = quat_multiply(
        quat_from_axis_angle((0.0, 0.0, 1.0), p.gamma),
        quat_multiply(quat_from_axis_angle((0.0, 1.0, 0.0), p.beta), quat_from_axis_angle((1.0, 0.0, 0.0), p.alpha)),
    )
    yaw = quat_from_axis_angle((0.0, 0.0, 1.0), c.cell.table.yaw)
    rel_base = quat_multiply(quat_multiply(yaw, rel), quat_conjugate(yaw))  # the same rotation, in base axes
    q1 = quat_multiply(rel_base, q0)
    steps: list[Step] = [*c.grasp(arm, xy, q0), c.move(arm, xy, p.lift_height, q0)]
    steps += [c.move(arm, xy, p.lift_height, q) for q in _turn(q0, q1)]
    steps += [
        c.move(arm, xy, c.m.grasp_height, q1, speed=min(DESCENT_SPEED, c.m.tcp_speed)),
        *c.release(arm, xy, c.m.grasp_height, q1),
    ]
    return Plan(p.kind, steps, frozenset({arm}), c.holding)


def _shake(c: _Ctx, p: Shake) -> Plan:
    reps = _count(p.repetitions, p.kind, "repetitions")
    amp = float(p.amplitude)
    if math.isfinite(amp) and abs(amp) > math.pi / 2:
        raise PlanError(f"Shake: amplitude {amp:g} rad is beyond one wrist swing; valid: -pi/2 to pi/2")
    xy = c.xy(p.point)
    arm = c.arm_for(xy, c.m.grasp_height)
    q0 = gripper_orientation(c.cell.table, _outward_heading(xy))
    axis = jaw_axis(q0)  # horizontal: the bag, pinched across the jaws, swings in its own plane
    # A swing from one side to the other (2 l) takes half a period, the first and last (l) a quarter.
    ori = math.degrees(4.0 * abs(amp) * float(p.frequency))
    steps: list[Step] = [*c.grasp(arm, xy, q0), c.move(arm, xy, p.lift_height, q0)]
    lifted = c.pose(xy, p.lift_height, q0).position
    for _ in range(reps):
        for side in (1.0, -1.0):
            q = quat_multiply(quat_from_axis_angle(axis, side * amp), q0)
            steps.append(Move(arm, Pose(lifted, q), c.m.tcp_speed, ori))
    steps.append(Move(arm, Pose(lifted, q0), c.m.tcp_speed, ori))
    # The swing down: sweep to the table centre while coming down, the bag trailing behind.
    mid = (xy[0] / 2, xy[1] / 2)
    steps += [
        c.move(arm, mid, SHAKE_LOW_Z, q0, speed=min(SWING_SPEED, c.m.max_tcp_speed)),
        c.move(arm, (0.0, 0.0), SHAKE_PLACE_Z, q0),
        *c.release(arm, (0.0, 0.0), SHAKE_PLACE_Z, q0),
    ]
    return Plan(p.kind, steps, frozenset({arm}), c.holding)


def _clip_box(c: _Ctx, xy: tuple[float, float]) -> tuple[float, float]:
    """A finite table point kept inside the box (non-finite ones stay as they are, for :func:`check`)."""
    t = c.cell.table
    hx, hy = t.width / 2 - t.margin, t.depth / 2 - t.margin
    x, y = xy
    return (min(max(x, -hx), hx) if math.isfinite(x) else x, min(max(y, -hy), hy) if math.isfinite(y) else y)


def _fold(c: _Ctx, p: Fold) -> Plan:
    xy = c.xy(p.point)
    arm = c.arm_for(xy, c.m.grasp_height)
    h = _outward_heading(xy)
    q = gripper_orientation(c.cell.table, h)
    o = (math.cos(h), math.sin(h)) if math.isfinite(h) else (math.nan, math.nan)
    d = float(p.distance)
    # Outward by d, kept inside the table like the simulator's fold; a non-finite d stays non-finite.
    out = (xy[0] + o[0] * d, xy[1] + o[1] * d)
    out = _clip_box(c, out) if math.isfinite(d) else (math.nan, math.nan)
    back = (xy[0] - o[0] * d * FOLD_BACK, xy[1] - o[1] * d * FOLD_BACK)
    steps = [
        *c.grasp(arm, xy, q),
        c.move(arm, xy, p.lift_height, q),
        c.move(arm, out, p.lift_height, q),
        c.move(arm, back, FOLD_PLACE_Z, q),
        *c.release(arm, back, FOLD_PLACE_Z, q),
    ]
    return Plan(p.kind, steps, frozenset({arm}), c.holding)


def _compress(c: _Ctx, p: Compress) -> Plan:
    reps = _count(p.repetitions, p.kind, "repetitions")
    xy = c.xy(p.point)
    arm = c.arm_for(xy, c.m.grasp_height)
    q = gripper_orientation(c.cell.table, _outward_heading(xy), p.alpha)
    steps: list[Step] = [*c.grasp(arm, xy, q)]
    for _ in range(reps):
        steps += [c.move(arm, xy, p.lift_height, q), c.move(arm, xy, c.m.grasp_height, q), Pause(p.pause)]
    steps += c.release(arm, xy, c.m.grasp_height, q)
    return Plan(p.kind, steps, frozenset({arm}), c.holding)


def _flip(c: _Ctx, p: Flip) -> Plan:
    c.need_free(Arm.LEFT, Arm.RIGHT)
    rot = float(p.rotation)
    if math.isfinite(rot) and abs(rot) > 2 * math.pi:
        raise PlanError(f"Flip: rotation {rot:g} rad is more than one turn")
    lxy, rxy = c.xy(p.left), c.xy(p.right)
    ax = (rxy[0] - lxy[0], rxy[1] - lxy[1])
    hl = math.atan2(-ax[1], -ax[0])  # each wrist leans away from the other grasp point
    hr = math.atan2(ax[1], ax[0])
    ql = gripper_orientation(c.cell.table, hl, p.alpha)
    qr = gripper_orientation(c.cell.table, hr, p.alpha)
    g, up = c.m.grasp_height, p.lift_height
    slow = min(DESCENT_SPEED, c.m.tcp_speed)
    steps: list[Step] = [
        Grip(Arm.LEFT, "open", c.cell.gripper.open_mm),
        Grip(Arm.RIGHT, "open", c.cell.gripper.open_mm),
        c.sync(c.pose(lxy, g + c.m.approach_height, ql), c.pose(rxy, g + c.m.approach_height, qr)),
        c.sync(c.pose(lxy, g, ql), c.pose(rxy, g, qr), speed=slow),
        Grip(Arm.LEFT, "close", c.cell.gripper.grip_force, expect_object=True),
        Grip(Arm.RIGHT, "close", c.cell.gripper.grip_force, expect_object=True),
        c.sync(c.pose(lxy, up, ql), c.pose(rxy, up, qr)),
    ]
    # Each gripper turns about its own approach axis (tool z), in moves of at most 90 deg.
    n = _angle_steps(rot)
    for k in range(1, n + 1):
        turn = quat_from_axis_angle((0.0, 0.0, 1.0), rot * k / n)
        steps.append(c.sync(c.pose(lxy, up, quat_multiply(ql, turn)), c.pose(rxy, up, quat_multiply(qr, turn))))
    end = quat_from_axis_angle((0.0, 0.0, 1.0), rot)
    el, er = quat_multiply(ql, end), quat_multiply(qr, end)
    steps += [
        c.sync(c.pose(lxy, FLIP_PLACE_Z, el), c.pose(rxy, FLIP_PLACE_Z, er)),
        Grip(Arm.LEFT, "open", c.cell.gripper.open_mm),
        Grip(Arm.RIGHT, "open", c.cell.gripper.open_mm),
        c.sync(
            c.pose(lxy, FLIP_PLACE_Z + c.m.approach_height, el),
            c.pose(rxy, FLIP_PLACE_Z + c.m.approach_height, er),
            speed=slow,
        ),
    ]
    return Plan(p.kind, steps, frozenset({Arm.LEFT, Arm.RIGHT}), c.holding)


def _trig(theta: float) -> tuple[float, float]:
    return (math.cos(theta), math.sin(theta)) if math.isfinite(theta) else (math.nan, math.nan)


def _dilate(c: _Ctx, p: Dilate, heights: Mapping[Arm, float]) -> Plan:
    c.need_free(Arm.LEFT, Arm.RIGHT)
    lxy, rxy = c.xy(p.left), c.xy(p.right)
    ct, st = _trig(float(p.theta))
    dl, dr = (-ct, -st), (ct, st)  # as Dilate.directions(), which raises on an infinite theta
    # Pixels nearer than the arms may come: spread symmetrically about their midpoint.
    half = ((rxy[0] - lxy[0]) / 2, (rxy[1] - lxy[1]) / 2)
    n = math.hypot(*half)
    floor = (MIN_TCP_GAP + GAP_CLEARANCE) / 2
    if n < MIN_TCP_GAP / 2:
        axis = (half[0] / n, half[1] / n) if n > 1e-9 else dr
        mid = ((lxy[0] + rxy[0]) / 2, (lxy[1] + rxy[1]) / 2)
        lxy = (mid[0] - axis[0] * floor, mid[1] - axis[1] * floor)
        rxy = (mid[0] + axis[0] * floor, mid[1] + axis[1] * floor)
    # Each wrist leans the way its finger moves: the two point towards each other.
    ql = gripper_orientation(c.cell.table, math.atan2(dl[1], dl[0]), p.alpha)
    qr = gripper_orientation(c.cell.table, math.atan2(dr[1], dr[0]), p.alpha)
    zl, zr = heights.get(Arm.LEFT, DILATE_HEIGHT), heights.get(Arm.RIGHT, DILATE_HEIGHT)
    above = c.m.approach_height
    start_l, start_r = c.pose(lxy, zl, ql), c.pose(rxy, zr, qr)
    steps: list[Step] = [
        Grip(Arm.LEFT, "open", 0.0),  # fingers closed: they push, they do not grasp
        Grip(Arm.RIGHT, "open", 0.0),
        c.sync(c.pose(lxy, zl + above, ql), c.pose(rxy, zr + above, qr)),
        c.sync(start_l, start_r, speed=min(DESCENT_SPEED, c.m.tcp_speed)),
        Guarded(
            starts={Arm.LEFT: start_l, Arm.RIGHT: start_r},
            directions={
                Arm.LEFT: table_vector_to_base(c.cell.table, dl),
                Arm.RIGHT: table_vector_to_base(c.cell.table, dr),
            },
            distance=p.distance,
            torque_limit=p.torque_limit,
            speed=min(DILATE_SPEED, c.m.max_tcp_speed),
        ),
        Rise((Arm.LEFT, Arm.RIGHT), DILATE_WITHDRAW, min(DESCENT_SPEED * 2, c.m.tcp_speed)),
        Grip(Arm.LEFT, "open", c.cell.gripper.open_mm),
        Grip(Arm.RIGHT, "open", c.cell.gripper.open_mm),
    ]
    return Plan(p.kind, steps, frozenset(), c.holding)


def _pin_pull(c: _Ctx, p: PinPull) -> Plan:
    pull, pin = p.pull_arm, p.pull_arm.other
    c.need_free(pull)
    steps: list[Step] = []
    pin_px = p.pin if pin not in c.holding else None  # a holding arm pins by holding
    pinning = pin_px is not None
    if pin_px is not None:
        pxy = c.xy(pin_px)
        pq = gripper_orientation(c.cell.table, _outward_heading(pxy))
        steps += [
            Grip(pin, "open", 0.0),  # fingers closed: the fingertips press the film onto the table
            c.move(pin, pxy, c.m.grasp_height + c.m.approach_height, pq),
            c.move(pin, pxy, c.m.grasp_height, pq, speed=min(DESCENT_SPEED, c.m.tcp_speed)),
        ]
    xy = c.xy(p.pull)
    q = gripper_orientation(c.cell.table, _outward_heading(xy))
    steps += c.grasp(pull, xy, q)
    steps.append(
        Guarded(
            starts={pull: c.pose(xy, c.m.grasp_height, q)},
            directions={pull: (0.0, 0.0, 1.0)},
            distance=p.height,
            torque_limit=p.torque_limit,
            speed=min(PULL_SPEED, c.m.max_tcp_speed),
        )
    )
    if pinning:
        steps.append(
            c.move(pin, pxy, c.m.grasp_height + c.m.approach_height, pq, speed=min(DESCENT_SPEED, c.m.tcp_speed))
        )
    return Plan(p.kind, steps, frozenset({pull}), c.holding | {pull})


def _insert(c: _Ctx, p: InsertObjects) -> Plan:
    steps: list[Step] = []
    used: set[Arm] = set()
    known = len(c.cell.objects)
    for i, target in zip(p.objects, p.targets, strict=True):
        if i >= known:
            raise PlanError(f"InsertObjects: object {i} has no known position; the cell lists {known} (cell.objects)")
        ob = c.cell.objects[i]
        arm = c.arm_for(ob, OBJECT_GRASP_Z)
        used.add(arm)
        q = gripper_orientation(c.cell.table, _outward_heading(ob))
        txy = c.xy(target)
        carry = _fmax(float(p.release_height), OBJECT_GRASP_Z + c.m.approach_height)
        steps += [
            *c.grasp(arm, ob, q, z=OBJECT_GRASP_Z),
            c.move(arm, ob, carry, q),
            c.move(arm, txy, carry, q),
            c.move(arm, txy, p.release_height, q, speed=min(DESCENT_SPEED * 2, c.m.tcp_speed)),
            Grip(arm, "open", c.cell.gripper.open_mm),
            c.move(arm, txy, carry, q),
        ]
    return Plan(p.kind, steps, frozenset(used), c.holding)


def _lift(c: _Ctx, p: Lift, poses: Mapping[Arm, Pose]) -> Plan:
    arms = [a for a in (Arm.LEFT, Arm.RIGHT) if a in c.holding]
    if not arms:
        raise PlanError("Lift: no arm holds the bag (holding is empty)")
    missing = [a.value for a in arms if a not in poses]
    if missing:
        raise PlanError(f"Lift: the current pose of the {' and '.join(missing)} arm is needed (poses)")
    targets = {}
    for a in arms:
        now = poses[a]
        t = base_to_table(c.cell.table, now.position)
        z = _fmax(float(p.height), t[2])  # a Lift never lowers the bag
        targets[a] = Pose(table_to_base(c.cell.table, (t[0], t[1], z)), now.orientation)
    if len(arms) == 2:
        steps: list[Step] = [c.sync(targets[Arm.LEFT], targets[Arm.RIGHT])]
    else:
        steps = [Move(arms[0], targets[arms[0]], c.m.tcp_speed, c.m.ori_speed)]
    return Plan(p.kind, steps, frozenset(), c.holding)


_PLANNERS: dict[type[Primitive], Callable[..., Plan]] = {
    Recenter: _recenter,
    Rotate: _rotate,
    Shake: _shake,
    Fold: _fold,
    Compress: _compress,
    Flip: _flip,
    PinPull: _pin_pull,
    InsertObjects: _insert,
}


def plan(
    primitive: Primitive,
    camera: PixelToTable,
    cell: CellConfig,
    holding: frozenset[Arm] = frozenset(),
    *,
    poses: Mapping[Arm, Pose] | None = None,
    heights: Mapping[Arm, float] | None = None,
) -> Plan:
    """The steps (base frame) that carry out one primitive on the YuMi.

    Args:
        primitive: The primitive, its grasp points in pixels.
        camera: Maps pixels to table points (m).
        cell: The cell: table placement, arms, speeds, gripper, objects.
        holding: Arms that hold the bag when the plan starts (after Pin-Pulls); they get
            no step except in Lift, which raises them.
        poses: Current TCP poses (base frame) of the arms; Lift needs the holding arms'.
        heights: Table height (m) at which each arm's fingers go in for Dilate, where the
            backend knows the rim's height from depth; :data:`DILATE_HEIGHT` otherwise.

    Returns:
        The plan. It may hold targets :func:`check` refuses; send it only when ``check``
        answers ``None``.

    Raises:
        PlanError: The primitive cannot be turned into steps at all (see the module
            docstring); never for bad numbers, which :func:`check` refuses.
    """
    c = _Ctx(cell, camera, frozenset(holding), getattr(primitive, "kind", type(primitive).__name__))
    if isinstance(primitive, Dilate):
        return _dilate(c, primitive, heights or {})
    if isinstance(primitive, Lift):
        return _lift(c, primitive, poses or {})
    for cls, fn in _PLANNERS.items():
        if isinstance(primitive, cls):
            return fn(c, primitive)
    raise PlanError(
        f"{c.kind}: no YuMi motion is defined for this primitive (a simulator-only baseline primitive); "
        "the YuMi backend refuses it"
    )


YUMI_PRIMITIVES: tuple[type[Primitive], ...] = (*_PLANNERS, Dilate, Lift)
"""The primitives :func:`plan` turns into YuMi steps; it refuses every other (the tier-2
baselines' SideInsert, HandleFling and HeldInsert run in the simulator only)."""


# --------------------------------------------------------------------------- checking


def _fmt(v: Vec3) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _target_reason(cell: CellConfig, arm: Arm, pose: Pose, alone: bool) -> str | None:
    """Why one TCP target must not be sent, or ``None``."""
    pos, q = pose.position, pose.orientation
    if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
        return f"{arm.value} arm position {_fmt(tuple(pos))} m is not finite"
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        return f"{arm.value} arm orientation {_fmt(tuple(q))} is not finite"
    err = quat_norm_error(q)
    if err > UNIT_TOL:
        return f"{arm.value} arm orientation {_fmt(tuple(q))} is not a unit quaternion (|q| off by {err:.3g})"
    t = cell.table
    x, y, z = base_to_table(t, pos)
    hx, hy = t.width / 2 - t.margin, t.depth / 2 - t.margin
    if abs(x) > hx + 1e-9:
        return f"{arm.value} arm target x={x:.4f} m (table) is outside the table box |x| <= {hx:g} m"
    if abs(y) > hy + 1e-9:
        return f"{arm.value} arm target y={y:.4f} m (table) is outside the table box |y| <= {hy:g} m"
    if not -1e-9 <= z <= t.max_height + 1e-9:
        return f"{arm.value} arm target z={z:.4f} m (table) is outside the table box 0 <= z <= {t.max_height:g} m"
    why = kinematics.reach_violation(cell.arms[arm], pos)
    if why is not None:
        return f"{arm.value} arm target {_fmt(pos)} m (base): {why}"
    if alone:
        if arm is Arm.LEFT and pos[1] < -NO_CROSS_Y - 1e-9:
            return (
                f"left arm target y={pos[1]:.4f} m (base) crosses to the right arm's side "
                f"(no-crossing rule: y >= {-NO_CROSS_Y:g} m)"
            )
        if arm is Arm.RIGHT and pos[1] > NO_CROSS_Y + 1e-9:
            return (
                f"right arm target y={pos[1]:.4f} m (base) crosses to the left arm's side "
                f"(no-crossing rule: y <= {NO_CROSS_Y:g} m)"
            )
    return None


def _gap_reason(left: Pose, right: Pose) -> str | None:
    """Why two synchronised TCP targets must not be sent together (too close, crossed), or ``None``."""
    gap = math.dist(left.position, right.position)
    if not gap >= MIN_TCP_GAP - 1e-9:
        return f"the two TCPs are {gap:.4f} m apart, below the synchronised-move gap {MIN_TCP_GAP:g} m"
    ly, ry = left.position[1], right.position[1]
    if ly < ry - NO_CROSS_Y - 1e-9:
        return (
            f"left TCP y={ly:.4f} m (base) lies {ry - ly:.4f} m right of the right TCP y={ry:.4f} m "
            f"(no-crossing rule: at most {NO_CROSS_Y:g} m)"
        )
    return None


def _speed_reason(cell: CellConfig, speed: float, ori: float | None = None) -> str | None:
    m = cell.motion
    if not (math.isfinite(speed) and 0 < speed <= m.max_tcp_speed + 1e-12):
        return f"TCP speed {speed:g} m/s is outside > 0 to max_tcp_speed {m.max_tcp_speed:g} m/s"
    if ori is not None and not (math.isfinite(ori) and 0 < ori <= m.max_ori_speed + 1e-9):
        return f"reorientation speed {ori:g} deg/s is outside > 0 to max_ori_speed {m.max_ori_speed:g} deg/s"
    return None


def _unit_direction(v: Vec3) -> bool:
    return len(v) == 3 and all(math.isfinite(x) for x in v) and abs(math.sqrt(sum(x * x for x in v)) - 1) <= UNIT_TOL


def _guarded_targets(cell: CellConfig, g: Guarded) -> list[dict[Arm, Pose]] | str:
    """Every target a guarded move may send (its start first), or why there are too many."""
    if not (math.isfinite(g.distance) and g.distance > 0):
        return f"guarded distance {g.distance:g} m must be finite and > 0"
    n = math.ceil(g.distance / cell.motion.guarded_step - 1e-9)
    if n > MAX_GUARDED_TARGETS:
        return f"guarded distance {g.distance:g} m needs {n} steps, more than {MAX_GUARDED_TARGETS}"
    step = cell.motion.guarded_step
    return [g.targets(0.0)] + [g.targets(min(k * step, g.distance)) for k in range(1, max(n, 1) + 1)]


def _poses_reason(cell: CellConfig, poses: dict[Arm, Pose]) -> str | None:
    alone = len(poses) == 1
    for arm, pose in poses.items():
        why = _target_reason(cell, arm, pose, alone)
        if why is not None:
            return why
    if len(poses) == 2:
        return _gap_reason(poses[Arm.LEFT], poses[Arm.RIGHT])
    return None


def _step_reason(cell: CellConfig, step: Step, guarded: dict[Arm, list[dict[Arm, Pose]]]) -> str | None:
    if isinstance(step, Move):
        return _speed_reason(cell, step.speed, step.ori_speed) or _target_reason(cell, step.arm, step.pose, alone=True)
    if isinstance(step, SyncMove):
        return (
            _speed_reason(cell, step.speed, step.ori_speed)
            or _target_reason(cell, Arm.LEFT, step.left, alone=False)
            or _target_reason(cell, Arm.RIGHT, step.right, alone=False)
            or _gap_reason(step.left, step.right)
        )
    if isinstance(step, Joints):
        lim = min(kinematics.JOINT_SPEED_LIMITS_DEG_S)
        if not (math.isfinite(step.speed) and 0 < step.speed <= lim):
            return f"{step.arm.value} arm joint speed {step.speed:g} deg/s is outside > 0 to {lim:g} deg/s"
        why = kinematics.joint_limit_violation(step.joints)
        return None if why is None else f"{step.arm.value} arm {why}"
    if isinstance(step, Grip):
        v = step.value
        if step.action == "open":
            lo, hi, unit = 0.0, GRIP_MAX_MM, "mm"
        elif step.action in ("close", "release"):
            lo, hi, unit = 0.0, GRIP_MAX_N, "N"
        else:
            return f"{step.arm.value} gripper action {step.action!r} is not open, close or release"
        if not (math.isfinite(v) and lo <= v <= hi):
            return f"{step.arm.value} gripper {step.action} value {v:g} {unit} is outside {lo:g} to {hi:g} {unit}"
        return None
    if isinstance(step, Pause):
        s = step.seconds
        if not (math.isfinite(s) and 0 <= s <= PAUSE_MAX_S):
            return f"pause {s:g} s is outside 0 to {PAUSE_MAX_S:g} s"
        return None
    if isinstance(step, Guarded):
        arms = set(step.starts)
        if not arms or arms != set(step.directions):
            return "guarded move needs the same arms in starts and directions"
        for a in sorted(arms, key=lambda a: a.value):
            if not _unit_direction(step.directions[a]):
                return f"{a.value} arm guarded direction {_fmt(tuple(step.directions[a]))} is not a finite unit vector"
        if not (math.isfinite(step.distance) and step.distance > 0):
            return f"guarded distance {step.distance:g} m must be finite and > 0"
        if not (math.isfinite(step.torque_limit) and step.torque_limit > 0):
            return f"guarded torque limit {step.torque_limit:g} N m must be finite and > 0"
        why = _speed_reason(cell, step.speed)
        if why is not None:
            return f"guarded {why}"
        targets = _guarded_targets(cell, step)
        if isinstance(targets, str):
            return targets
        for k, poses in enumerate(targets):
            why = _poses_reason(cell, poses)
            if why is not None:
                return f"guarded target {k} of {len(targets) - 1}: {why}"
        for a in arms:
            guarded[a] = targets
        return None
    if isinstance(step, Rise):
        if not step.arms or len(set(step.arms)) != len(step.arms):
            return "rise needs one or two different arms"
        if not (math.isfinite(step.height) and step.height > 0):
            return f"rise height {step.height:g} m must be finite and > 0"
        why = _speed_reason(cell, step.speed)
        if why is not None:
            return f"rise {why}"
        first = guarded.get(step.arms[0])
        if first is None or any(guarded.get(a) is not first for a in step.arms):
            return f"rise of the {' and '.join(a.value for a in step.arms)} arm does not follow a guarded move of them"
        for k, poses in enumerate(first):
            raised = {
                a: Pose(
                    (poses[a].position[0], poses[a].position[1], poses[a].position[2] + step.height),
                    poses[a].orientation,
                )
                for a in step.arms
            }
            why = _poses_reason(cell, raised)
            if why is not None:
                return f"rise from guarded target {k}: {why}"
        return None
    return f"unknown step type {type(step).__name__}"


def check(plan: Plan, cell: CellConfig) -> str | None:
    """The first reason a plan must not be sent, in one line, or ``None``.

    Checked, step by step: every Move / SyncMove target and every Guarded start and
    intermediate target (one each ``motion.guarded_step``) is finite, has a unit
    quaternion, lies inside the table box (TableConfig, in table coordinates:
    ``|x| <= width/2 - margin``, ``|y| <= depth/2 - margin``, ``0 <= z <= max_height``;
    no exception) and within the arm's reach model (:mod:`hardware.kinematics`); an arm
    moving alone obeys the no-crossing rule (:data:`NO_CROSS_Y`), two synchronised arms
    keep :data:`MIN_TCP_GAP` and do not cross; a Rise is checked from every point its Guarded may
    stop at. Speeds are finite, > 0 and at most ``max_tcp_speed`` / ``max_ori_speed``;
    joints within the IRB 14000 limits; gripper openings 0-25 mm and forces 0-20 N;
    pauses 0-10 s.

    Args:
        plan: The plan.
        cell: The cell it is for.

    Returns:
        ``"<primitive> step <i> (<StepType>): <arm> ... <value> ... <limit>"``, or ``None``.
    """
    guarded: dict[Arm, list[dict[Arm, Pose]]] = {}
    for i, step in enumerate(plan.steps):
        why = _step_reason(cell, step, guarded)
        if why is not None:
            return f"{plan.kind} step {i} ({type(step).__name__}): {why}"
    return None


def targets(plan: Plan, cell: CellConfig) -> list[tuple[Arm, Pose]]:
    """Every TCP target of a plan, with its arm: moves, guarded starts and intermediate targets, rises.

    The points :func:`check` judges (a Rise from every point its Guarded may stop at).
    """
    out: list[tuple[Arm, Pose]] = []
    last: dict[Arm, list[dict[Arm, Pose]]] = {}
    for step in plan.steps:
        if isinstance(step, Move):
            out.append((step.arm, step.pose))
        elif isinstance(step, SyncMove):
            out += [(Arm.LEFT, step.left), (Arm.RIGHT, step.right)]
        elif isinstance(step, Guarded):
            ts = _guarded_targets(cell, step)
            if isinstance(ts, list):
                for poses in ts:
                    out += list(poses.items())
                for a in step.starts:
                    last[a] = ts
        elif isinstance(step, Rise):
            for poses in last.get(step.arms[0], []):
                for a in step.arms:
                    if a in poses:
                        p = poses[a]
                        out.append(
                            (a, Pose((p.position[0], p.position[1], p.position[2] + step.height), p.orientation))
                        )
    return out
