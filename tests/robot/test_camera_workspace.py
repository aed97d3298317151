"""The camera model and the workspace check."""

import numpy as np
import pytest

from autobag_bt.primitives import Dilate, Fold, Lift, PinPull, Recenter
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace
from tests.doubles import ScriptedBackend, bag_states


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


def test_camera_round_trip_and_scale():
    cam = CameraModel.top_down(160, 120, 0.9, 0.675)
    px = np.array([[0.0, 0.0], [159.0, 119.0], [80.0, 60.0]])
    assert np.allclose(cam.table_to_pixel(cam.pixel_to_table(px)), px)
    assert cam.metres_per_pixel() == pytest.approx(0.9 / 160)
    x, y = cam.pixel_to_table((0.0, 0.0))
    assert x < 0 < y  # row 0 is the far edge (+y), column 0 the left (-x)


def test_workspace_checks_every_point_a_primitive_visits():
    cam = CameraModel.top_down(160, 120, 0.9, 0.675)
    ws = Workspace()
    assert ws.check(Recenter(point=(80.0, 60.0)), cam) is None
    assert "outside" in ws.check(Fold(point=(150.0, 60.0)), cam)  # 28 cm outward from x = 0.4 m
    assert "outside" in ws.check(Lift(height=0.9), cam)
    wide = Dilate(left=(70.0, 60.0), right=(90.0, 60.0), distance=0.5)
    assert "outside" in ws.check(wide, cam)
    # A pin point off the table is refused; a holding gripper's (no pin point) is not visited.
    assert "outside" in ws.check(PinPull(pin=(1.0, 60.0), pull=(80.0, 60.0)), cam)
    assert ws.check(PinPull(pin=None, pull=(80.0, 60.0)), cam) is None
