"""Typed primitives: serialisation and their own checks."""

import pytest

from autobag_bt.primitives import ALL_PRIMITIVES, InsertObjects, Shake
from tests.doubles import ScriptedBackend, bag_states


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


def test_every_primitive_serialises_with_its_kind():
    for cls in ALL_PRIMITIVES:
        assert cls.kind in {
            "Recenter",
            "Rotate",
            "Shake",
            "Fold",
            "Compress",
            "Flip",
            "Dilate",
            "PinPull",
            "InsertObjects",
            "Lift",
        }
    assert Shake(point=(1.0, 2.0)).to_dict() == {
        "kind": "Shake",
        "point": [1.0, 2.0],
        "repetitions": 3,
        "amplitude": 0.7,
        "frequency": 0.4,
        "lift_height": 0.45,
    }


def test_insertion_names_its_objects_and_refuses_a_negative_first():
    p = InsertObjects(targets=((1.0, 2.0),), first_object=1)
    assert list(p.objects) == [1] and p.to_dict()["first_object"] == 1
    assert list(InsertObjects(targets=((1.0, 2.0), (3.0, 4.0))).objects) == [0, 1]
    with pytest.raises(ValueError, match="first_object must be >= 0"):
        InsertObjects(targets=((1.0, 2.0),), first_object=-1)
