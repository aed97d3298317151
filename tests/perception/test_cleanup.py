"""Stray rim regions: dropped from the class map before the tree measures its opening."""

import json

import numpy as np
import pytest
import torch

from autobag_bt.params import PAPER
from autobag_bt.perception.cleanup import drop_stray_rim
from autobag_bt.perception.learned import UNetPerception
from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.perception.unet import Architecture, UNet, save_weights
from autobag_bt.robot.backend import BagCalibration

BAG, RIM = int(SegClass.BAG), int(SegClass.RIM)


def _bag_with_ring_and_speck() -> np.ndarray:
    """A 100 x 80 bag with a rim ring in the middle and a 2 x 2 rim speck in its corner."""
    labels = np.zeros((120, 160), np.uint8)
    labels[20:100, 30:130] = BAG
    yy, xx = np.mgrid[:120, :160]
    r = np.hypot(yy - 60, xx - 80)
    labels[(r >= 14) & (r < 16)] = RIM
    labels[22:24, 32:34] = RIM  # the speck, at the bag's outer edge
    return labels


def test_a_speck_of_rim_at_the_edge_is_relabelled_bag_and_the_ring_kept():
    labels = _bag_with_ring_and_speck()
    out = drop_stray_rim(labels, 0.2)
    assert out[22:24, 32:34].tolist() == [[BAG, BAG], [BAG, BAG]]
    ring = labels == RIM
    ring[22:24, 32:34] = False
    assert (out[ring] == RIM).all()
    assert np.count_nonzero(out == RIM) == np.count_nonzero(labels == RIM) - 4
    assert (labels[22:24, 32:34] == RIM).all()  # the input is left alone


def test_the_speck_no_longer_opens_the_hull():
    labels = _bag_with_ring_and_speck()
    cal = BagCalibration(max_area_px=8000, max_rim_hull_px=2000)
    raw = compute_metrics(Segmentation(labels, 0), cal, PAPER.plausibility)
    clean = compute_metrics(Segmentation(drop_stray_rim(labels, 0.2), 0), cal, PAPER.plausibility)
    assert clean.hull_area_ratio == pytest.approx(np.pi * 15.5**2 / 2000, rel=0.1)  # the ring's own hull
    assert raw.hull_area_ratio > 1.5 * clean.hull_area_ratio and raw.elongation > clean.elongation


def test_arcs_of_similar_size_are_all_kept():
    labels = _bag_with_ring_and_speck()
    labels[22:24, 32:34] = BAG
    labels[:, 79:82] = np.where(labels[:, 79:82] == RIM, BAG, labels[:, 79:82])  # a handle cuts the ring in two
    assert np.array_equal(drop_stray_rim(labels, 0.2), labels)


def test_zero_is_off_and_a_fraction_outside_zero_to_one_is_refused():
    labels = _bag_with_ring_and_speck()
    assert drop_stray_rim(labels, 0.0) is labels
    with pytest.raises(ValueError, match=r"min_rim_region 1.5 is out of range; valid: a fraction in \[0, 1\]"):
        drop_stray_rim(labels, 1.5)


@pytest.fixture
def model_dir(tmp_path):
    before = torch.get_num_threads()
    torch.manual_seed(0)
    out = tmp_path / "model"
    out.mkdir()
    save_weights(out / "model.pt", UNet(Architecture(width=4, depth=2, input_size=(64, 48))))
    yield out
    torch.set_num_threads(before)


def test_the_plugin_takes_the_fraction_from_its_option_else_the_card(model_dir, monkeypatch):
    assert UNetPerception(model_dir).min_rim_region == 0.0  # no card: off
    (model_dir / "model.json").write_text(json.dumps({"inference": {"min_rim_region": 0.25}}))
    assert UNetPerception(model_dir).describe()["min_rim_region"] == 0.25
    model = UNetPerception(model_dir, min_rim_region="0.1")
    assert model.min_rim_region == 0.1
    seen = []
    monkeypatch.setattr("autobag_bt.perception.learned.drop_stray_rim", lambda m, f: seen.append(f) or m)
    model.predict(np.zeros((48, 64, 3), np.uint8))
    assert seen == [0.1]


@pytest.mark.parametrize("bad", ["x", "-0.1", "2"])
def test_the_plugin_refuses_a_bad_fraction(model_dir, bad):
    with pytest.raises(ValueError, match=rf"min_rim_region '{bad}' is out of range; valid: a fraction in \[0, 1\]"):
        UNetPerception(model_dir, min_rim_region=bad)
