"""Training the perception U-Net on a collected dataset (``autobag-bt train``).

The paper's recipe (Appendix, "Details of Perception Model";
:class:`~autobag_bt.params.PerceptionTrainingParams`): soft Dice loss, batch 8, Adam at
lr 5e-4 with weight decay 1e-6, 80/20 split by bag state
(:func:`~autobag_bt.perception.dataset.split`). The target is the UV label map, never
the simulator's ground truth.

A model directory holds::

    MODEL_DIR/
      checkpoint.pt       the last finished epoch: weights, optimiser, random state,
                          history (what --resume continues from)
      model.pt            the best epoch's network, by validation rim + handle mean IoU,
                          or with --select decisions by how the tree's opening questions
                          fare on it (:mod:`~autobag_bt.perception.decisions`)
      model.json          what model.pt is: architecture, classes, input size,
                          normalisation, training data (path, size, hash), settings,
                          per-class validation IoU, training time, history
      learning_curve.png  loss, per-class validation IoU and (where the data records its
                          bags' normalisers) the decisions' balanced agreement by epoch
      predictions.png     validation frames: RGB | UV label | prediction

Every file is written as ``<name>.tmp`` and moved into place with ``os.replace``, so a
killed run leaves each file whole, old or new. ``--resume`` continues from
``checkpoint.pt`` with the weights, optimiser state and random generator of that epoch:
with the same thread count, the result is the one an uninterrupted run gives.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import cv2
import numpy as np
import torch
from tqdm import tqdm

from autobag_bt.params import PAPER
from autobag_bt.perception.dataset import HELD_OUT_BAGS, Dataset, DatasetError, Entry, split
from autobag_bt.perception.decisions import DecisionTally
from autobag_bt.perception.evaluate import CLASS_NAMES, IouReport, confusion
from autobag_bt.perception.figures import learning_curve, prediction_grid
from autobag_bt.perception.learned import CARD, WEIGHTS, ModelNotFoundError, weights_path
from autobag_bt.perception.segmentation import SegClass
from autobag_bt.perception.unet import (
    LOSS_NAMES,
    LOSSES,
    Architecture,
    UNet,
    load_weights,
    pad_to_multiple,
    parameter_count,
    predict,
    save_weights,
    sha256,
)
from autobag_bt.robot.backend import BagCalibration

CHECKPOINT = "checkpoint.pt"
CURVE = "learning_curve.png"
PREDICTIONS = "predictions.png"
CHECKPOINT_FORMAT = 1
OUTPUTS = (CHECKPOINT, WEIGHTS, CARD, CURVE, PREDICTIONS)
"""The files a training run writes in its model directory."""
"""The bag no model trains on: the unseen bag of the perception and trial benchmarks."""
_SETTINGS = (
    "seed",
    "width",
    "depth",
    "batch_size",
    "lr",
    "weight_decay",
    "val_fraction",
    "augment",
    "loss",
    "select",
    "input_size",
)
"""Settings a resumed run takes from its checkpoint (giving another value is refused)."""
SELECTIONS = {
    "iou": "validation rim + handle mean IoU against the UV labels",
    "decisions": "balanced agreement of the tree's opening questions on validation, against the UV labels",
}
"""How the kept epoch (``model.pt``) is chosen: ``--select`` values and what each means."""


INPUT_SIZE_RANGE = ((16, 1280), (16, 960))
"""Least and most ``(W, H)`` of :attr:`TrainConfig.input_size`: ``((W_min, W_max), (H_min, H_max))``."""


class TrainingError(ValueError):
    """A training run that cannot start as asked (says which input and why)."""


@dataclass(frozen=True)
class TrainConfig:
    """What to train. ``None`` settings take the paper's value, or on ``resume`` the checkpoint's.

    Attributes:
        data: Dataset directory (``autobag-bt collect``).
        out: Model directory, new or empty unless ``resume``.
        epochs: Epochs in all (a resumed run counts the finished ones), >= 1.
        seed: Seed of the initial weights, the shuffling and the augmentation.
        width: U-Net channels at full resolution.
        depth: U-Net down-sampling levels.
        batch_size: Frames a batch.
        lr: Adam's learning rate.
        weight_decay: Adam's weight decay.
        val_fraction: Share of bag states held out for validation.
        augment: Random flips and brightness/contrast jitter of the training frames.
        loss: Training loss, a key of :data:`~autobag_bt.perception.unet.LOSSES`
            (``dice``, the paper's, or ``dice+ce``).
        select: How the kept epoch is chosen, a key of :data:`SELECTIONS`: ``iou``
            (default) or ``decisions`` (needs every validation sample to record its bag's
            normalisers, as ``collect`` writes them).
        input_size: ``(W, H)`` frame size the network is trained at, each side
            :data:`INPUT_SIZE_RANGE`; frames of another size are resized to it (RGB by
            area, labels to the nearest pixel). ``None``: the dataset's most common frame size.
        init: A model (directory or ``model.pt``) whose weights training starts from
            (fine-tuning) instead of random ones; its width and depth are taken (given
            ones must agree) and its input size may differ. Not with ``resume``.
        threads: Torch CPU threads; 0: every core.
        resume: Continue from ``out/checkpoint.pt``.
    """

    data: Path
    out: Path
    epochs: int | None = None
    seed: int | None = None
    width: int | None = None
    depth: int | None = None
    batch_size: int | None = None
    lr: float | None = None
    weight_decay: float | None = None
    val_fraction: float | None = None
    augment: bool | None = None
    loss: str | None = None
    select: str | None = None
    input_size: tuple[int, int] | None = None
    init: Path | None = None
    threads: int = 0
    resume: bool = False


def _defaults() -> dict[str, Any]:
    p, arch = PAPER.perception_training, Architecture()
    return {
        "seed": 0,
        "width": arch.width,
        "depth": arch.depth,
        "batch_size": p.batch_size,
        "lr": p.lr,
        "weight_decay": p.weight_decay,
        "val_fraction": p.val_fraction,
        "augment": True,
        "loss": "dice",
        "select": "iou",
        "input_size": None,
    }


def entries_hash(entries: Sequence[Entry]) -> str:
    """SHA-256 of the manifest lines of ``entries``, sorted: identifies a dataset's content."""
    h = hashlib.sha256()
    for line in sorted(e.to_json() for e in entries):
        h.update(line.encode() + b"\n")
    return h.hexdigest()


@dataclass
class Plan:
    """A checked training run: its settings, data and where it starts."""

    settings: dict[str, Any]
    epochs: int
    data: Dataset
    train: list[Entry]
    val: list[Entry]
    input_size: tuple[int, int]
    data_hash: str
    checkpoint: dict[str, Any] | None
    val_calibrations: list[BagCalibration] | None
    """Each validation sample's bag normalisers at ``input_size``; ``None`` if a sample records none."""
    init: UNet | None = None
    """The network whose weights training starts from (``TrainConfig.init``; ``settings["init"]`` records
    its weights file and their SHA-256); ``None``: random weights."""


def _load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a damaged file
        raise TrainingError(f"{path}: cannot be read as a checkpoint: {e}") from e
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise TrainingError(f"{path}: not a checkpoint of this version (format {CHECKPOINT_FORMAT})")
    return ck


def check(cfg: TrainConfig) -> Plan:
    """Check everything about a training run before anything slow runs or is written.

    Raises:
        TrainingError: The first problem: no or an empty dataset, no validation or no
            training states, a setting out of range, a model directory that holds a run
            (without ``resume``) or no checkpoint (with it), a checkpoint whose data or
            settings differ from those given.
    """
    try:
        data = Dataset(Path(cfg.data))
    except DatasetError as e:
        raise TrainingError(str(e)) from e
    if not len(data):
        raise TrainingError(f"{cfg.data}: the dataset has no complete sample")
    held_out = sorted(set(data.bags()) & HELD_OUT_BAGS)
    if held_out:
        raise TrainingError(
            f"{cfg.data}: holds samples of the held-out bag '{held_out[0]}', which is for eval-perception only"
        )
    if data.info.get("collection", {}).get("purpose") == "evaluation":
        raise TrainingError(
            f"{cfg.data}: was collected as an evaluation set (collect --evaluation), which is for eval-perception only"
        )
    out = Path(cfg.out)
    if out.exists() and not out.is_dir():
        raise TrainingError(f"--out {out}: exists and is not a directory")
    checkpoint = None
    given = {k: getattr(cfg, k) for k in _SETTINGS if getattr(cfg, k) is not None}
    init, init_record = None, None
    if cfg.init is not None:
        if cfg.resume:
            raise TrainingError("--init and --resume: give one (a resumed run continues from its checkpoint's weights)")
        try:
            init_weights = weights_path(cfg.init)
            init = load_weights(init_weights)
        except (ModelNotFoundError, ValueError) as e:
            raise TrainingError(f"--init: {e}") from e
        for key in ("width", "depth"):
            have = getattr(init.arch, key)
            if given.setdefault(key, have) != have:
                raise TrainingError(
                    f"--{key} {given[key]!r}: the --init model has {key} {have}; leave it out or match it"
                )
        init_record = {"weights": str(init_weights.resolve()), "sha256": sha256(init_weights)}
    if "input_size" in given:
        given["input_size"] = _checked_size(given["input_size"])
    settings = {**_defaults(), **given}
    if cfg.resume:
        if not (out / CHECKPOINT).is_file():
            raise TrainingError(f"--resume: {out} has no {CHECKPOINT} to continue from")
        checkpoint = _load_checkpoint(out / CHECKPOINT)
        saved = {**_defaults(), **checkpoint["settings"]}
        clash = [f"--{k.replace('_', '-')} {v!r} (checkpoint: {saved[k]!r})" for k, v in given.items() if saved[k] != v]
        if clash:
            raise TrainingError(f"--resume: the checkpoint was trained with other settings: {', '.join(clash)}")
        settings = dict(saved)
    elif out.is_dir() and any((out / f).exists() for f in OUTPUTS):
        raise TrainingError(f"--out {out}: holds a training run; pass --resume to continue it, or use a new directory")
    epochs = PAPER.perception_training.epochs if cfg.epochs is None else cfg.epochs
    if isinstance(epochs, bool) or not isinstance(epochs, int) or epochs < 1:
        raise TrainingError(f"--epochs {epochs!r} is out of range; valid: an integer >= 1")
    for key, least in (("width", 1), ("depth", 1), ("batch_size", 1), ("seed", 0)):
        v = settings[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            raise TrainingError(f"--{key.replace('_', '-')} {v!r} is out of range; valid: an integer >= {least}")
    for key in ("lr", "weight_decay"):
        if not (math.isfinite(settings[key]) and settings[key] >= (key == "weight_decay") * 0.0):
            raise TrainingError(f"--{key.replace('_', '-')} {settings[key]!r} is out of range; valid: a number >= 0")
    if not settings["lr"] > 0:
        raise TrainingError(f"--lr {settings['lr']!r} is out of range; valid: a number > 0")
    if not 0 < settings["val_fraction"] < 1:
        raise TrainingError(f"val_fraction {settings['val_fraction']!r} is out of range; valid: 0 < f < 1")
    if settings["loss"] not in LOSSES:
        raise TrainingError(f"--loss {settings['loss']!r} is not a loss; valid: {', '.join(LOSSES)}")
    if settings["select"] not in SELECTIONS:
        raise TrainingError(f"--select {settings['select']!r} is not a selection; valid: {', '.join(SELECTIONS)}")
    if cfg.threads < 0:
        raise TrainingError(f"--threads {cfg.threads} is out of range; valid: an integer >= 0 (0: every core)")
    train, val = split(data.entries, settings["val_fraction"])
    states = {e.state for e in data.entries}
    if not val or not train:
        side = "validation" if not val else "training"
        raise TrainingError(
            f"{cfg.data}: no {side} samples: its {len(states)} bag states all fall on one side of the "
            f"{1 - settings['val_fraction']:.0%}/{settings['val_fraction']:.0%} split by state; collect more states"
        )
    data_hash = entries_hash(data.entries)
    if checkpoint is not None and checkpoint["data"]["hash"] != data_hash:
        raise TrainingError(
            f"--resume: {cfg.data} is not the data the checkpoint was trained on "
            f"({len(data)} samples now, {checkpoint['data']['samples']} then)"
        )
    if checkpoint is not None and checkpoint["epoch"] > epochs:
        raise TrainingError(f"--epochs {epochs}: the checkpoint has already trained {checkpoint['epoch']} epochs")
    sizes = [tuple(e.size) for e in data.entries]
    if not cfg.resume:  # a resumed run keeps its checkpoint's record
        settings["init"] = init_record
    if settings["input_size"] is None:
        settings["input_size"] = list(max(set(sizes), key=sizes.count))
    input_size = (int(settings["input_size"][0]), int(settings["input_size"][1]))
    try:
        data.calibrations()
    except DatasetError as e:
        raise TrainingError(str(e)) from e
    recorded = [(e, e.calibration) for e in val]
    unrecorded = sorted({e.bag for e, cal in recorded if cal is None})
    if unrecorded and settings["select"] == "decisions":
        raise TrainingError(
            f"--select decisions: {cfg.data}: validation samples of bag {unrecorded[0]!r} record no calibration "
            "(collected before collect wrote it); collect again, or use --select iou"
        )
    cals = None if unrecorded else [_scaled(cal, e.size, input_size) for e, cal in recorded if cal is not None]
    return Plan(settings, epochs, data, train, val, input_size, data_hash, checkpoint, cals, init)


def _checked_size(size: Any) -> list[int]:
    """``size`` as ``[W, H]`` if it is two whole numbers within :data:`INPUT_SIZE_RANGE`."""
    (w_lo, w_hi), (h_lo, h_hi) = INPUT_SIZE_RANGE
    try:
        w, h = size
        whole = all(isinstance(v, int) and not isinstance(v, bool) for v in (w, h))
        ok = whole and w_lo <= w <= w_hi and h_lo <= h <= h_hi
    except (TypeError, ValueError):
        ok = False
    if not ok:
        shown = "x".join(map(str, size)) if isinstance(size, (tuple, list)) else repr(size)
        raise TrainingError(f"--input-size {shown} is out of range; valid: WxH with W {w_lo}-{w_hi}, H {h_lo}-{h_hi}")
    return [int(w), int(h)]


def _scaled(cal: BagCalibration, size: tuple[int, int], to: tuple[int, int]) -> BagCalibration:
    """A calibration in pixels of ``size`` frames, in pixels of frames resized to ``to``."""
    k = (to[0] * to[1]) / (size[0] * size[1])
    return BagCalibration(cal.max_area_px * k, cal.max_rim_hull_px * k)


def _load_arrays(data: Dataset, entries: Sequence[Entry], size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """RGB frames ``(N, H, W, 3)`` and UV label maps ``(N, H, W)`` of ``entries``, resized to ``size``."""
    rgb, labels = [], []
    for e in entries:
        s = data.load(e)
        if (s.rgb.shape[1], s.rgb.shape[0]) != size:
            s.rgb = cv2.resize(s.rgb, size, interpolation=cv2.INTER_AREA)
            s.labels = cv2.resize(s.labels, size, interpolation=cv2.INTER_NEAREST)
        rgb.append(s.rgb)
        labels.append(s.labels)
    return np.stack(rgb), np.stack(labels)


def _augment(x: torch.Tensor, y: torch.Tensor, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Random horizontal and vertical flips, contrast in [0.8, 1.2] and brightness in [-0.1, 0.1] (x in [0, 1])."""
    n = x.shape[0]
    flips = torch.rand(n, 2, generator=g) < 0.5
    for i in range(n):
        dims = [d for d, f in zip((-1, -2), flips[i].tolist(), strict=True) if f]
        if dims:
            x[i], y[i] = x[i].flip(dims), y[i].flip(dims)
    contrast = 0.8 + 0.4 * torch.rand(n, 1, 1, 1, generator=g)
    bright = 0.2 * torch.rand(n, 1, 1, 1, generator=g) - 0.1
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    return ((x - mean) * contrast + mean + bright).clamp_(0, 1), y


def _normalise(x: torch.Tensor, arch: Architecture) -> torch.Tensor:
    return (x - torch.tensor(arch.mean).view(1, 3, 1, 1)) / torch.tensor(arch.std).view(1, 3, 1, 1)


def to_batch(rgb: np.ndarray, labels: np.ndarray, idx: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Frames ``idx`` of ``rgb`` as ``(B, 3, H, W)`` floats in ``[0, 1]`` and their labels as ``(B, H, W)`` longs."""
    x = torch.from_numpy(rgb[idx]).permute(0, 3, 1, 2).float().div_(255.0)
    return x, torch.from_numpy(labels[idx]).long()


def padded_logits(net: UNet, x: torch.Tensor) -> torch.Tensor:
    """Logits of ``(B, 3, H, W)`` frames in ``[0, 1]``: normalised, padded for the net, cropped back to ``H x W``."""
    xp, (h, w) = pad_to_multiple(_normalise(x, net.arch), 2**net.arch.depth)
    return net(xp)[..., :h, :w]


def _validate(
    net: UNet,
    rgb: np.ndarray,
    labels: np.ndarray,
    batch: int,
    loss_fn: Callable[..., torch.Tensor],
    calibrations: Sequence[BagCalibration] | None = None,
) -> tuple[float, IouReport, DecisionTally | None]:
    """Validation loss, IoU report and, given each frame's calibration, the decisions' tally against the labels."""
    net.eval()
    cm = np.zeros((len(SegClass),) * 2, np.int64)
    tally = DecisionTally() if calibrations is not None else None
    losses = []
    with torch.inference_mode():
        for i in range(0, len(rgb), batch):
            x, y = to_batch(rgb, labels, range(i, min(i + batch, len(rgb))))
            logits = padded_logits(net, x)
            losses.append(float(loss_fn(logits, y)) * len(x))
            pred = logits.argmax(dim=1).numpy().astype(np.uint8)
            cm += confusion(pred, y.numpy())
            if tally is not None and calibrations is not None:
                for j, p in enumerate(pred):
                    tally.add(p, labels[i + j], calibrations[i + j])
    return sum(losses) / len(rgb), IouReport.from_confusion(cm, len(rgb)), tally


def _atomic_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _atomic_json(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def _card(plan: Plan, arch: Architecture, net_params: int, state: dict[str, Any], out: Path, threads: int) -> dict:
    best = state["history"][state["best_epoch"] - 1]
    return {
        "format": 1,
        "architecture": {"name": "UNet", "params": net_params, **arch.to_dict()},
        "classes": list(CLASS_NAMES),
        "input_size": list(arch.input_size),
        "normalisation": {"scale": "rgb / 255", "mean": list(arch.mean), "std": list(arch.std)},
        "weights": WEIGHTS,
        "weights_sha256": sha256(out / WEIGHTS),
        "best_epoch": state["best_epoch"],
        "selected_by": SELECTIONS[plan.settings["select"]],
        "val_iou": best["val_iou"],
        "val_rim_handle_mean": best["val_rim_handle_mean"],
        "val_decisions": best.get("val_decisions"),
        "training": {
            "data": str(Path(plan.data.root).resolve()),
            "data_hash": plan.data_hash,
            "samples": len(plan.data),
            "bags": plan.data.bags(),
            "train_samples": len(plan.train),
            "val_samples": len(plan.val),
            "train_states": len({e.state for e in plan.train}),
            "val_states": len({e.state for e in plan.val}),
            "epochs": state["epoch"],
            "epochs_planned": plan.epochs,
            **plan.settings,
            "optimizer": "Adam",
            "loss_name": LOSS_NAMES[plan.settings["loss"]],
            "threads": threads,
            "train_seconds": round(state["train_seconds"], 1),
        },
        "history": state["history"],
    }


def train(
    cfg: TrainConfig,
    *,
    progress: TextIO | None = sys.stderr,
    on_epoch: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Train (or resume training) a U-Net and write the model directory.

    Args:
        cfg: What to train.
        progress: Stream for the progress bar and the per-epoch lines (``None``: silent).
        on_epoch: Called with the epoch number after each epoch's files are written.

    Returns:
        The content of ``model.json``.

    Raises:
        TrainingError: For input the user can fix (:func:`check`); nothing written then.
        KeyboardInterrupt: On Ctrl-C; the last finished epoch's files stay, to resume.
    """
    plan = check(cfg)
    threads = cfg.threads or os.cpu_count() or 1
    torch.set_num_threads(threads)
    s = plan.settings
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    if plan.init is None:
        arch = Architecture(width=s["width"], depth=s["depth"], input_size=plan.input_size)
    else:  # the init model's normalisation too: its weights expect it
        arch = dataclasses.replace(plan.init.arch, input_size=plan.input_size)
    train_rgb, train_labels = _load_arrays(plan.data, plan.train, plan.input_size)
    val_rgb, val_labels = _load_arrays(plan.data, plan.val, plan.input_size)
    torch.manual_seed(s["seed"])
    net = UNet(arch)
    if plan.init is not None:
        net.load_state_dict(plan.init.state_dict())
    opt = torch.optim.Adam(net.parameters(), lr=s["lr"], weight_decay=s["weight_decay"])
    g = torch.Generator().manual_seed(s["seed"])
    state: dict[str, Any] = {"epoch": 0, "history": [], "best_epoch": 0, "best_score": -math.inf, "train_seconds": 0.0}
    if plan.checkpoint is not None:
        net.load_state_dict(plan.checkpoint["model"])
        opt.load_state_dict(plan.checkpoint["optimizer"])
        g.set_state(plan.checkpoint["rng"])
        state = {k: plan.checkpoint[k] for k in state}
    show = [(r, lab, None) for r, lab in zip(val_rgb[:6], val_labels[:6], strict=True)]
    n_params = parameter_count(net)
    if progress is not None:
        print(
            f"training U-Net width {arch.width} depth {arch.depth} ({n_params:,} parameters) on "
            f"{len(plan.train)} frames, validating on {len(plan.val)}; {threads} threads",
            file=progress,
        )
    bs, loss_fn = s["batch_size"], LOSSES[s["loss"]]
    for epoch in range(state["epoch"] + 1, plan.epochs + 1):
        t0 = time.perf_counter()
        net.train()
        order = torch.randperm(len(train_rgb), generator=g).tolist()
        batches = [order[i : i + bs] for i in range(0, len(order), bs)]
        total = 0.0
        bar = tqdm(batches, desc=f"epoch {epoch}/{plan.epochs}", unit="batch", file=progress, disable=progress is None)
        for idx in bar:
            x, y = to_batch(train_rgb, train_labels, idx)
            if s["augment"]:
                x, y = _augment(x, y, g)
            loss = loss_fn(padded_logits(net, x), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            value = loss.item()
            total += value * len(idx)
            bar.set_postfix(loss=f"{value:.3f}")
        bar.close()
        val_loss, report, tally = _validate(net, val_rgb, val_labels, bs, loss_fn, plan.val_calibrations)
        seconds = time.perf_counter() - t0
        state["train_seconds"] += seconds
        state["epoch"] = epoch
        state["history"].append(
            {
                "epoch": epoch,
                "train_loss": total / len(train_rgb),
                "val_loss": val_loss,
                "val_iou": report.iou,
                "val_rim_handle_mean": report.rim_handle_mean,
                "seconds": round(seconds, 2),
            }
        )
        if tally is not None:
            state["history"][-1]["val_decisions"] = {"score": tally.score, **tally.to_dict()}
        score = tally.score if s["select"] == "decisions" and tally is not None else report.score
        if score > state["best_score"] or state["best_epoch"] == 0:
            state["best_score"], state["best_epoch"] = score, epoch
            save_weights(out / WEIGHTS, net)
            net.eval()
            prediction_grid([(r, lab, predict(net, r)) for r, lab, _ in show], out / PREDICTIONS)
        _atomic_save(
            {
                "format": CHECKPOINT_FORMAT,
                "settings": s,
                "data": {"hash": plan.data_hash, "samples": len(plan.data)},
                "model": net.state_dict(),
                "optimizer": opt.state_dict(),
                "rng": g.get_state(),
                **state,
            },
            out / CHECKPOINT,
        )
        _atomic_json(_card(plan, arch, n_params, state, out, threads), out / CARD)
        learning_curve(state["history"], out / CURVE)
        if progress is not None:
            left = (plan.epochs - epoch) * state["train_seconds"] / max(1, len(state["history"]))
            ious = " ".join(f"{k} {v:.3f}" if v is not None else f"{k} n/a" for k, v in report.iou.items())
            best = " (best)" if state["best_epoch"] == epoch else ""
            dec = f"  decisions {tally.score:.3f}" if tally is not None else ""
            print(
                f"epoch {epoch}/{plan.epochs}: train loss {total / len(train_rgb):.4f}  val loss {val_loss:.4f}  "
                f"val IoU {ious}  rim+handle {report.score:.3f}{dec}{best}  {seconds:.1f} s, ETA {left:.0f} s",
                file=progress,
            )
        if on_epoch is not None:
            on_epoch(epoch)
    return json.loads((out / CARD).read_text())
