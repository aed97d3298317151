"""The U-Net, its soft Dice loss and its weights file (no dataset, no training loop)."""

import numpy as np
import pytest
import torch

from autobag_bt.perception.segmentation import SegClass
from autobag_bt.perception.unet import (
    LOSSES,
    Architecture,
    UNet,
    dice_ce_loss,
    load_weights,
    parameter_count,
    predict,
    save_weights,
    soft_dice_loss,
)


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread: the test machines' cores are shared, and more threads only contend."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.mark.parametrize("depth", [1, 3, 4])
def test_the_net_maps_frames_to_logits_of_every_class_at_every_pixel(depth):
    net = UNet(Architecture(width=4, depth=depth))
    x = torch.zeros(2, 3, 48, 64)
    assert net(x).shape == (2, len(SegClass), 48, 64)


@pytest.mark.parametrize("shape", [(120, 160), (121, 163), (47, 33), (7, 5)])
def test_predict_returns_a_class_map_of_the_frame_size_whatever_it_is(shape):
    net = UNet(Architecture(width=4, depth=4, input_size=(160, 120))).eval()
    rgb = np.random.default_rng(0).integers(0, 255, (*shape, 3), dtype=np.uint8)
    labels = predict(net, rgb)
    assert labels.shape == shape and labels.dtype == np.uint8
    assert set(np.unique(labels)) <= {int(c) for c in SegClass}


def test_predict_at_the_input_size_pads_instead_of_resizing():
    net = UNet(Architecture(width=4, depth=4, input_size=(33, 47))).eval()  # not a multiple of 16
    rgb = np.random.default_rng(1).integers(0, 255, (47, 33, 3), dtype=np.uint8)
    assert predict(net, rgb).shape == (47, 33)


def test_width_and_depth_set_the_size_of_the_net():
    small, wide, deep = (parameter_count(UNet(Architecture(width=w, depth=d))) for w, d in [(4, 3), (8, 3), (4, 4)])
    assert small < wide and small < deep


def _onehot_logits(target: torch.Tensor, scale: float = 50.0) -> torch.Tensor:
    return torch.nn.functional.one_hot(target, len(SegClass)).permute(0, 3, 1, 2).float() * scale


def test_dice_loss_is_zero_for_perfect_logits_and_near_one_for_wrong_ones():
    target = torch.randint(0, len(SegClass), (2, 16, 16), generator=torch.Generator().manual_seed(0))
    assert soft_dice_loss(_onehot_logits(target), target).item() == pytest.approx(0.0, abs=1e-6)
    wrong = (target + 1) % len(SegClass)
    assert soft_dice_loss(_onehot_logits(wrong), target).item() == pytest.approx(1.0, abs=1e-6)


def test_dice_loss_ignores_classes_absent_from_the_target_as_smp_does():
    target = torch.zeros(1, 8, 8, dtype=torch.long)  # background only
    target[0, :4] = int(SegClass.BAG)
    perfect = soft_dice_loss(_onehot_logits(target), target).item()
    assert perfect == pytest.approx(0.0, abs=1e-6)  # rim and handle absent: no loss for them
    # two of four classes present, each fully wrong: (1 + 1 + 0 + 0) / 4
    swapped = torch.where(target == 0, int(SegClass.BAG), 0)
    assert soft_dice_loss(_onehot_logits(swapped), target).item() == pytest.approx(0.5, abs=1e-6)


def test_dice_loss_falls_under_a_few_optimisation_steps_on_a_toy():
    torch.manual_seed(0)
    target = torch.zeros(2, 16, 16, dtype=torch.long)
    target[:, 4:12, 4:12] = int(SegClass.BAG)
    target[:, 7:9, 7:9] = int(SegClass.RIM)
    x = torch.nn.functional.one_hot(target, 4).permute(0, 3, 1, 2).float() + 0.1 * torch.randn(2, 4, 16, 16)
    net = torch.nn.Conv2d(4, 4, 1)
    opt = torch.optim.Adam(net.parameters(), lr=0.05)
    losses = []
    for _ in range(30):
        loss = soft_dice_loss(net(x), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


def test_predict_shifts_a_class_by_its_logit_bias_and_without_one_is_the_plain_arg_max():
    torch.manual_seed(0)
    net = UNet(Architecture(width=4, depth=2, input_size=(32, 24))).eval()
    rgb = np.random.default_rng(0).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    assert np.array_equal(predict(net, rgb, None), predict(net, rgb))
    assert np.array_equal(predict(net, rgb, {}), predict(net, rgb))
    assert (predict(net, rgb, {int(SegClass.RIM): 1e6}) == int(SegClass.RIM)).all()
    lowered = predict(net, rgb, {int(SegClass.BACKGROUND): -1e6})
    assert not (lowered == int(SegClass.BACKGROUND)).any()


def test_dice_ce_loss_adds_the_pixel_cross_entropy_to_the_dice():
    g = torch.Generator().manual_seed(1)
    target = torch.randint(0, len(SegClass), (2, 8, 8), generator=g)
    logits = torch.randn(2, len(SegClass), 8, 8, generator=g)
    ce = torch.nn.functional.cross_entropy(logits, target)
    assert dice_ce_loss(logits, target).item() == pytest.approx((soft_dice_loss(logits, target) + ce).item())
    assert dice_ce_loss(_onehot_logits(target), target).item() == pytest.approx(0.0, abs=1e-5)
    assert set(LOSSES) == {"dice", "dice+ce"} and LOSSES["dice"] is soft_dice_loss


def test_weights_round_trip_with_their_architecture(tmp_path):
    torch.manual_seed(0)
    net = UNet(Architecture(width=4, depth=2, input_size=(64, 48))).eval()
    save_weights(tmp_path / "model.pt", net)
    back = load_weights(tmp_path / "model.pt")
    assert back.arch == net.arch and not back.training
    rgb = np.random.default_rng(2).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    assert (predict(back, rgb) == predict(net, rgb)).all()
    assert not list(tmp_path.glob("*.tmp"))


def test_a_file_that_is_not_a_model_is_refused_in_words(tmp_path):
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"model\.pt: not a U-Net model file"):
        load_weights(bad)
    torch.save({"format": 99}, bad)
    with pytest.raises(ValueError, match="format 99, this version reads 1"):
        load_weights(bad)
