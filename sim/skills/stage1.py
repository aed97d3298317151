"""Stage 1 primitives (reach an upward opening): Shake, Compress and Flip, and Fold for data collection."""

from __future__ import annotations

import math

import numpy as np

from autobag_bt.primitives import Compress, Flip, Fold, Shake
from sim.physics.arms import rotation, tool_frame
from sim.physics.control import PlanningError, Pose
from sim.physics.filters import LowPass
from sim.physics.scene import WRIST_OFFSET
from sim.skills.base import CARRY_SPEED, TORQUE_FILTER, SkillContext, lift_grasped, single_grasp

SWING_LENGTH = 0.5
"""Horizontal length (m) of Shake's closing swing."""
SWING_SPEED = 0.7
"""Speed (m/s) of Shake's closing swing."""
COMPRESS_LOW = 0.05
"""Height (m) of Compress's grasp point at the bottom of each press."""
COMPRESS_SPEED = 0.4
"""Speed (m/s) of Compress's lifts and presses."""
COMPRESS_WEIGH = 0.3
"""Time (s) Compress holds still at the top of a lift to weigh the hanging bag."""
COMPRESS_CONTACT = 0.4
"""The bag meets the table when the wrist's pull falls below this share of its hanging weight."""
COMPRESS_DEPTH = 0.05
"""How far (m) Compress presses on past the contact, at most."""
COMPRESS_PUSH = math.inf
"""Push (N) of the film up against the wrist at which Compress stops pressing (inf: only
:data:`COMPRESS_DEPTH` bounds the press). A film that crumples
(:attr:`~sim.physics.bag.BagSpec.compression_yield`) can be pressed much deeper: the
twenty-second note measures 5 N with a 0.6 m depth (``benchmarks/stage1_probe.py --set``)."""


def shake(ctx: SkillContext, p: Shake) -> None:
    """Grasp, lift, k_s side-to-side wrist swings of amplitude l at f Hz, then swing the bag down."""
    arm, xy = single_grasp(ctx, p.point)
    lift_grasped(ctx, arm, p.lift_height)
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
    arm, xy = single_grasp(ctx, p.point)
    lift_grasped(ctx, arm, p.lift_height)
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
    on :data:`COMPRESS_DEPTH` past that point (never below :data:`COMPRESS_LOW`), or until
    the film pushes back with :data:`COMPRESS_PUSH`, which squeezes the air through the
    opening, and the last press lets go there.
    """
    arm, xy = single_grasp(ctx, p.point, alpha=p.alpha)
    g = ctx.grippers[arm]
    rot = g.rot
    dt = ctx.scene.model.opt.timestep
    # The weight the wrist carries, not the ties' net pull: the film crumpling under the
    # grasp keeps that pull up (0.1-0.2 N) after the bag meets the table, so a press
    # stopped by it goes on until the pinch slips (12 N).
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
        push = LowPass(TORQUE_FILTER, 0.0)

        def pressed(push: LowPass[float] = push) -> bool:
            return push.update(-g.held_weight(), dt) > COMPRESS_PUSH

        ctx.ctl.move({arm: (np.array([xy[0], xy[1], low]), rot)}, speed=COMPRESS_SPEED, stop=pressed)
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
