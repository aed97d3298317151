"""The tier classifier on hand-made states (no physics)."""

import math

import numpy as np
import pytest

from sim.tiers import classify
from tests import segmentations as S

CAL = S.calibration(max_area_px=10_000, max_rim_hull_px=5_000)


def state(tilt_deg, hull_px, area_px):
    t = math.radians(tilt_deg)
    return {"opening_normal": [math.sin(t), 0.0, math.cos(t)], "rim_hull_px": hull_px, "bag_area_px": area_px}


def labels(rim_px=200, handle_px=100):
    lab = np.zeros((120, 160), np.uint8)
    lab.flat[:rim_px] = 2
    lab.flat[rim_px : rim_px + handle_px] = 3
    return lab


@pytest.mark.parametrize(
    ("tilt", "hull", "area", "rim", "handles", "tier", "why"),
    [
        (10, 1_000, 4_000, 200, 100, 1, "opening up"),
        (10, 3_000, 4_000, 200, 100, 3, "already open"),  # too open for tier 1
        (10, 1_000, 4_000, 5, 100, 3, "rim hardly visible"),
        (85, 500, 7_000, 80, 100, 2, "lying sideways"),
        (95, 500, 3_000, 80, 100, 3, "compressed"),  # sideways but not expanded
        (170, 100, 3_000, 10, 0, 3, "no visible handles"),
    ],
)
def test_classify(tilt, hull, area, rim, handles, tier, why):
    report = classify(state(tilt, hull, area), labels(rim, handles), CAL)
    assert report.tier == tier and why in report.reason
    assert report.tilt_deg == pytest.approx(tilt)
    assert report.to_dict()["tier"] == tier
