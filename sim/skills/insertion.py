"""After the opening: insert the objects, Pin-Pull both handles, Lift."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import numpy as np

from autobag_bt.primitives import InsertObjects, Lift, PinPull
from sim.physics.arms import OBJECT_GRASP_DEPTH, Gripper, tool_frame
from sim.physics.control import PlanningError
from sim.physics.filters import LowPass
from sim.physics.scene import OBJECT_HEIGHT, WRIST_OFFSET, Scene
from sim.skills.base import CARRY_SPEED, GRASP_Z, MissedGraspError, SkillContext

HANDLE_GRASP_DEPTH = 0.03
"""How far (m) below the film's top Pin-Pull's jaws close on a handle standing off the table."""
PIN_FORCE = 5.0
"""Normal force (N) a pinning finger presses the film onto the table with."""
PIN_RADIUS = 0.025
"""Radius (m) of the film patch a pinning finger presses."""
PULL_SPEED = 0.10
"""Speed (m/s) of Pin-Pull's pull."""
PULL_CLEARANCE = 0.09
"""Horizontal distance (m) the pulling wrist keeps from the wrist of a gripper already
holding the bag: the arm model's 6 cm wrist gap and 3 cm to spare."""
PULL_MIN_TILT = math.radians(45.0)
"""Least angle (rad) of the pulling tool with the table when it tilts away from the held gripper."""
DROP_TIMESTEP = 2e-3
"""Physics step (s) while a released object falls into the bag (at 5 ms it passes through the film)."""
LIFT_SPEED = 0.3
"""Speed (m/s) of Lift."""
INSERT_SPEED = 0.3
"""Speed (m/s) at which an object is lowered into the opening."""
INSERT_RESIST = 15.0
"""Push (N) of the film on an object being lowered at which it is let go where it is.

A held object is driven like the grippers, so film that will not give (a crumpled top
over the mouth, the walls of a standing bag) is stretched by whatever force the descent
needs; the walls then buckle and the stored energy throws the 10 g bag. The limit lies
above the push of an open bag's film on an entering object (docs/sim.md, "Why insertion
lets go on resistance")."""
RESIST_FILTER = 0.02
"""Time constant (s) of the low-pass on the film's push on a lowered object."""


def _pull_frame(ctx: SkillContext, pull_xy: np.ndarray, holder: Gripper | None) -> np.ndarray:
    """Tool frame of Pin-Pull's grasp: top down, or tilted away from a gripper that holds the bag close by.

    After the first Pin-Pull a folded mouth can leave the second handle a few cm from the
    held one: top down, the descending wrist would pass within the arm model's wrist gap
    of the holding gripper's and the pull is refused.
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


class ResistanceWatch:
    """Stop condition for moving held object ``index`` into the film: its push on it over ``limit`` (N)."""

    def __init__(self, scene: Scene, index: int, dt: float, limit: float = INSERT_RESIST) -> None:
        self.scene, self.index, self.dt, self.limit = scene, index, dt, limit
        self.push = LowPass(RESIST_FILTER, 0.0)
        self.peak = 0.0
        self.tripped = False

    def __call__(self) -> bool:
        """Whether the film has pushed back over the limit (it stays tripped once it has)."""
        f = self.push.update(self.scene.object_film_force(self.index), self.dt)
        self.peak = max(self.peak, f)
        self.tripped = self.tripped or f > self.limit
        return self.tripped


DROP_SETTLE = 0.8
"""Pause (s) after an object is let go: it falls and the film settles."""


def pick_object(ctx: SkillContext, arm: str, index: int) -> np.ndarray:
    """Grasp object ``index`` top down at its known pose with ``arm``, which must hold it from now on.

    Returns:
        The object's position (m) before the grasp.
    """
    ob = ctx.scene.object_positions()[index]
    g = ctx.grippers[arm]
    g.set_finger_contacts(False)
    top = ob[2] + OBJECT_HEIGHT / 2
    ctx.approach({arm: (np.array([ob[0], ob[1], top - OBJECT_GRASP_DEPTH]), tool_frame(0.0))})
    g.hold_object(index)
    ctx.ctl.must_hold.add(arm)
    return ob


@contextlib.contextmanager
def drop_step(ctx: SkillContext) -> Iterator[float]:
    """The fine physics step while a held object meets the film, restored afterwards; yields the step (s).

    The stiff object-film contacts need it: at 5 ms a dropped object passes through the film.
    """
    m = ctx.scene.model
    coarse, m.opt.timestep = m.opt.timestep, DROP_TIMESTEP * ctx.timestep_scale
    try:
        yield m.opt.timestep
    finally:
        m.opt.timestep = coarse


def let_go(ctx: SkillContext, arm: str) -> None:
    """Open ``arm``'s jaws on the object it holds (it may now be lost) and let it settle."""
    ctx.ctl.must_hold.discard(arm)
    ctx.grippers[arm].open()
    ctx.ctl.wait(DROP_SETTLE)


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
        arm = ctx.arm_for(sc.object_positions()[i][:2])
        g = ctx.grippers[arm]
        ob = pick_object(ctx, arm, i)
        bag_top = float(sc.positions[:, 2].max())
        carry = min(0.7, max(0.3, bag_top + OBJECT_HEIGHT + 0.05))
        ctx.go(arm, np.array([ob[0], ob[1], carry]), speed=CARRY_SPEED)
        ctx.go(arm, np.array([txy[0], txy[1], carry]), speed=CARRY_SPEED)
        release_tcp = p.release_height + OBJECT_HEIGHT - OBJECT_GRASP_DEPTH
        # Into the opening and the drop at the fine step.
        with drop_step(ctx) as dt:
            resisted = ResistanceWatch(ctx.scene, i, dt)
            ctx.go(arm, np.array([txy[0], txy[1], release_tcp]), speed=INSERT_SPEED, stop=resisted)
            ctx.data.setdefault("release_bottom_m", []).append(
                round(float(g.pos[2]) - OBJECT_HEIGHT + OBJECT_GRASP_DEPTH, 3)
            )
            ctx.data.setdefault("peak_resistance_n", []).append(round(resisted.peak, 2))
            let_go(ctx, arm)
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
