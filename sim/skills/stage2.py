"""Stage 2 primitives (enlarge and round the opening): Rotate and Dilate."""

from __future__ import annotations

import math

import numpy as np

from autobag_bt.primitives import Dilate, Rotate
from sim.physics import geometry
from sim.physics.arms import rotation, tool_frame
from sim.physics.filters import LowPass
from sim.skills.base import CARRY_SPEED, FREE_SPEED, TORQUE_FILTER, SkillContext, lift_grasped, place, single_grasp

DILATE_SPEED = 0.05
"""Speed (m/s) of each Dilate finger."""
DILATE_DEPTH = 0.03
"""How far (m) below the local rim Dilate's fingers go: just under the rim, which is
what they must spread (deeper they spread the walls and leave the rim as it was;
docs/sim.md, "Primitives")."""
DILATE_EASE = 0.01
"""How far (m) Dilate's fingers move back toward the centre before they are withdrawn (at
most as far as they spread: the two must stay apart)."""
DILATE_CLEARANCE = 0.005
"""Least gap (m) kept between the two TCPs beyond the arms' limit when Dilate's fingers go in."""


def rotate(ctx: SkillContext, p: Rotate) -> None:
    """Grasp, lift, rotate the gripper by Euler angles (x, y, z), place."""
    arm, xy = single_grasp(ctx, p.point)
    lift_grasped(ctx, arm, p.lift_height)
    g = ctx.grippers[arm]
    r = rotation(np.array([0, 0, 1.0]), p.gamma) @ rotation(np.array([0, 1.0, 0]), p.beta)
    r = r @ rotation(np.array([1.0, 0, 0]), p.alpha)
    ctx.ctl.move({arm: (g.pos, r @ g.rot)}, speed=CARRY_SPEED, angular_speed=1.5)
    ctx.data["rotated_deg"] = math.degrees(p.gamma)
    place(ctx, arm, g.pos[:2])


def dilate_start(ctx: SkillContext, p: Dilate) -> tuple[tuple[np.ndarray, float], tuple[np.ndarray, float]]:
    """Where Dilate's fingers go into the opening: ``((x, y), rim z)`` (m) of the left and right TCP.

    Each finger goes where its pixel is seen at the rim's height (on the pixel's camera
    ray, :meth:`~sim.skills.base.SkillContext.opening_xy`). The perspective narrows the
    pixels' spacing there by ``1 - z / H``; where that would bring the two TCPs closer than
    the arms allow plus :data:`DILATE_CLEARANCE`, they are spread apart symmetrically about
    their midpoint to that gap.
    """
    (lxy, ltop), (rxy, rtop) = ctx.opening_xy(p.left), ctx.opening_xy(p.right)
    half = (rxy - lxy) / 2
    floor = (ctx.ctl.arm_model.min_tcp_gap + DILATE_CLEARANCE) / 2
    n = float(np.linalg.norm(half))
    if n >= floor:
        return (lxy, ltop), (rxy, rtop)
    axis = half / n if n > 1e-9 else np.array(p.directions()[1])
    centre = (lxy + rxy) / 2
    lxy, rxy = centre - axis * floor, centre + axis * floor
    return (lxy, ctx.rim_height(lxy)), (rxy, ctx.rim_height(rxy))


def dilate(ctx: SkillContext, p: Dilate) -> None:
    """Lower both closed grippers into the opening, spread them along theta by d or until the torque limit."""
    (lxy, ltop), (rxy, rtop) = dilate_start(ctx, p)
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
    ctx.data["start_tcp_gap_m"] = round(float(np.linalg.norm(targets["left"][0] - targets["right"][0])), 4)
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
    hull = geometry.rim_hull_px(ctx.scene.positions, ctx.scene.mesh, ctx.camera.width, ctx.camera.height)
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
