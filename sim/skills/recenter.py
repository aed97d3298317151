"""Recenter: the guard's primitive, grasp the bag and carry it back to the workspace centre."""

from __future__ import annotations

import numpy as np

from autobag_bt.primitives import Recenter
from sim.skills.base import CARRY_SPEED, SkillContext, lift_grasped, place, single_grasp


def recenter(ctx: SkillContext, p: Recenter) -> None:
    """Grasp, lift, carry the grasp point to the workspace centre, place."""
    arm, _ = single_grasp(ctx, p.point)
    lift_grasped(ctx, arm, p.lift_height)
    ctx.go(arm, np.array([0.0, 0.0, p.lift_height]), speed=CARRY_SPEED)
    place(ctx, arm, np.zeros(2))
