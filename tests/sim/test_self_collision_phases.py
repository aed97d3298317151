"""The ``auto`` self-collision policy names every primitive, so a new one is not forgotten."""

from autobag_bt import primitives
from sim.physics.world import SELF_COLLISION_PHASES

FREE = {"Recenter", "Rotate", "Shake", "Fold"}
"""Primitives that move the bag as a whole, where the film passing through itself costs nothing measured."""


def test_every_primitive_is_either_a_self_collision_phase_or_known_free():
    names = {cls.__name__ for cls in primitives.Primitive.__subclasses__()}
    assert names - FREE - SELF_COLLISION_PHASES == set()
    assert FREE.isdisjoint(SELF_COLLISION_PHASES)


def test_every_inserting_primitive_keeps_the_layers_apart():
    inserting = {c.__name__ for c in primitives.Primitive.__subclasses__() if c.inserts_objects}
    assert inserting == {"InsertObjects", "SideInsert", "HeldInsert"}
    assert inserting <= SELF_COLLISION_PHASES
