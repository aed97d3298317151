"""The paper's primitives, executed physically in the simulated cell, grouped by stage.

* :mod:`sim.skills.base`: the skill context and what every primitive shares.
* :mod:`sim.skills.recenter`: Recenter.
* :mod:`sim.skills.stage1`: Shake, Compress, Flip (and Fold, for data collection).
* :mod:`sim.skills.stage2`: Rotate, Dilate.
* :mod:`sim.skills.insertion`: InsertObjects, PinPull, Lift.
* :mod:`sim.skills.baselines`: the tier-2 baselines' SideInsert (Side Ins.), HandleFling
  and HeldInsert (Handles).

:func:`skill_for` gives the implementation of a primitive.
"""

from __future__ import annotations

from collections.abc import Callable

from autobag_bt.primitives import (
    Compress,
    Dilate,
    Flip,
    Fold,
    HandleFling,
    HeldInsert,
    InsertObjects,
    Lift,
    PinPull,
    Primitive,
    Recenter,
    Rotate,
    Shake,
    SideInsert,
)
from sim.skills.base import SkillContext
from sim.skills.baselines import handle_fling, held_insert, side_insert
from sim.skills.insertion import insert_objects, lift, pin_pull
from sim.skills.recenter import recenter
from sim.skills.stage1 import compress, flip, fold, shake
from sim.skills.stage2 import dilate, rotate

Skill = Callable[[SkillContext, Primitive], None]
"""A physical primitive: moves the grippers through the context's controller, records measurements in ``ctx.data``."""

SKILLS: dict[type[Primitive], Skill] = {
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
    SideInsert: side_insert,
    HandleFling: handle_fling,
    HeldInsert: held_insert,
}
"""Primitive type -> physical implementation."""


def skill_for(primitive: Primitive) -> Skill:
    """The implementation of a primitive's type."""
    return SKILLS[type(primitive)]
