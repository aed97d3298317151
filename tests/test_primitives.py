"""Typed primitives: serialisation and their own checks."""

import math

import numpy as np
import pytest

from autobag_bt.params import PAPER
from autobag_bt.primitives import ALL_PRIMITIVES, Arm, HandleFling, HeldInsert, InsertObjects, Shake, SideInsert
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace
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
            "SideInsert",
            "HandleFling",
            "HeldInsert",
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


# --- the tier-2 baselines' primitives --------------------------------------------------


class _MmCamera:
    """Pixels at 1 cm each on the table, origin at pixel (0, 0)."""

    def pixel_to_table(self, uv):
        return np.asarray(uv, float) / 100.0


def test_only_the_insertions_count_as_proceeding_to_insertion():
    inserting = {cls.kind for cls in ALL_PRIMITIVES if cls.inserts_objects}
    assert inserting == {"InsertObjects", "SideInsert", "HeldInsert"}


def test_side_insert_defaults_come_from_params_and_it_serialises():
    p = SideInsert(entry=(10.0, 0.0), toward=(0.0, 0.0), first_object=1)
    d = p.to_dict()
    assert d["kind"] == "SideInsert" and d["first_object"] == 1 and list(p.objects) == [1]
    assert (p.height, p.standoff, p.depth, p.push_resist) == (
        PAPER.side_insert.height,
        PAPER.side_insert.standoff,
        PAPER.side_insert.depth,
        PAPER.side_insert.push_resist,
    )


def test_side_insert_reaches_along_the_push_from_standoff_outside_to_depth_inside():
    p = SideInsert(entry=(10.0, 0.0), toward=(0.0, 0.0), height=0.04, standoff=0.08, depth=0.15)
    assert p.direction(_MmCamera()) == pytest.approx((-1.0, 0.0))
    pts = np.array(p.reach(_MmCamera()))
    assert pts == pytest.approx(np.array([[0.18, 0.0, 0.04], [0.10, 0.0, 0.04], [-0.05, 0.0, 0.04]]))
    same = SideInsert(entry=(5.0, 5.0), toward=(5.0, 5.0))
    assert same.direction(_MmCamera()) is None and len(same.reach(_MmCamera())) == 1


@pytest.mark.parametrize(
    "bad",
    [
        {"first_object": -1},
        {"height": 0.0},
        {"depth": -0.1},
        {"standoff": -0.01},
        {"push_resist": 0.0},
        {"height": math.nan},
        {"entry": (math.inf, 0.0)},
    ],
)
def test_side_insert_refuses_bad_fields(bad):
    fields = {"entry": (10.0, 0.0), "toward": (0.0, 0.0), **bad}
    with pytest.raises(ValueError, match="SideInsert"):
        SideInsert(**fields)


def test_handle_fling_takes_the_papers_repetitions_and_reaches_both_strokes():
    p = HandleFling(left=(-10.0, 0.0), right=(10.0, 0.0))
    assert (p.shake_repetitions, p.fling_repetitions) == (2, 3)  # Supplement: 2 shakes, 3 flings
    pts = np.array(p.reach(_MmCamera()))
    h, a, f = p.lift_height, p.shake_amplitude, p.fling_amplitude
    assert pts[:, 2].max() == pytest.approx(h + f) and pts[:, 2].min() == 0.0
    assert pts[:, 0].min() == pytest.approx(-0.1 - a) and pts[:, 0].max() == pytest.approx(0.1 + a)
    assert HandleFling(left=(0.0, 0.0), right=(1.0, 0.0)).to_dict()["kind"] == "HandleFling"


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"shake_repetitions": -1}, "shake_repetitions"),
        ({"fling_repetitions": 21}, "fling_repetitions"),
        ({"fling_repetitions": 2.5}, "fling_repetitions"),
        ({"shake_amplitude": -0.1}, "amplitudes"),
        ({"fling_frequency": 0.0}, "frequencies"),
        ({"fling_amplitude": 0.6, "lift_height": 0.5}, "to the table"),
        ({"lift_height": math.inf}, "finite"),
    ],
)
def test_handle_fling_refuses_bad_fields(bad, match):
    with pytest.raises(ValueError, match=match):
        HandleFling(left=(0.0, 0.0), right=(1.0, 0.0), **bad)


def test_held_insert_defaults_to_the_papers_right_gripper_and_checks_its_carry_height():
    p = HeldInsert(target=(10.0, 20.0), first_object=1)
    assert p.release_arm is Arm.RIGHT and list(p.objects) == [1]
    assert p.to_dict()["release_arm"] == "right"
    assert p.reach(_MmCamera()) == [pytest.approx((0.1, 0.2, PAPER.held_insert.carry_height))]
    for bad in ({"first_object": -1}, {"release_clearance": -0.01}, {"carry_height": 0.0}, {"release_arm": "right"}):
        with pytest.raises(ValueError, match="HeldInsert"):
            HeldInsert(target=(0.0, 0.0), **bad)


def test_the_workspace_refuses_a_fling_above_its_height_limit():
    cam = CameraModel.top_down(160, 120, 0.90, 0.70)
    w = Workspace()
    ok = HandleFling(left=(70.0, 60.0), right=(90.0, 60.0))
    assert w.check(ok, cam) is None
    high = HandleFling(left=(70.0, 60.0), right=(90.0, 60.0), lift_height=0.65, fling_amplitude=0.1)
    why = w.check(high, cam)
    assert why is not None and why.startswith("HandleFling would reach") and "0.750" in why
