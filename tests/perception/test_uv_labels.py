"""Colour-threshold labelling of UV frames (autobag_bt.perception.uv_labels) on synthetic images drawn with OpenCV."""

import cv2
import numpy as np
import pytest

from autobag_bt.perception.segmentation import SegClass
from autobag_bt.perception.uv_labels import (
    DEFAULT_THRESHOLDS,
    LabelThresholds,
    bag_mask_from_rgb,
    estimate_table_colour,
    labels_from_uv,
    paint_masks,
    remove_small_components,
)

SHAPE = (120, 160)
RED, GREEN = (230, 30, 25), (40, 230, 60)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def dark_frame(seed: int = 0, noise: float = 3.0) -> np.ndarray:
    """A UV frame of nothing: dark violet with sensor noise."""
    rng = np.random.default_rng(seed)
    img = np.zeros((*SHAPE, 3), np.float32) + (6, 4, 14)
    img += rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def rim_band() -> np.ndarray:
    """Truth: an elliptical rim band 4 px thick."""
    mask = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(mask, (80, 60), (50, 30), 0, 0, 360, 1, 4)
    return mask.astype(bool)


def handles() -> np.ndarray:
    mask = np.zeros(SHAPE, np.uint8)
    cv2.rectangle(mask, (20, 10), (32, 28), 1, -1)
    cv2.rectangle(mask, (128, 10), (140, 28), 1, -1)
    return mask.astype(bool)


def paint(img: np.ndarray, mask: np.ndarray, colour, strength: float = 1.0) -> np.ndarray:
    out = img.copy()
    out[mask] = np.clip(np.array(colour) * strength, 0, 255).astype(np.uint8)
    return out


def test_clean_paint_is_found_exactly():
    rim, hnd = rim_band(), handles()
    uv = paint(paint(dark_frame(), rim, RED), hnd, GREEN)
    found_rim, found_handle = paint_masks(uv)
    assert iou(found_rim, rim) > 0.97
    assert iou(found_handle, hnd) > 0.97
    assert not (found_rim & found_handle).any()


def test_red_hue_wraps_through_zero():
    uv = dark_frame()
    uv[10:20, 10:20] = (230, 20, 60)  # hue ~ 175 (magenta side of red)
    uv[10:20, 40:50] = (230, 60, 20)  # hue ~ 5 (orange side of red)
    rim, _ = paint_masks(uv)
    assert rim[10:20, 10:20].all() and rim[10:20, 40:50].all()


def test_closing_joins_broken_weak_glow_that_raw_thresholds_split():
    rim = rim_band()
    rng = np.random.default_rng(1)
    # Uneven paint: most of the band glows at 35-100 %, and every 12th column is a 1-px gap.
    strength = rng.uniform(0.35, 1.0, SHAPE)
    uv = dark_frame().astype(np.float32)
    uv[rim] = np.array(RED, np.float32) * strength[rim, None]
    gaps = np.zeros(SHAPE, bool)
    gaps[:, ::12] = True
    uv[rim & gaps] = (6, 4, 14)
    uv = np.clip(uv, 0, 255).astype(np.uint8)

    raw, _ = paint_masks(uv, LabelThresholds(close_px=0, min_component_px=1))
    closed, _ = paint_masks(uv)
    count_raw = cv2.connectedComponents(raw.astype(np.uint8))[0] - 1
    count_closed = cv2.connectedComponents(closed.astype(np.uint8))[0] - 1
    assert count_raw > 4
    assert count_closed == 1
    assert iou(closed, rim) > iou(raw, rim)
    assert iou(closed, rim) > 0.9


def test_isolated_bright_specks_are_dropped():
    rng = np.random.default_rng(2)
    uv = paint(dark_frame(), rim_band(), RED)
    ys, xs = rng.integers(0, SHAPE[0], 30), rng.integers(0, SHAPE[1], 30)
    far = ~cv2.dilate(rim_band().astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    keep = far[ys, xs]
    uv[ys[keep], xs[keep]] = GREEN
    uv[(ys[keep] + 40) % SHAPE[0], xs[keep]] = RED
    rim, handle = paint_masks(uv)
    assert not handle.any()
    assert iou(rim, rim_band()) > 0.95


def test_glow_below_the_value_threshold_is_not_paint():
    t = DEFAULT_THRESHOLDS
    dim = 0.8 * t.min_value / max(RED)
    uv = paint(dark_frame(), rim_band(), RED, strength=dim)
    rim, _ = paint_masks(uv)
    assert not rim.any()


def test_dilation_grows_the_labels_by_half_its_kernel():
    uv = paint(dark_frame(noise=0), rim_band(), RED)
    plain, _ = paint_masks(uv)
    grown, _ = paint_masks(uv, LabelThresholds(dilate_px=5))
    assert (grown & plain).sum() == plain.sum()
    expected = cv2.dilate(plain.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    np.testing.assert_array_equal(grown, expected)


def test_labels_combine_bag_mask_and_paint():
    rim, hnd = rim_band(), handles()
    bag = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(bag, (80, 60), (55, 35), 0, 0, 360, 1, -1)
    bag = bag.astype(bool)
    uv = paint(paint(dark_frame(), rim, RED), hnd, GREEN)
    labels = labels_from_uv(uv, bag_mask=bag)
    assert labels.dtype == np.uint8 and labels.shape == SHAPE
    assert set(np.unique(labels)) == {int(c) for c in SegClass}
    assert np.all(labels[~bag & ~hnd] != SegClass.BAG)
    assert iou(labels == SegClass.HANDLE, hnd) > 0.97, "paint outside the bag mask still counts"
    assert iou(labels == SegClass.BAG, bag & ~rim) > 0.95
    no_bag = labels_from_uv(uv)
    assert SegClass.BAG not in np.unique(no_bag)


def test_bad_inputs_raise():
    uv = dark_frame()
    with pytest.raises(ValueError, match="does not match"):
        labels_from_uv(uv, bag_mask=np.zeros((10, 10), bool))
    with pytest.raises(ValueError, match="uint8"):
        labels_from_uv(uv.astype(np.float32))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        bag_mask_from_rgb(uv[..., 0])


TABLE = (70, 80, 92)


def table_frame(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.zeros((*SHAPE, 3), np.float32) + TABLE
    img += rng.normal(0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def printed_bag(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A whitish translucent bag with thin red print; returns (image, truth mask)."""
    truth = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(truth, (75, 62), (45, 32), 15, 0, 360, 1, -1)
    truth = truth.astype(bool)
    out = img.copy()
    out[truth] = (0.55 * np.array((235, 235, 240)) + 0.45 * out[truth]).astype(np.uint8)
    cv2.putText(out, "THANK", (50, 66), cv2.FONT_HERSHEY_PLAIN, 1.0, (190, 40, 45), 1)
    return out, truth


def test_bag_mask_separates_the_film_from_the_table_despite_the_print():
    rgb, truth = printed_bag(table_frame())
    assert iou(bag_mask_from_rgb(rgb, TABLE), truth) > 0.95
    assert iou(bag_mask_from_rgb(rgb), truth) > 0.95, "table colour from the frame"


def test_bag_mask_rejects_coloured_objects_unless_chroma_is_unbounded():
    rgb, truth = printed_bag(table_frame())
    cv2.rectangle(rgb, (130, 90), (150, 110), (40, 110, 220), -1)  # a blue bottle
    bottle = np.zeros(SHAPE, bool)
    bottle[90:111, 130:151] = True
    assert not bag_mask_from_rgb(rgb, TABLE)[bottle].any()
    assert bag_mask_from_rgb(rgb, TABLE, thresholds=LabelThresholds(max_chroma=None, bag_min_fraction=0))[bottle].all()


def test_estimate_table_colour_reads_the_border():
    rgb, _ = printed_bag(table_frame())
    est = estimate_table_colour(rgb)
    assert np.abs(np.array(est) - TABLE).max() <= 2


def test_remove_small_components():
    mask = np.zeros((20, 20), bool)
    mask[2:8, 2:8] = True  # 36 px
    mask[15, 15] = True  # 1 px
    out = remove_small_components(mask, 5)
    assert out[2:8, 2:8].all() and not out[15, 15]
    assert remove_small_components(np.zeros((5, 5), bool), 5).sum() == 0


def test_scaled_thresholds_keep_kernels_odd_and_areas_quadratic():
    t = LabelThresholds(close_px=3, dilate_px=0, min_component_px=6, bag_close_px=5, bag_min_component_px=40)
    s = t.scaled(4.0)
    assert s.close_px % 2 == 1 and 11 <= s.close_px <= 13
    assert s.dilate_px == 0
    assert s.min_component_px == 96 and s.bag_min_component_px == 640
    assert s.min_value == t.min_value and s.rim_hue == t.rim_hue


def test_bag_mask_ignores_the_floor_beyond_the_table_edge():
    """The overhead view shows a grey strip of floor past the table's edges: neutral like film, but not bag."""
    rgb, truth = printed_bag(table_frame())
    rgb[:, :5] = (72, 72, 73)
    rgb[-4:] = (72, 72, 73)
    truth[:, :5] = False
    truth[-4:] = False
    assert iou(bag_mask_from_rgb(rgb), truth) > 0.95


def test_bag_mask_finds_a_tinted_printed_film():
    """A pale blue film with dark blue stripes (the train2 bag) is bag, though far from neutral."""
    rgb = table_frame()
    truth = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(truth, (75, 62), (45, 32), 15, 0, 360, 1, -1)
    truth = truth.astype(bool)
    rgb[truth] = (0.85 * np.array((110, 165, 245)) + 0.15 * rgb[truth]).astype(np.uint8)
    for y in range(30, 95, 12):
        stripe = truth.copy()
        stripe[: y - 2] = stripe[y + 2 :] = False
        rgb[stripe] = (50, 75, 190)
    assert iou(bag_mask_from_rgb(rgb), truth) > 0.95


def test_bag_mask_drops_an_object_beside_the_bag():
    rgb, truth = printed_bag(table_frame())
    cv2.circle(rgb, (145, 100), 6, (235, 235, 235), -1)  # a white bottle cap, as pale as the film
    assert iou(bag_mask_from_rgb(rgb), truth) > 0.95
    assert bag_mask_from_rgb(rgb, thresholds=LabelThresholds(bag_min_fraction=0))[100, 145]
