"""The Table I tier-2 baselines' own primitives: SideInsert (Side Ins.), HandleFling and HeldInsert (Handles).

Chen et al., *AutoBag*, Supplement: "Side Ins." pins the bottom layer of a bag lying on
its side and pulls the top layer up (a Pin-Pull, :func:`sim.skills.insertion.pin_pull`),
then "attempts to insert the object from the side"; "Handles" grasps both handles, lifts
the bag into midair, shakes it left-right twice and flings it vertically three times,
then "the robot's right gripper releases the handle to grasp the object" and inserts it
"at the center of the estimated bag opening while the other gripper still holds the bag".

Times and speeds the paper does not give are module constants; the primitives' own
parameters come in their fields (:mod:`autobag_bt.params`).
"""

from __future__ import annotations

import math

import numpy as np

from autobag_bt.primitives import HandleFling, HeldInsert, SideInsert
from sim.physics import geometry
from sim.physics.arms import OBJECT_GRASP_DEPTH, tool_frame
from sim.physics.control import PlanningError, Pose
from sim.physics.scene import OBJECT_HEIGHT
from sim.skills.base import CARRY_SPEED, GRASP_Z, SkillContext
from sim.skills.insertion import HANDLE_GRASP_DEPTH, INSERT_SPEED, ResistanceWatch, drop_step, let_go, pick_object

OBJECT_REACH = OBJECT_HEIGHT - OBJECT_GRASP_DEPTH
"""How far (m) a held object reaches beyond the fingertips: 11 cm of the 13 cm bottle."""
PUSH_SPEED = 0.08
"""Speed (m/s) of SideInsert's push through the opening."""
LEVEL_SPEED = 1.5
"""Angular speed (rad/s) at which SideInsert turns the held object level, in the air."""
WITHDRAW = 0.05
"""How far (m) beyond the object's length SideInsert's empty gripper draws back before it rises."""
FLING_SETTLE = 1.0
"""Pause (s) after HandleFling's last fling: the bag comes to hang still before the next frame."""
RELEASE_SETTLE = 0.8
"""Pause (s) after HeldInsert's gripper lets go of its handle, before it fetches the object."""


def _ramp(t: float, duration: float, period: float) -> float:
    """Amplitude envelope: up over the first quarter period, down over the last."""
    q = 0.25 * period
    return max(0.0, min(1.0, t / q, (duration - t) / q))


def _object(ctx: SkillContext, index: int, kind: str) -> np.ndarray:
    n = len(ctx.scene.object_body)
    if not 0 <= index < n:
        raise PlanningError(f"{kind}: object {index} but the scene has {n} (indices 0-{n - 1})")
    return ctx.scene.object_positions()[index]


def _pick(ctx: SkillContext, arm: str, index: int, kind: str) -> None:
    """Grasp object ``index`` top down at its known pose with ``arm`` (as InsertObjects), if it is free."""
    _object(ctx, index, kind)
    g = ctx.grippers[arm]
    if g.grasp is not None or g.held_object is not None:
        raise PlanningError(f"{kind}: the {arm} gripper already holds something")
    pick_object(ctx, arm, index)


def _holder_layers(ctx: SkillContext, arm: str) -> int:
    g = ctx.grippers[arm]
    return g.grasp.n_layers if g.grasp is not None else 0


def side_insert(ctx: SkillContext, p: SideInsert) -> None:
    """Grasp the object, turn it level toward the bag's centre, push it in through the opening at ``height``, let go.

    The gripper holding the top layer (after Pin-Pull) keeps holding throughout. The push
    stops when the object's front is ``depth`` past the entry or when the film pushes back
    with ``push_resist``; the object is let go there either way (the paper's robot "attempts
    to insert ... regardless of whether the two layers have been truly separated").
    """
    d2 = p.direction(ctx.camera)
    if d2 is None:
        raise PlanningError("SideInsert: entry and toward are the same point; the push has no direction")
    d = np.array([*d2, 0.0])
    heading = math.atan2(-d[1], -d[0])  # the wrist behind the object, away from the bag
    entry = ctx.xy(p.entry)
    ob = _object(ctx, p.first_object, p.kind)
    arm = ctx.arm_for(ob[:2])
    holder = "left" if arm == "right" else "right"
    ctx.data["arm"] = arm
    ctx.data["holder_layers"] = _holder_layers(ctx, holder)
    _pick(ctx, arm, p.first_object, p.kind)
    g = ctx.grippers[arm]
    bag_top = float(ctx.scene.positions[:, 2].max())
    carry = min(0.7, max(0.3, bag_top + OBJECT_HEIGHT + 0.05))
    ctx.go(arm, np.array([ob[0], ob[1], carry]), speed=CARRY_SPEED)
    level = tool_frame(heading, 0.0)
    start = np.array([*(entry[:2] - d[:2] * (p.standoff + OBJECT_REACH)), p.height])
    ctx.ctl.move({arm: (np.array([start[0], start[1], carry]), level)}, speed=CARRY_SPEED, angular_speed=LEVEL_SPEED)
    ctx.go(arm, start, rot=level, speed=CARRY_SPEED)
    end = np.array([*(entry[:2] + d[:2] * (p.depth - OBJECT_REACH)), p.height])
    with drop_step(ctx) as dt:
        watch = ResistanceWatch(ctx.scene, p.first_object, dt, p.push_resist)
        ctx.go(arm, end, rot=level, speed=PUSH_SPEED, stop=watch)
        front = float((g.pos[:2] - entry[:2]) @ d[:2]) + OBJECT_REACH
        ctx.data["front_past_entry_m"] = round(front, 4)
        ctx.data["push_stopped_on"] = "resistance" if watch.tripped else "depth"
        ctx.data["peak_resistance_n"] = round(watch.peak, 2)
        let_go(ctx, arm)
    back = g.pos - d * (OBJECT_REACH + WITHDRAW)
    ctx.go(arm, back, rot=level, speed=0.3)
    ctx.go(arm, back + np.array([0.0, 0.0, 0.15]), rot=level, speed=0.5)
    ctx.data["holder_layers_after"] = _holder_layers(ctx, holder)
    ctx.data["released"] = [p.first_object]


def handle_fling(ctx: SkillContext, p: HandleFling) -> None:
    """Grasp both handles, lift into midair, shake along x, fling along z; both keep holding.

    Each handle is grasped as Pin-Pull grasps one: at table height where it lies flat, or
    :data:`~sim.skills.insertion.HANDLE_GRASP_DEPTH` under the film's top where it stands up.
    """
    targets, heights = {}, {}
    for arm, px in (("left", p.left), ("right", p.right)):
        xy, top = ctx.surface_point(px)
        targets[arm] = (xy, tool_frame(ctx.outward(xy)))
        heights[arm] = max(GRASP_Z, top - HANDLE_GRASP_DEPTH)
    ctx.grasp(targets, heights=heights)
    ctx.data["left_layers"] = _holder_layers(ctx, "left")
    ctx.data["right_layers"] = _holder_layers(ctx, "right")
    gs = ctx.grippers
    ctx.ctl.move(
        {a: (np.array([*gs[a].pos[:2], p.lift_height]), gs[a].rot) for a in ("left", "right")}, speed=CARRY_SPEED
    )
    base = {a: (gs[a].pos, gs[a].rot) for a in ("left", "right")}

    def stroke(axis: np.ndarray, amplitude: float, frequency: float, reps: int) -> None:
        if reps == 0 or amplitude == 0:
            return
        period = 1.0 / frequency
        duration = reps * period

        def path(t: float) -> dict[str, Pose]:
            off = axis * amplitude * _ramp(t, duration, period) * math.sin(2 * math.pi * t / period)
            return {a: (pos + off, rot) for a, (pos, rot) in base.items()}

        for sign in (1.0, -1.0):  # both ends of the stroke, before it starts
            ctx.ctl.check({a: (pos + sign * axis * amplitude, rot) for a, (pos, rot) in base.items()})
        ctx.ctl.follow(path, duration)

    stroke(np.array([1.0, 0.0, 0.0]), p.shake_amplitude, p.shake_frequency, p.shake_repetitions)
    stroke(np.array([0.0, 0.0, 1.0]), p.fling_amplitude, p.fling_frequency, p.fling_repetitions)
    ctx.ctl.wait(FLING_SETTLE)
    _, normal, area = geometry.opening(ctx.scene.positions, ctx.scene.mesh)
    ctx.data["opening_area_m2"] = round(area, 5)
    ctx.data["opening_normal_z"] = round(float(normal[2]), 3)
    ctx.data["peak_pressure_pa"] = round(float(ctx.ctl.air.pressure), 4)
    ctx.data["left_layers_after"] = _holder_layers(ctx, "left")
    ctx.data["right_layers_after"] = _holder_layers(ctx, "right")


def held_insert(ctx: SkillContext, p: HeldInsert) -> None:
    """``release_arm`` lets go of its handle, grasps the object, drops it into the opening; the other keeps holding.

    The object is let go with its bottom ``release_clearance`` above the rim's top near the
    target (what a depth camera reads there once the handle has dropped), or earlier where
    the film pushes back (as InsertObjects).
    """
    arm, holder = p.release_arm.value, p.release_arm.other.value
    if ctx.grippers[holder].grasp is None:
        raise PlanningError(f"HeldInsert: the {holder} gripper does not hold the bag")
    g = ctx.grippers[arm]
    if g.held_object is not None:
        raise PlanningError(f"HeldInsert: the {arm} gripper already holds an object")
    _object(ctx, p.first_object, p.kind)
    ctx.data["let_go"] = g.grasp is not None
    if g.grasp is not None:
        ctx.release((arm,), settle=RELEASE_SETTLE)
    _pick(ctx, arm, p.first_object, p.kind)
    ob = ctx.scene.object_positions()[p.first_object]
    ctx.go(arm, np.array([ob[0], ob[1], p.carry_height]), speed=CARRY_SPEED)
    txy, rim_z = ctx.opening_xy(p.target)
    ctx.go(arm, np.array([txy[0], txy[1], p.carry_height]), speed=CARRY_SPEED)
    release_tcp = min(p.carry_height, rim_z + p.release_clearance + OBJECT_REACH)
    with drop_step(ctx) as dt:
        watch = ResistanceWatch(ctx.scene, p.first_object, dt)
        ctx.go(arm, np.array([txy[0], txy[1], release_tcp]), speed=INSERT_SPEED, stop=watch)
        ctx.data["rim_z_m"] = round(rim_z, 3)
        ctx.data["release_bottom_m"] = round(float(g.pos[2]) - OBJECT_REACH, 3)
        ctx.data["peak_resistance_n"] = round(watch.peak, 2)
        let_go(ctx, arm)
    ctx.go(arm, np.array([txy[0], txy[1], p.carry_height]), speed=0.5)
    ctx.data["holder_layers"] = _holder_layers(ctx, holder)
    ctx.data["released"] = [p.first_object]
