"""Training figures drawn with OpenCV: the learning curve and a grid of predictions.

OpenCV is already a dependency; matplotlib would be a large one for two plots.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from autobag_bt.perception.overlay import CLASS_COLOURS, overlay
from autobag_bt.perception.segmentation import SegClass, Segmentation

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_SERIES_COLOURS = {  # RGB
    "train loss": (30, 30, 30),
    "val loss": (230, 120, 0),
    **{c.name.lower(): CLASS_COLOURS[c] if c != SegClass.BACKGROUND else (120, 120, 120) for c in SegClass},
    "balanced": (30, 30, 30),
    "upward agree": (0, 120, 220),
    "upward recall": (220, 40, 40),
}


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB image as PNG atomically (``<path>.tmp``, then ``os.replace``)."""
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise ValueError(f"{path}: could not encode the image")
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    tmp.write_bytes(png.tobytes())
    os.replace(tmp, path)


def _panel(title: str, series: dict[str, Sequence[float | None]], y_max: float, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 50, 110, 28, 36
    x0, x1, y0, y1 = left, w - right, top, h - bottom
    n = max((len(v) for v in series.values()), default=0)
    cv2.putText(img, title, (left, 18), _FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for k in range(6):  # y grid and labels
        y = int(y1 - (y1 - y0) * k / 5)
        cv2.line(img, (x0, y), (x1, y), (225, 225, 225), 1)
        cv2.putText(img, f"{y_max * k / 5:.2f}", (4, y + 4), _FONT, 0.35, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.rectangle(img, (x0, y0), (x1, y1), (0, 0, 0), 1)
    cv2.putText(img, "epoch", ((x0 + x1) // 2 - 20, h - 5), _FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)

    def px(i: int, v: float) -> tuple[int, int]:
        fx = 0.5 if n <= 1 else i / (n - 1)
        return int(x0 + fx * (x1 - x0)), int(y1 - min(max(v / y_max, 0.0), 1.0) * (y1 - y0))

    for i in range(n):
        if n <= 10 or i % max(1, n // 10) == 0 or i == n - 1:
            x, _ = px(i, 0)
            cv2.putText(img, str(i + 1), (x - 4, y1 + 14), _FONT, 0.35, (60, 60, 60), 1, cv2.LINE_AA)
    for row, (name, values) in enumerate(series.items()):
        colour = _SERIES_COLOURS.get(name, (0, 0, 0))
        pts = [px(i, v) for i, v in enumerate(values) if v is not None]
        for a, b in itertools.pairwise(pts):
            cv2.line(img, a, b, colour, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 3, colour, -1, cv2.LINE_AA)
        ly = top + 14 + 18 * row
        cv2.line(img, (x1 + 8, ly - 4), (x1 + 26, ly - 4), colour, 2)
        cv2.putText(img, name, (x1 + 30, ly), _FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def learning_curve(history: Sequence[dict[str, Any]], path: Path) -> None:
    """Write the learning curve by epoch: losses, validation IoU per class and the opening questions.

    The third panel, drawn where the history records ``val_decisions``, shows how the
    tree's opening questions fare on validation.

    Args:
        history: One dict an epoch with ``train_loss``, ``val_loss``, ``val_iou`` (IoU by
            class name, ``None`` where undefined) and optionally ``val_decisions``
            (:meth:`~autobag_bt.perception.decisions.DecisionTally.to_dict` plus ``score``).
        path: The PNG to write.
    """
    loss = {"train loss": [h["train_loss"] for h in history], "val loss": [h["val_loss"] for h in history]}
    top = max([v for vs in loss.values() for v in vs] + [1e-6])
    iou = {name: [h["val_iou"].get(name) for h in history] for name in (c.name.lower() for c in SegClass)}
    panels = [
        _panel("training loss", loss, y_max=top * 1.05, size=(640, 240)),
        _panel("validation IoU (against the UV labels)", iou, y_max=1.0, size=(640, 240)),
    ]
    if any(h.get("val_decisions") for h in history):
        dec = [h.get("val_decisions") or {} for h in history]
        up = [d.get("upward_opening", {}) for d in dec]
        series = {
            "balanced": [d.get("score") for d in dec],
            "upward agree": [u.get("agree") for u in up],
            "upward recall": [u.get("recall_of_yes") for u in up],
        }
        panels.append(_panel("tree's opening questions on validation (against the UV labels)", series, 1.0, (640, 240)))
    write_png(path, np.vstack(panels))


def _map_rgb(labels: np.ndarray) -> np.ndarray:
    out = np.zeros((*labels.shape, 3), np.uint8)
    for cls, col in CLASS_COLOURS.items():
        out[labels == cls] = col
    return out


def prediction_grid(rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], path: Path, scale: int = 2) -> None:
    """Write a grid like the paper's perception figure: RGB | UV label | prediction over the frame, one row a frame.

    Args:
        rows: ``(rgb, labels, prediction)`` per frame: ``(H, W, 3)`` uint8 and two
            ``(H, W)`` class maps.
        path: The PNG to write.
        scale: Integer upscaling of each tile (nearest).
    """
    tiles = []
    for rgb, labels, pred in rows:
        row = np.hstack([rgb, _map_rgb(labels), overlay(rgb, Segmentation(pred, 0), alpha=0.6)])
        tiles.append(np.pad(row, ((2, 2), (0, 0), (0, 0)), constant_values=255))
    grid = np.vstack(tiles)
    grid = cv2.resize(grid, (grid.shape[1] * scale, grid.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    head = np.full((24, grid.shape[1], 3), 255, np.uint8)
    tw = grid.shape[1] // 3
    for i, text in enumerate(("RGB", "UV label", "prediction")):
        cv2.putText(head, text, (i * tw + 6, 17), _FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    write_png(path, np.vstack([head, grid]))
