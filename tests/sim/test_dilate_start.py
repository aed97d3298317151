"""Where Dilate's fingers go in: where their pixels are seen at the rim, never closer than the arms allow.

A stub context stands in for the cell: pixels map to table points 1 mm a pixel, the rim
is 34 cm high everywhere, and the camera's perspective narrows a spacing there by
1 - z / H, as on the overhead camera.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from autobag_bt.primitives import Dilate
from sim.physics.arms import FloatingArms
from sim.physics.scene import CAMERA_HEIGHT
from sim.skills.stage2 import DILATE_CLEARANCE, dilate_start

pytestmark = pytest.mark.sim

RIM = 0.34
SHRINK = 1.0 - RIM / CAMERA_HEIGHT


class StubContext:
    """Pixels at 1 mm each on the table; every pixel seen at the rim's height on its ray."""

    def __init__(self) -> None:
        self.ctl = SimpleNamespace(arm_model=FloatingArms())

    def xy(self, pixel):
        return np.asarray(pixel, float) / 1000.0

    def opening_xy(self, pixel):
        return self.xy(pixel) * SHRINK, RIM

    def rim_height(self, xy):
        return RIM


FLOOR = FloatingArms().min_tcp_gap + DILATE_CLEARANCE


@pytest.mark.parametrize("spacing_mm", [60.0, FLOOR * 1000 / SHRINK + 1.0])
def test_fingers_far_enough_apart_go_where_their_pixels_are_seen(spacing_mm):
    p = Dilate(left=(100.0 - spacing_mm / 2, 50.0), right=(100.0 + spacing_mm / 2, 50.0))
    (lxy, lz), (rxy, rz) = dilate_start(StubContext(), p)
    assert np.allclose(lxy, StubContext().opening_xy(p.left)[0]) and np.allclose(
        rxy, StubContext().opening_xy(p.right)[0]
    )
    assert lz == rz == RIM


@pytest.mark.parametrize("spacing_mm", [40.0, 30.0, 0.0])  # 40 mm on the table is 31 mm at a 34 cm rim
def test_fingers_too_close_are_spread_about_their_midpoint_to_the_limit_and_the_clearance(spacing_mm):
    p = Dilate(left=(100.0 - spacing_mm / 2, 50.0), right=(100.0 + spacing_mm / 2, 50.0))
    (lxy, lz), (rxy, rz) = dilate_start(StubContext(), p)
    assert np.linalg.norm(rxy - lxy) == pytest.approx(FLOOR)
    assert np.allclose((lxy + rxy) / 2, np.array([0.1, 0.05]) * SHRINK)  # the pixels' midpoint, seen at the rim
    assert rxy[0] > lxy[0] and abs(rxy[1] - lxy[1]) < 1e-9  # along the spread, left to the left
    assert lz == rz == RIM
