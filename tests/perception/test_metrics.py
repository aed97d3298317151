"""Bag opening metrics S, A_CH, E_CH on synthetic maps with known geometry."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from autobag_bt.params import PAPER, Plausibility
from autobag_bt.perception.metrics import BagMetrics, compute_metrics, rim_on_bag_fraction
from autobag_bt.perception.segmentation import SegClass
from tests import segmentations as S

CAL = S.calibration()


def metrics(seg):
    return compute_metrics(seg, CAL)


def angle_deg(d):
    """Angle of an undirected image direction, from +u toward +v, in [0, 180)."""
    return math.degrees(math.atan2(d[1], d[0])) % 180.0


# --- S -----------------------------------------------------------------------------------


def test_area_ratio_counts_bag_rim_and_handle_pixels():
    seg = S.open_bag()
    S.draw_disc(seg.labels, (128, 100), 5)
    m = metrics(seg)
    assert m.bag_pixels == np.count_nonzero(seg.labels)
    assert m.rim_pixels == np.count_nonzero(seg.labels == SegClass.RIM)
    assert m.handle_pixels == np.count_nonzero(seg.labels == SegClass.HANDLE) > 0
    assert m.area_ratio == pytest.approx(m.bag_pixels / CAL.max_area_px)


def test_area_ratio_of_flat_rectangle_matches_its_area():
    m = compute_metrics(S.flat_bag(size=(120, 60)), S.calibration(max_area_px=120 * 60))
    assert m.area_ratio == pytest.approx(1.0, rel=0.05)


# --- A_CH and E_CH -----------------------------------------------------------------------


def test_ring_40_by_10_has_elongation_4():
    m = metrics(S.open_bag(rim_axes=(40, 10), thickness=1))
    assert m.valid and m.reason == ""
    assert m.elongation == pytest.approx(4.0, rel=0.03)


@pytest.mark.parametrize("thickness", [1, 3, 5])
def test_elongation_is_ratio_of_outer_rim_extents(thickness):
    seg = S.open_bag(rim_axes=(40, 10), thickness=thickness)
    v, u = np.nonzero(seg.rim)
    expected = (u.max() - u.min()) / (v.max() - v.min())  # the hull is the ellipse through the outermost pixels
    assert metrics(seg).elongation == pytest.approx(expected, rel=0.03)


def test_circle_has_elongation_1_and_no_preferred_sign_issue():
    m = metrics(S.open_bag(rim_axes=(30, 30), thickness=2))
    assert 1.0 <= m.elongation < 1.03


def test_hull_area_of_thin_ring_is_ellipse_area():
    m = metrics(S.open_bag(rim_axes=(40, 10), thickness=1))
    assert m.hull_area_px == pytest.approx(math.pi * 40 * 10, rel=0.05)
    assert m.hull_area_ratio == pytest.approx(m.hull_area_px / CAL.max_rim_hull_px)
    assert m.hull_area_px == pytest.approx(cv2.contourArea(m.rim_hull.astype(np.float32)))


def test_axis_lengths_are_those_of_the_ring():
    m = metrics(S.open_bag(rim_axes=(40, 10), thickness=1))
    assert m.major_axis_length == pytest.approx(80, rel=0.03)
    assert m.minor_axis_length == pytest.approx(20, rel=0.06)
    assert m.elongation == pytest.approx(m.major_axis_length / m.minor_axis_length)


def test_elongation_equals_pca_of_filled_hull_pixels():
    """The polygon-moment PCA is the PCA of the filled hull region (cv2.PCACompute2 on its pixels)."""
    m = metrics(S.open_bag(rim_axes=(35, 12), angle_deg=25, thickness=3))
    filled = np.zeros(S.SHAPE, np.uint8)
    cv2.fillConvexPoly(filled, np.round(m.rim_hull).astype(np.int32), 1)
    pts = cv2.findNonZero(filled).reshape(-1, 2).astype(np.float64)
    _, _, evals = cv2.PCACompute2(pts, mean=None)
    assert m.elongation == pytest.approx(math.sqrt(evals[0, 0] / evals[1, 0]), rel=0.03)


@pytest.mark.parametrize("angle", [0.0, 30.0, 75.0, 135.0])
def test_major_axis_follows_rim_angle_and_elongation_is_rotation_invariant(angle):
    ref = metrics(S.open_bag(rim_axes=(40, 12), angle_deg=0.0, thickness=2)).elongation
    m = metrics(S.open_bag(rim_axes=(40, 12), angle_deg=angle, thickness=2))
    diff = (angle_deg(m.major_axis) - angle) % 180.0
    assert min(diff, 180.0 - diff) < 1.0
    assert m.elongation == pytest.approx(ref, rel=0.03)


def test_axes_are_orthonormal_and_sign_canonical():
    m = metrics(S.open_bag(rim_axes=(40, 12), angle_deg=120.0))
    a, b = np.array(m.major_axis), np.array(m.minor_axis)
    assert np.linalg.norm(a) == pytest.approx(1.0) and np.linalg.norm(b) == pytest.approx(1.0)
    assert abs(a @ b) < 1e-9
    for d in (a, b):
        assert d[0] > 0 or (d[0] == 0 and d[1] > 0)


def test_opening_centre_is_ring_centre_and_rim_centroid_too():
    m = metrics(S.open_bag(centre=(100, 140), rim_axes=(30, 15), angle_deg=40))
    assert m.opening_centre == pytest.approx((100, 140), abs=0.5)
    assert m.rim_centroid == pytest.approx((100, 140), abs=0.5)
    assert m.bag_centroid == pytest.approx((100, 140), abs=0.5)


def test_rim_hull_is_readonly_float_polygon():
    m = metrics(S.open_bag())
    assert m.rim_hull.ndim == 2 and m.rim_hull.shape[1] == 2 and m.rim_hull.dtype == np.float64
    with pytest.raises(ValueError):
        m.rim_hull[0, 0] = 0.0


def test_upward_and_sideways_openings_against_paper_thresholds():
    """A round mouth passes E1 and E2; a slit (sideways bag) does not."""
    t = PAPER.thresholds
    round_mouth = metrics(S.open_bag(rim_axes=(30, 24)))
    slit = metrics(S.open_bag(rim_axes=(60, 6), thickness=1))
    assert round_mouth.elongation < t.E2 < t.E1
    assert slit.elongation > t.E1


def test_opening_is_the_conditions_rule_at_its_bounds():
    m = metrics(S.open_bag(rim_axes=(30, 24)))
    a, e = m.hull_area_ratio, m.elongation
    assert m.valid and m.opening(a, e)  # both bounds inclusive
    assert not m.opening(a + 1e-6, e) and not m.opening(a, e - 1e-6)
    assert not metrics(S.flat_bag()).opening(0.0, math.inf)  # no rim: not valid, whatever the bounds


# --- degenerate input --------------------------------------------------------------------


def assert_no_opening(m: BagMetrics):
    assert m.hull_area_ratio == 0.0 and m.hull_area_px == 0.0
    assert m.elongation == math.inf
    assert not (m.elongation <= PAPER.thresholds.E1)
    assert m.opening_centre is None and m.major_axis is None and m.minor_axis is None
    assert m.major_axis_length == 0.0 and m.minor_axis_length == 0.0
    assert not m.valid and m.reason


def test_no_bag():
    m = metrics(S.seg(S.blank()))
    assert_no_opening(m)
    assert m.area_ratio == 0.0 and m.bag_pixels == 0
    assert m.bag_centroid is None and m.rim_hull is None and m.rim_centroid is None
    assert "no bag" in m.reason


def test_no_rim():
    m = metrics(S.flat_bag())
    assert_no_opening(m)
    assert m.area_ratio > 0 and m.bag_centroid == pytest.approx((128, 128), abs=0.5)
    assert m.rim_hull is None and m.rim_centroid is None
    assert "no rim" in m.reason


def test_one_rim_pixel():
    seg = S.flat_bag()
    seg.labels[120, 130] = SegClass.RIM
    m = metrics(seg)
    assert_no_opening(m)
    assert m.rim_hull.shape == (1, 2) and m.rim_centroid == (130.0, 120.0)
    assert "no area" in m.reason


def test_two_rim_pixels():
    seg = S.flat_bag()
    seg.labels[120, 110] = seg.labels[125, 140] = SegClass.RIM
    m = metrics(seg)
    assert_no_opening(m)
    assert m.rim_hull.shape == (2, 2) and m.rim_centroid == (125.0, 122.5)


@pytest.mark.parametrize("end", [(170, 110), (80, 150), (120, 150)])
def test_rim_pixels_on_a_line(end):
    """Horizontal, vertical and 45-degree lines are exactly collinear pixel sets."""
    seg = S.flat_bag()
    cv2.line(seg.labels, (80, 110), end, int(SegClass.RIM), 1)
    m = metrics(seg)
    assert_no_opening(m)
    assert m.rim_pixels > 30 and len(m.rim_hull) == 2


def test_rasterised_oblique_line_is_a_thin_valid_hull():
    """A staircase line has a little area: the metrics are defined and say 'not round'."""
    seg = S.flat_bag()
    cv2.line(seg.labels, (80, 110), (170, 140), int(SegClass.RIM), 1)
    m = metrics(seg)
    assert m.valid and 0 < m.hull_area_ratio < 0.05
    assert m.elongation > 10 * PAPER.thresholds.E1


def test_three_rim_pixels_make_a_valid_triangle():
    seg = S.flat_bag()
    seg.labels[110, 100] = seg.labels[110, 120] = seg.labels[130, 110] = SegClass.RIM
    m = metrics(seg)
    assert m.valid and m.hull_area_px == pytest.approx(200.0)
    assert math.isfinite(m.elongation) and m.elongation >= 1.0


SCENES = {
    "blank": lambda: S.seg(S.blank()),
    "flat": S.flat_bag,
    "open": S.open_bag,
    "lying": S.lying_bag,
    "c": S.c_shaped_bag,
    "handles": S.bag_with_handles,
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_no_nan_and_json_ready(name):
    m = metrics(SCENES[name]())
    d = m.to_dict()
    json.dumps(d)
    for v in d.values():
        for x in np.ravel(np.asarray(v if v is not None else [], dtype=object)):
            assert not (isinstance(x, float) and math.isnan(x))


def test_guard_rejects_nan():
    good = metrics(S.open_bag())
    fields = {k: getattr(good, k) for k in good.to_dict()}
    with pytest.raises(ValueError, match="NaN"):
        BagMetrics(**{**fields, "elongation": float("nan")})
    with pytest.raises(ValueError, match="opening_centre"):
        BagMetrics(**{**fields, "opening_centre": (float("nan"), 1.0)})


# --- plausibility: maps no bag can give ---------------------------------------------------

GARBAGE = {
    "all_rim": (S.all_rim, ["S 6.55 above the maximum 2", "A_CH 13.01 above the maximum 2", "rim off the bag"]),
    "noise": (S.noise, ["S 4.90 above", "A_CH 13.00 above"]),
    "checkerboard": (S.checkerboard, ["S 3.28 above", "A_CH 13.00 above", "rim off the bag"]),
    "one_pixel_bag": (S.one_pixel_bag, ["bag too small: 1 px"]),
    "rim_beside_bag": (S.rim_beside_bag, ["rim off the bag: 0% of rim px"]),
}


@pytest.mark.parametrize("name", sorted(GARBAGE))
def test_impossible_maps_are_invalid_with_the_broken_limits_as_reason(name):
    make, why = GARBAGE[name]
    m = metrics(make())
    assert not m.plausible and not m.valid
    assert m.reason.startswith("implausible segmentation: ")
    for part in why:
        assert part in m.reason


def test_an_implausible_map_still_reports_what_was_measured():
    m = metrics(S.all_rim())
    assert m.area_ratio == pytest.approx(256 * 256 / CAL.max_area_px)  # 6.55
    assert m.hull_area_ratio == pytest.approx(255 * 255 / CAL.max_rim_hull_px)  # 13.0
    assert m.opening_centre == pytest.approx((127.5, 127.5))


def test_a_rim_off_the_bag_is_caught_with_s_and_a_ch_in_range():
    m = metrics(S.rim_beside_bag())
    lim = PAPER.plausibility
    assert lim.min_area_ratio < m.area_ratio < lim.max_area_ratio and m.hull_area_ratio < lim.max_hull_area_ratio
    assert m.hull_area_ratio > PAPER.thresholds.A2 and m.elongation < PAPER.thresholds.E2  # would read "ready"
    assert not m.plausible and "rim off the bag" in m.reason


@pytest.mark.parametrize("name", sorted(set(SCENES) - {"blank"}))
def test_drawn_bags_are_plausible(name):
    assert metrics(SCENES[name]()).plausible


def test_no_bag_in_view_is_plausible_but_not_valid():
    m = metrics(S.seg(S.blank()))
    assert m.plausible and not m.valid and m.reason == "no bag pixels"


def test_rim_on_bag_fraction():
    assert rim_on_bag_fraction(S.open_bag(thickness=5)) == 1.0
    assert rim_on_bag_fraction(S.flat_bag()) == 1.0  # no rim: nothing to judge
    assert rim_on_bag_fraction(S.rim_beside_bag()) == 0.0
    # a lying bag's rim band (the rim at the bag's end) touches the bag along one side
    assert rim_on_bag_fraction(S.lying_bag()) == 1.0
    # the same ring on the bag and off it: half the rim pixels are on
    labels = S.draw_rect(S.blank(), (64, 128), (100, 100))
    S.draw_rim_ring(labels, (64, 128), (30, 20))
    S.draw_rim_ring(labels, (192, 128), (30, 20))
    assert rim_on_bag_fraction(S.seg(labels)) == pytest.approx(0.5)


def test_a_bag_at_the_smallest_area_is_plausible():
    lim = PAPER.plausibility
    n = math.ceil(lim.min_area_ratio * CAL.max_area_px)
    labels = S.blank()
    labels.ravel()[:n] = SegClass.BAG
    assert metrics(S.seg(labels)).plausible
    labels.ravel()[n - 1] = SegClass.BACKGROUND
    assert not metrics(S.seg(labels)).plausible


def test_limits_are_parameters():
    loose = Plausibility(max_area_ratio=10.0, max_hull_area_ratio=20.0, min_rim_on_bag=0.0)
    m = compute_metrics(S.all_rim(), CAL, loose)
    assert m.plausible and m.valid and m.reason == ""


@pytest.mark.parametrize(
    "bad",
    [
        {"min_area_ratio": -0.1},
        {"min_area_ratio": 3.0},
        {"max_area_ratio": float("nan")},
        {"max_hull_area_ratio": 0.0},
        {"min_rim_on_bag": 1.5},
    ],
)
def test_inconsistent_limits_are_refused(bad):
    with pytest.raises(ValueError, match="Plausibility: "):
        Plausibility(**bad)
