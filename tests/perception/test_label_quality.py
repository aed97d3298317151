"""Confusion matrix, IoU, precision and recall of class maps (autobag_bt.perception.label_quality)."""

import json

import numpy as np
import pytest

from autobag_bt.perception.label_quality import ConfusionMatrix, LabelQuality
from autobag_bt.perception.segmentation import SegClass


def test_counts_rows_truth_columns_prediction():
    cm = ConfusionMatrix(3)
    cm.add(np.array([[0, 1], [2, 2]]), np.array([[0, 1], [1, 2]]))
    assert cm.matrix.tolist() == [[1, 0, 0], [0, 1, 1], [0, 0, 1]]
    assert cm.images == 1


def test_iou_precision_recall_by_hand():
    cm = ConfusionMatrix(2)
    truth = np.array([1, 1, 1, 1, 0, 0, 0, 0])
    pred = np.array([1, 1, 1, 0, 1, 0, 0, 0])
    cm.add(pred, truth)
    # class 1: TP 3, FP 1, FN 1
    assert cm.iou()[1] == pytest.approx(3 / 5)
    assert cm.precision()[1] == pytest.approx(3 / 4)
    assert cm.recall()[1] == pytest.approx(3 / 4)
    assert cm.iou()[0] == pytest.approx(3 / 5)


def test_iou_pools_pixels_over_the_set_not_a_mean_of_images():
    cm = ConfusionMatrix(2)
    big = np.zeros(100, int)
    big[:90] = 1
    cm.add(big, big)  # IoU 1 on 90 px
    small_t, small_p = np.zeros(100, int), np.zeros(100, int)
    small_t[:10] = 1  # IoU 0 on 10 px
    cm.add(small_p, small_t)
    assert cm.iou()[1] == pytest.approx(90 / 100)  # a mean of images would say 0.5


def test_absent_class_has_no_score_and_mean_skips_it():
    cm = ConfusionMatrix(3)
    cm.add(np.zeros((4, 4), int), np.zeros((4, 4), int))
    assert cm.iou()[0] == 1.0
    assert np.isnan(cm.iou()[2])
    assert cm.mean_iou() == 1.0
    assert np.isnan(cm.mean_iou([1, 2]))
    assert cm.to_dict()["iou"]["2"] is None


def test_mask_limits_the_counted_pixels():
    cm = ConfusionMatrix(2)
    mask = np.array([True, False])
    cm.add(np.array([1, 0]), np.array([1, 1]), mask=mask)
    assert cm.matrix.sum() == 1 and cm.iou()[1] == 1.0


def test_merge_equals_adding_everything_to_one():
    rng = np.random.default_rng(0)
    maps = [(rng.integers(0, 4, (6, 8)), rng.integers(0, 4, (6, 8))) for _ in range(4)]
    whole, a, b = ConfusionMatrix(4), ConfusionMatrix(4), ConfusionMatrix(4)
    for i, (p, t) in enumerate(maps):
        whole.add(p, t)
        (a if i % 2 else b).add(p, t)
    assert a.merge(b).matrix.tolist() == whole.matrix.tolist() and a.images == 4
    with pytest.raises(ValueError, match="merge"):
        a.merge(ConfusionMatrix(3))


@pytest.mark.parametrize(
    ("pred", "truth", "message"),
    [
        (np.zeros((2, 2), int), np.zeros((2, 3), int), "shape"),
        (np.full((2, 2), 4), np.zeros((2, 2), int), "prediction holds class 4; valid: 0-3"),
        (np.zeros((2, 2), int), np.full((2, 2), -1), "truth holds class -1; valid: 0-3"),
    ],
)
def test_bad_maps_raise_with_the_valid_range(pred, truth, message):
    with pytest.raises(ValueError, match=message):
        ConfusionMatrix(4).add(pred, truth)


def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="n_classes"):
        ConfusionMatrix(0)
    with pytest.raises(ValueError, match="names"):
        ConfusionMatrix(2, names=["a"])


def test_label_quality_reports_overall_groups_and_target_as_json():
    q = LabelQuality(target=0.9)
    truth = np.zeros((10, 10), np.uint8)
    truth[2:8, 2:8] = SegClass.BAG
    truth[2, 2:8] = SegClass.RIM
    truth[7, 3:5] = SegClass.HANDLE
    q.add(truth, truth, group="train1")
    worse = truth.copy()
    worse[2, 2:5] = SegClass.BAG  # half the rim missed
    q.add(worse, truth, group="train2")
    report = json.loads(json.dumps(q.report()))
    assert report["images"] == 2
    assert report["iou"]["rim"] == pytest.approx(9 / 12)
    assert report["groups"]["train1"]["iou"]["rim"] == 1.0
    assert report["groups"]["train2"]["recall"]["rim"] == pytest.approx(0.5)
    assert report["meets_target"] is False
    assert set(report["iou"]) == {"background", "bag", "rim", "handle"}
