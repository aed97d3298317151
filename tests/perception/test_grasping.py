"""Grasp-point selection on synthetic maps whose answers follow from their geometry."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping as G
from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import SegClass
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace
from tests import segmentations as S

CAL = S.calibration()
W = Workspace()
CAMERA = CameraModel.top_down(256, 256, W.width, W.depth)
SQUARE = CameraModel.top_down(256, 256, W.width, W.width)  # square pixels: image angles are table angles


def rng(seed=0):
    return np.random.default_rng(seed)


def on(mask, p):
    return bool(mask[round(p[1]), round(p[0])])


def with_stray_blob(seg):
    """Add a small misclassified bag blob far from the bag."""
    S.draw_disc(seg.labels, (20, 20), 3, SegClass.BAG)
    return seg


def opening(**kw):
    seg = S.open_bag(**kw)
    return seg, compute_metrics(seg, CAL)


# --- absent regions ------------------------------------------------------------------------

BLANK = S.seg(S.blank())


@pytest.mark.parametrize(
    "call",
    [
        lambda: G.sample_on_bag(BLANK, rng()),
        lambda: G.sample_on_boundary(BLANK, rng()),
        lambda: G.shake_point(BLANK, rng()),
        lambda: G.compress_point(BLANK),
        lambda: G.flip_points(BLANK),
        lambda: G.bag_centre(BLANK),
        lambda: G.pin_pull_points(BLANK),
    ],
)
def test_no_bag_raises_no_grasp_point(call):
    with pytest.raises(G.NoGraspPointError, match="no bag"):
        call()


def test_no_grasp_point_error_is_a_value_error():
    assert issubclass(G.NoGraspPointError, ValueError)


@pytest.mark.parametrize(
    "call",
    [
        lambda m: G.rotation_to_align_minor_axis(m),
        lambda m: G.dilate_points(S.flat_bag(), m, 5.0),
        lambda m: G.insertion_targets(m, 2),
    ],
)
def test_no_opening_raises_no_grasp_point(call):
    m = compute_metrics(S.flat_bag(), CAL)
    with pytest.raises(G.NoGraspPointError, match="no rim"):
        call(m)


# --- sampling -------------------------------------------------------------------------------


def test_sample_on_bag_is_on_bag_uniform_and_ignores_stray_blobs():
    seg = with_stray_blob(S.flat_bag(size=(120, 60)))
    g = rng(1)
    pts = np.array([G.sample_on_bag(seg, g) for _ in range(1500)])
    assert all(on(seg.bag, p) for p in pts)
    assert pts[:, 0].min() > 60  # never the blob at (20, 20)
    # uniform on a 121 x 61 rectangle: mean at its centre, std of u near 121 / sqrt(12)
    assert pts.mean(axis=0) == pytest.approx((128, 128), abs=3.0)
    assert pts[:, 0].std() == pytest.approx(121 / math.sqrt(12), rel=0.06)


def test_sample_on_boundary_gives_edge_pixels_all_round():
    seg = with_stray_blob(S.flat_bag(size=(120, 60)))
    inner = cv2.erode(seg.bag.view(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    g = rng(2)
    pts = np.array([G.sample_on_boundary(seg, g) for _ in range(500)])
    assert all(on(seg.bag, p) and not on(inner, p) for p in pts)
    assert pts[:, 0].min() > 60
    # all four sides are hit
    assert {68.0, 188.0} <= set(pts[:, 0]) and {98.0, 158.0} <= set(pts[:, 1])


@pytest.mark.parametrize("fn", [G.sample_on_bag, G.sample_on_boundary, G.shake_point])
def test_sampling_is_deterministic_for_a_seed(fn):
    seg = S.lying_bag(angle_deg=20)
    a = [fn(seg, rng(7)) for _ in range(3)]
    b = [fn(seg, rng(7)) for _ in range(3)]
    assert a == b
    g = rng(7)
    assert len({fn(seg, g) for _ in range(20)}) > 1


@pytest.mark.parametrize("fn", [G.sample_on_bag, G.sample_on_boundary])
def test_sampling_keeps_away_from_grasps_that_missed(fn):
    seg = S.flat_bag(size=(120, 60))
    missed = [(68.0, 128.0), (128.0, 98.0)]
    g = rng(3)
    pts = np.array([fn(seg, g, missed, 20.0) for _ in range(300)])
    assert all(on(seg.bag, p) for p in pts)
    assert min(np.hypot(*(pts - m).T).min() for m in missed) >= 20.0
    with pytest.raises(G.NoGraspPointError, match="grasp that missed"):
        fn(seg, g, [(128.0, 128.0)], 500.0)


# --- handles and Shake ----------------------------------------------------------------------


def test_visible_handles_largest_first_and_min_pixels():
    seg = S.bag_with_handles(handle_centres=((90, 90),), handle_radius=6)
    S.draw_disc(seg.labels, (160, 90), 10)
    S.draw_disc(seg.labels, (128, 150), 2)  # 13 px: below PAPER.thresholds.handle_min_pixels
    hs = G.visible_handles(seg)
    assert [h.centre for h in hs] == [(160.0, 90.0), (90.0, 90.0)]
    assert hs[0].pixels > hs[1].pixels >= PAPER.thresholds.handle_min_pixels
    assert len(G.visible_handles(seg, min_pixels=1)) == 3


def test_shake_grasps_centre_of_largest_handle():
    seg = S.bag_with_handles(handle_centres=((90, 90),), handle_radius=6)
    S.draw_disc(seg.labels, (160, 90), 10)
    assert G.shake_point(seg, rng()) == pytest.approx((160, 90), abs=0.01)


def test_shake_centre_of_loop_handle_lies_on_the_handle():
    seg = S.flat_bag(size=(140, 80))
    S.draw_handle_arc(seg.labels, (128, 100), 20)
    p = G.shake_point(seg, rng())
    assert on(seg.handles, p)
    assert abs(p[0] - 128) <= 1.0  # symmetric arc: nearest handle pixel to its centroid is at the top


def test_shake_without_visible_handle_samples_the_boundary():
    seg = S.flat_bag(size=(120, 60))
    S.draw_disc(seg.labels, (128, 128), 2)  # too small to count as a handle
    inner = cv2.erode(seg.bag.view(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    g = rng(3)
    for _ in range(50):
        p = G.shake_point(seg, g)
        assert on(seg.bag, p) and not on(inner, p)
    assert G.shake_point(seg, rng(), min_handle_pixels=1) == (128.0, 128.0)


# --- Compress --------------------------------------------------------------------------------


def test_compress_grasps_bottom_centre_of_lying_bag():
    seg = S.lying_bag(size=(140, 60))  # rim on the left: bottom edge is the column u = 198
    p = G.compress_point(seg)
    assert p == pytest.approx((198 - G.EDGE_INSET_PX, 128), abs=1.0)


@pytest.mark.parametrize("angle", [30.0, 115.0, -60.0])
def test_compress_point_is_on_far_half_of_rotated_bag(angle):
    seg = S.lying_bag(size=(140, 60), angle_deg=angle)
    p = np.array(G.compress_point(seg))
    t = np.radians(angle)
    along = np.array([np.cos(t), np.sin(t)])  # from the rim end to the bottom end
    bottom_mid = np.array([128.0, 128.0]) + 70 * along
    assert on(seg.bag, p)
    assert (p - 128) @ along > 50
    assert np.linalg.norm(p - bottom_mid) < G.EDGE_INSET_PX + 3


def test_compress_shrinks_toward_centre_past_a_notch():
    seg = S.lying_bag(size=(140, 60))
    notch = np.array([[199, 110], [199, 146], [170, 128]], np.int32)  # background wedge at the bottom's middle
    cv2.fillPoly(seg.labels, [notch], 0)
    p = G.compress_point(seg)
    dt = cv2.distanceTransform(seg.bag.view(np.uint8), cv2.DIST_L2, 3)
    assert on(seg.bag, p) and dt[round(p[1]), round(p[0])] >= G.EDGE_INSET_PX
    assert p[1] == pytest.approx(128, abs=1.0) and 150 < p[0] < 171


def test_compress_uses_handles_when_rim_hidden_and_centre_without_either():
    seg = S.flat_bag(size=(140, 60))
    assert G.compress_point(seg) == G.bag_centre(seg)
    S.draw_disc(seg.labels, (70, 128), 6)  # handle on the left: bottom is on the right
    assert G.compress_point(seg)[0] > 180


def test_compress_walks_on_past_grasps_that_missed():
    seg = S.lying_bag(size=(140, 60))  # the bottom's walk runs along v = 128 from u = 198 to the centre
    first = G.compress_point(seg)
    second = G.compress_point(seg, avoid=[first], avoid_px=6.0)
    third = G.compress_point(seg, avoid=[first, second], avoid_px=6.0)
    assert second == pytest.approx((first[0] - 6, 128), abs=1.0)
    assert third == pytest.approx((first[0] - 12, 128), abs=1.0)
    assert G.compress_point(seg, avoid=[], avoid_px=6.0) == first
    with pytest.raises(G.NoGraspPointError, match="grasps that missed"):
        G.compress_point(seg, avoid=[(160.0, 128.0)], avoid_px=80.0)  # the walk and the centre
    flat = S.flat_bag(size=(140, 60))  # no rim nor handle: the bag centre, or nothing
    with pytest.raises(G.NoGraspPointError):
        G.compress_point(flat, avoid=[G.bag_centre(flat)], avoid_px=3.0)


# --- Flip, bag centre ---------------------------------------------------------------------------


def test_flip_points_are_row_ends_moved_inward():
    seg = S.flat_bag(size=(120, 60))  # columns 68..188
    left, right = G.flip_points(seg)
    assert left == (68.0 + G.EDGE_INSET_PX, 128.0)
    assert right == (188.0 - G.EDGE_INSET_PX, 128.0)
    assert G.flip_points(seg, inset_px=0) == ((68.0, 128.0), (188.0, 128.0))


def test_flip_points_on_c_shape_and_thin_bag_stay_on_bag():
    c = S.c_shaped_bag()
    for p in G.flip_points(c):
        assert on(c.bag, p)
    thin = S.seg(S.draw_rect(S.blank(), (128, 128), (3, 80)))
    left, right = G.flip_points(thin)
    assert left[0] <= right[0] and on(thin.bag, left) and on(thin.bag, right)


def test_flip_ignores_stray_blob():
    assert G.flip_points(with_stray_blob(S.flat_bag())) == G.flip_points(S.flat_bag())


def test_bag_centre_is_centroid_when_on_bag():
    seg = with_stray_blob(S.flat_bag(centre=(100, 140)))
    assert G.bag_centre(seg) == pytest.approx((100, 140), abs=0.5)


def test_bag_centre_of_c_shape_is_nearest_bag_pixel_to_centroid():
    seg = S.c_shaped_bag()
    centroid = compute_metrics(seg, CAL).bag_centroid
    assert not on(seg.bag, centroid)
    p = G.bag_centre(seg)
    assert on(seg.bag, p)
    v, u = np.nonzero(seg.bag)
    best = np.sqrt((u - centroid[0]) ** 2 + (v - centroid[1]) ** 2).min()
    assert math.dist(p, centroid) == pytest.approx(best)


# --- off centre ----------------------------------------------------------------------------


def test_bag_offset():
    centred = S.flat_bag(size=(60, 50))
    shifted = S.flat_bag(centre=(215, 128), size=(60, 50))
    assert G.bag_offset(centred, CAMERA) < 0.01
    expected = float(np.hypot(*CAMERA.pixel_to_table((215, 128))))
    assert G.bag_offset(shifted, CAMERA) == pytest.approx(expected, abs=1e-3)
    assert G.bag_offset(BLANK, CAMERA) is None


# --- Rotate (Stage 2) ------------------------------------------------------------------------------


def test_rotation_for_rim_at_30_degrees_is_minus_60():
    """cv2 angle 30 deg turns the major axis clockwise on screen; its minor axis then points 60 deg CCW
    of +u on screen, so a clockwise 60 deg turn (gamma = -60 deg) makes it horizontal."""
    _, m = opening(rim_axes=(40, 10), angle_deg=30)
    assert math.degrees(G.rotation_to_align_minor_axis(m)) == pytest.approx(-60.0, abs=1.0)


@pytest.mark.parametrize("angle", [0.0, 10.0, 45.0, 80.0, 100.0, 150.0, -20.0])
def test_rotation_makes_minor_axis_horizontal_with_smallest_turn(angle):
    _, m = opening(rim_axes=(40, 14), angle_deg=angle)
    gamma = G.rotation_to_align_minor_axis(m)
    assert -math.pi / 2 <= gamma < math.pi / 2
    du, dv = m.minor_axis
    phi = math.atan2(-dv, du)  # CCW on screen
    assert abs(math.sin(phi + gamma)) < 0.02  # rotated by gamma CCW, the minor axis is horizontal


def test_rotation_with_square_pixel_top_down_camera_matches_image_convention():
    for angle in (15.0, 70.0, 130.0):
        _, m = opening(rim_axes=(40, 14), angle_deg=angle)
        assert G.rotation_to_align_minor_axis(m, SQUARE) == pytest.approx(G.rotation_to_align_minor_axis(m))


def rotated_table_minor_axis(m, camera, gamma):
    c = np.array(m.opening_centre)
    dx, dy = camera.pixel_to_table(c + m.minor_axis) - camera.pixel_to_table(c)
    return dx * math.cos(gamma) - dy * math.sin(gamma), dx * math.sin(gamma) + dy * math.cos(gamma)


@pytest.mark.parametrize("mirror", [False, True])
def test_rotation_with_camera_aligns_table_minor_axis_with_x(mirror):
    """Through the camera, gamma turns the table image of the minor axis onto table x (also for a
    mirrored image or non-square pixels, where the image-only angle would be wrong)."""
    h = CAMERA.pixel_to_table_h.copy()
    if mirror:
        h[0] *= -1  # columns run along -x
    camera = CameraModel(256, 256, h)
    _, m = opening(rim_axes=(40, 14), angle_deg=25)
    gamma = G.rotation_to_align_minor_axis(m, camera)
    rx, ry = rotated_table_minor_axis(m, camera, gamma)
    assert abs(ry) < 1e-9 and abs(rx) > 1e-4


def test_rotation_sign_flips_with_a_mirrored_camera():
    h = SQUARE.pixel_to_table_h.copy()
    h[0] *= -1
    _, m = opening(rim_axes=(40, 14), angle_deg=25)
    assert G.rotation_to_align_minor_axis(m, CameraModel(256, 256, h)) == pytest.approx(
        -G.rotation_to_align_minor_axis(m), abs=1e-9
    )


# --- Dilate ------------------------------------------------------------------------------------------


def test_dilate_points_straddle_opening_centre_horizontally():
    seg, m = opening(centre=(110, 140), rim_axes=(30, 20), angle_deg=50)
    left, right = G.dilate_points(seg, m, 6.0)
    cu, cv = m.opening_centre
    assert left == pytest.approx((cu - 6.0, cv)) and right == pytest.approx((cu + 6.0, cv))
    assert G.dilate_points(seg, m, 0.0) == (m.opening_centre, m.opening_centre)


def test_dilate_points_reject_bad_offsets():
    seg, m = opening()
    with pytest.raises(ValueError):
        G.dilate_points(seg, m, -1.0)
    with pytest.raises(G.NoGraspPointError, match="outside"):
        G.dilate_points(seg, m, 200.0)


# --- insertion ---------------------------------------------------------------------------------------


def test_one_object_goes_to_opening_centre():
    _, m = opening(rim_axes=(40, 25), angle_deg=20)
    [t] = G.insertion_targets(m, 1)
    assert t == pytest.approx(m.opening_centre, abs=0.05)


@pytest.mark.parametrize("angle", [0.0, 35.0, 100.0])
def test_two_objects_go_to_centroids_of_the_hull_halves(angle):
    """Each half of an ellipse of semi-major a has its centroid 4a / (3 pi) from the centre."""
    _, m = opening(rim_axes=(40, 25), angle_deg=angle, thickness=1)
    a = m.major_axis_length / 2
    c, major = np.array(m.opening_centre), np.array(m.major_axis)
    targets = np.array(G.insertion_targets(m, 2))
    offsets = (targets - c) @ major
    assert offsets == pytest.approx([-4 * a / (3 * math.pi), 4 * a / (3 * math.pi)], rel=0.03)
    assert np.abs((targets - c) @ np.array(m.minor_axis)) == pytest.approx([0, 0], abs=0.5)
    hull = m.rim_hull.astype(np.float32)
    for t in targets:
        assert cv2.pointPolygonTest(hull, (float(t[0]), float(t[1])), False) > 0


def test_three_objects_middle_at_centre_and_ordered_along_major_axis():
    _, m = opening(rim_axes=(45, 20), angle_deg=10)
    targets = np.array(G.insertion_targets(m, 3))
    along = (targets - np.array(m.opening_centre)) @ np.array(m.major_axis)
    assert np.all(np.diff(along) > 0) and along[1] == pytest.approx(0, abs=0.5)


def test_next_object_takes_the_free_region_when_the_axis_sign_flips():
    # After Stage 2's Rotate the major axis is near vertical; tilted 3 deg either way its
    # sign (du > 0) points up in one frame and down in the other, so "region 1" of the
    # second frame is where object 0 went in. The next object takes the other half.
    _, first = opening(rim_axes=(40, 25), angle_deg=93.0)
    _, second = opening(centre=(140, 120), rim_axes=(40, 25), angle_deg=87.0)
    assert np.array(first.major_axis) @ np.array(second.major_axis) < 0  # the premise: flipped
    t0 = G.next_insertion_target(first, 2)
    assert t0 == G.insertion_targets(first, 2)[0]
    offset = tuple(np.subtract(t0, first.opening_centre))
    t1 = G.next_insertion_target(second, 2, [offset])
    below = float((np.subtract(t1, second.opening_centre)) @ np.subtract(t0, first.opening_centre))
    assert below < 0  # across the centre from where object 0 lies now (moved with the bag)
    assert t1 != G.insertion_targets(second, 2)[1]  # which the regions' order alone would give


def test_insertion_needs_an_object():
    with pytest.raises(ValueError):
        G.insertion_targets(opening()[1], 0)


# --- Pin-Pull ----------------------------------------------------------------------------------------


def test_pin_pull_uses_two_handle_centres_left_first():
    seg = S.bag_with_handles(handle_centres=((170, 80), (90, 85)))
    pts = G.pin_pull_points(seg)
    assert pts.source == "handles"
    assert pts.left_point == pytest.approx((90, 85), abs=0.01)
    assert pts.right_point == pytest.approx((170, 80), abs=0.01)


@pytest.mark.parametrize("centres", [((90, 80),), ()])
def test_pin_pull_falls_back_to_bag_endpoints(centres):
    seg = S.bag_with_handles(handle_centres=centres)
    pts = G.pin_pull_points(seg)
    assert pts.source == "endpoints"
    assert (pts.left_point, pts.right_point) == G.flip_points(seg)


def test_pin_pull_ignores_handles_below_min_pixels():
    seg = S.bag_with_handles(handle_centres=((90, 80), (170, 80)), handle_radius=2)
    assert G.pin_pull_points(seg).source == "endpoints"
    assert G.pin_pull_points(seg, min_handle_pixels=5).source == "handles"


# --- data collection policy ----------------------------------------------------------------------------


def test_first_reachable_walks_in_to_the_first_accepted_point_or_none():
    def inside(p):
        return p[0] <= 100.0

    assert G.first_reachable((90.0, 5.0), (0.0, 5.0), inside) == (90.0, 5.0)
    assert G.first_reachable((110.0, 5.0), (0.0, 5.0), inside) == (100.0, 5.0)
    # at most halfway: (100, 5) is only reached past the middle of 110 -> 80
    assert G.first_reachable((110.0, 5.0), (80.0, 5.0), inside, max_fraction=0.3) is None
    assert G.first_reachable((110.0, 5.0), (80.0, 5.0), inside) == (100.0, 5.0)
    assert G.first_reachable((110.0, 5.0), (105.0, 5.0), inside) is None
