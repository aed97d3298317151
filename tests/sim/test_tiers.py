"""The tier classifier on hand-made states (no physics)."""

import math

import numpy as np
import pytest

from sim.episode.tiers import classify
from tests import segmentations as S

CAL = S.calibration(max_area_px=10_000, max_rim_hull_px=5_000)


def state(tilt_deg):
    t = math.radians(tilt_deg)
    # The mesh's own hull and area disagree with the labels on purpose: the labels decide.
    return {"opening_normal": [math.sin(t), 0.0, math.cos(t)], "rim_hull_px": 1.0, "bag_area_px": 1.0}


def labels(rim_side, bag_px, handle_px=100):
    """A bag of ``bag_px`` pixels with a square rim outline of side ``rim_side`` (0: a 5-pixel stub)."""
    lab = np.zeros((120, 160), np.uint8)
    lab.flat[:bag_px] = 1
    if rim_side:
        sq = np.zeros((rim_side, rim_side), bool)
        sq[[0, -1], :] = sq[:, [0, -1]] = True
        lab[40 : 40 + rim_side, 50 : 50 + rim_side][sq] = 2
    else:
        lab[60, 50:55] = 2
    lab[0, 160 - handle_px :] = 3
    return lab


@pytest.mark.parametrize(
    ("tilt", "side", "area", "handles", "tier", "why"),
    [
        (10, 32, 4_000, 100, 1, "opening up"),  # A_CH 31^2 / 5000 = 0.19
        (10, 60, 4_000, 100, 0, "already open"),  # A_CH 0.70: too open for tier 1, in no tier
        (10, 0, 4_000, 100, 3, "rim hardly visible"),
        (85, 22, 7_000, 100, 2, "lying sideways"),
        (95, 22, 3_000, 100, 3, "compressed"),  # sideways but not expanded
        (170, 0, 3_000, 0, 3, "no visible handles"),
    ],
)
def test_classify(tilt, side, area, handles, tier, why):
    report = classify(state(tilt), labels(side, area, handles), CAL)
    assert report.tier == tier and why in report.reason
    assert report.tilt_deg == pytest.approx(tilt)
    assert report.to_dict()["tier"] == tier


def test_a_large_but_elongated_opening_is_tier_1_as_the_controller_would_not_insert():
    # A 100 x 30 px rim outline: A_CH 99 * 29 / 5000 = 0.57 (past A2) but E_CH ~3.4 (past
    # E2 = 2.88), so OpeningReady says no and Stage 2 has work to do: tier 1, not "open".
    from autobag_bt.params import PAPER
    from autobag_bt.perception.metrics import compute_metrics
    from autobag_bt.perception.segmentation import Segmentation

    lab = labels(0, 4_000)
    lab[lab == 2] = 1
    outline = np.zeros((30, 100), bool)
    outline[[0, -1], :] = outline[:, [0, -1]] = True
    lab[40:70, 50:150][outline] = 2
    m = compute_metrics(Segmentation(labels=lab, index=0), CAL)
    assert m.hull_area_ratio >= PAPER.thresholds.A2 and m.elongation > PAPER.thresholds.E2
    report = classify(state(10), lab, CAL)
    assert report.tier == 1 and "elongated" in report.reason
    assert report.elongation == pytest.approx(m.elongation)
    # A round hull (a 60 px square: A_CH 0.70, E_CH 1) is ready: in no tier.
    assert classify(state(10), labels(60, 4_000), CAL).tier == 0


def test_classify_measures_a_ch_like_the_controller():
    # The metrics service's A_CH and S of the same labels, not the mesh's projection.
    from autobag_bt.perception.metrics import compute_metrics
    from autobag_bt.perception.segmentation import Segmentation

    lab = labels(32, 4_000)
    report = classify(state(10), lab, CAL)
    m = compute_metrics(Segmentation(labels=lab, index=0), CAL)
    assert report.hull_area_ratio == pytest.approx(m.hull_area_ratio)
    assert report.area_ratio == pytest.approx(m.area_ratio)
    assert report.hull_area_ratio == pytest.approx(31**2 / 5_000)


def test_a_bag_off_the_table_is_in_no_tier():
    # What a tier-3 drop once left: a compressed-looking speck on the floor, filed as tier 3.
    report = classify({**state(120), "on_table": False}, labels(0, 200, 0), CAL)
    assert report.tier == 0 and report.reason == "off the table"
