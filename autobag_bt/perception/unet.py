"""A small U-Net for the four-class bag segmentation, its soft Dice loss, and its weights file.

The paper trains a U-Net (Ronneberger et al., 2015) on the UV-labelled frames
(Appendix, "Details of Perception Model"). The issue proposed
segmentation-models-pytorch's ``Unet`` and ``DiceLoss``; that library needs
torchvision, whose PyPI wheels do not import beside the pinned CPU build of torch
(``docs/perception.md`` quotes the error), so the network and the loss are written
here in plain torch. :class:`UNet` is the classic shape, narrower: ``depth`` levels of
two 3x3 convolutions with batch norm and ReLU, max-pooling down, transposed
convolutions up, skip connections by concatenation, ``width`` channels at the first
level doubling per level. :func:`soft_dice_loss` is smp's ``DiceLoss(mode="multiclass",
from_logits=True)``.

A model file (``model.pt``) is a dict that :func:`load_weights` reads back with
``torch.load(weights_only=True)``: ``{"format": 1, "arch": Architecture fields,
"state_dict": ...}``. :func:`predict` runs a network on one RGB frame of any size and
returns the class map of that size.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as nnf

from autobag_bt.perception.segmentation import SegClass

WEIGHTS_FORMAT = 1
"""Version of the ``model.pt`` layout; :func:`load_weights` refuses another."""
NUM_CLASSES = len(SegClass)


@dataclass(frozen=True)
class Architecture:
    """What a network is, enough to rebuild it before loading its weights.

    Attributes:
        width: Channels of the first level; each level below doubles them.
        depth: Down-sampling steps (levels below the first); frames are padded to a
            multiple of ``2 ** depth``.
        classes: Output classes (:class:`SegClass` order).
        input_size: ``(W, H)`` frame size the network was trained at; frames of
            another size are resized to it and the map resized back.
        mean: Per-channel RGB mean subtracted after scaling to ``[0, 1]``.
        std: Per-channel RGB standard deviation divided by after that.
    """

    width: int = 8
    depth: int = 4
    classes: int = NUM_CLASSES
    input_size: tuple[int, int] = (160, 120)
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.25, 0.25, 0.25)

    def __post_init__(self) -> None:
        if self.width < 1 or self.depth < 1 or self.classes < 2:
            raise ValueError(f"architecture out of range: width {self.width} >= 1, depth {self.depth} >= 1")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Architecture:
        """Inverse of :meth:`to_dict` (unknown keys refused by the constructor)."""
        d = dict(d)
        for k in ("input_size", "mean", "std"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class UNet(nn.Module):
    """U-Net: ``(B, 3, H, W)`` normalised frames to ``(B, classes, H, W)`` logits.

    ``H`` and ``W`` must be multiples of ``2 ** depth`` (:func:`predict` pads).

    Args:
        arch: Width, depth and classes.
    """

    def __init__(self, arch: Architecture) -> None:
        super().__init__()
        self.arch = arch
        widths = [arch.width * 2**i for i in range(arch.depth + 1)]
        self.down = nn.ModuleList([_block(3, widths[0])] + [_block(a, b) for a, b in itertools.pairwise(widths)])
        self.up = nn.ModuleList([nn.ConvTranspose2d(b, a, 2, stride=2) for a, b in itertools.pairwise(widths)])
        self.merge = nn.ModuleList([_block(2 * a, a) for a in widths[:-1]])
        self.head = nn.Conv2d(widths[0], arch.classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits of every class at every pixel."""
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else nnf.max_pool2d(x, 2))
            skips.append(x)
        x = skips.pop()
        for i in reversed(range(len(self.up))):
            x = self.merge[i](torch.cat([skips.pop(), self.up[i](x)], dim=1))
        return self.head(x)


def parameter_count(net: nn.Module) -> int:
    """Trainable parameters of ``net``."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad)


def soft_dice_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """Multi-class soft Dice loss from logits, as segmentation-models-pytorch's ``DiceLoss``.

    Softmax over the classes; per class, ``1 - 2 |P * Y| / (|P| + |Y|)`` summed over the
    batch and pixels (``Y`` one-hot); classes absent from ``target`` contribute 0; the
    mean over all classes (``mode="multiclass", from_logits=True, smooth=0``).

    Args:
        logits: ``(B, C, H, W)``.
        target: ``(B, H, W)`` class indices.
        eps: Floor of the denominator.

    Returns:
        The scalar loss, in ``[0, 1]``.
    """
    b, c = logits.shape[:2]
    prob = logits.log_softmax(dim=1).exp().view(b, c, -1)
    onehot = nnf.one_hot(target.view(b, -1).long(), c).permute(0, 2, 1).to(prob.dtype)
    inter = (prob * onehot).sum(dim=(0, 2))
    cardinality = (prob + onehot).sum(dim=(0, 2))
    dice = (2.0 * inter) / cardinality.clamp_min(eps)
    present = (onehot.sum(dim=(0, 2)) > 0).to(prob.dtype)
    return ((1.0 - dice) * present).mean()


def dice_ce_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Soft Dice plus mean pixel cross-entropy, the sum nnU-Net trains with.

    Dice weighs every class alike however few its pixels; cross-entropy gives each pixel
    its own gradient from the first step, which a thin class (the rim, one to three
    pixels wide at 160 x 120) gets little of from Dice alone while its soft overlap is
    near zero.

    Args:
        logits: ``(B, C, H, W)``.
        target: ``(B, H, W)`` class indices.
    """
    return soft_dice_loss(logits, target) + nnf.cross_entropy(logits, target.long())


LOSSES = {"dice": soft_dice_loss, "dice+ce": dice_ce_loss}
"""Training losses by name (``autobag-bt train --loss``); ``dice`` is the paper's."""
LOSS_NAMES = {"dice": "soft Dice (multiclass, softmax of logits)", "dice+ce": "soft Dice + pixel cross-entropy"}


def to_input(rgb: np.ndarray, arch: Architecture) -> torch.Tensor:
    """``(N, H, W, 3)`` or ``(H, W, 3)`` uint8 frames to normalised ``(N, 3, H, W)`` float tensors."""
    x = torch.from_numpy(np.ascontiguousarray(rgb))
    if x.ndim == 3:
        x = x[None]
    x = x.permute(0, 3, 1, 2).float().div_(255.0)
    mean = torch.tensor(arch.mean).view(1, 3, 1, 1)
    std = torch.tensor(arch.std).view(1, 3, 1, 1)
    return (x - mean) / std


def pad_to_multiple(x: torch.Tensor, multiple: int) -> tuple[torch.Tensor, tuple[int, int]]:
    """Replicate-pad ``(N, C, H, W)`` at the bottom and right to multiples; return it and the original ``(H, W)``."""
    h, w = x.shape[-2:]
    ph, pw = (-h) % multiple, (-w) % multiple
    if ph or pw:
        x = nnf.pad(x, (0, pw, 0, ph), mode="replicate")
    return x, (h, w)


def predict(net: UNet, rgb: np.ndarray, logit_bias: dict[int, float] | None = None) -> np.ndarray:
    """The ``(H, W)`` uint8 class map of one ``(H, W, 3)`` uint8 frame.

    A frame of another size than ``net.arch.input_size`` is resized to it (area
    interpolation) and the map resized back (nearest); the frame is padded to a
    multiple of ``2 ** depth`` and the map cropped. ``net`` must be in eval mode.
    ``logit_bias`` adds a constant to classes' logits before the arg-max (a threshold
    shift, for measuring; the plugin passes none).
    """
    arch = net.arch
    h, w = rgb.shape[:2]
    size = tuple(arch.input_size)
    frame = rgb if (w, h) == size else cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    x, (fh, fw) = pad_to_multiple(to_input(frame, arch), 2**arch.depth)
    with torch.inference_mode():
        logits = net(x)[0, :, :fh, :fw]
        for c, b in (logit_bias or {}).items():
            logits[c] += b
        labels = logits.argmax(dim=0).to(torch.uint8).numpy()
    if labels.shape != (h, w):
        labels = cv2.resize(labels, (w, h), interpolation=cv2.INTER_NEAREST)
    return labels


def save_weights(path: Path, net: UNet) -> None:
    """Write ``net`` (architecture and weights) to ``path`` atomically (``<path>.tmp``, then ``os.replace``)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": WEIGHTS_FORMAT, "arch": net.arch.to_dict(), "state_dict": net.state_dict()}, tmp)
    os.replace(tmp, path)


def load_weights(path: Path) -> UNet:
    """The network in ``path`` (written by :func:`save_weights`), in eval mode.

    Raises:
        ValueError: If the file is not a model file of this format (says which and why).
    """
    try:
        blob = torch.load(Path(path), map_location="cpu", weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
            got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
            raise ValueError(f"format {got!r}, this version reads {WEIGHTS_FORMAT}")
        net = UNet(Architecture.from_dict(blob["arch"]))
        net.load_state_dict(blob["state_dict"])
    except FileNotFoundError:
        raise
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        raise ValueError(f"{path}: not a U-Net model file: {e}") from e
    return net.eval()


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file (identifies the weights a run used)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
