"""Tiny synthetic perception datasets for training tests: drawn bags, no simulator.

Each frame is a grey, noisy table with a pale bag (an ellipse), a red rim ring inside
it and two green handle blobs; the label map is the drawing itself, so a model can
learn it in a few steps.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from autobag_bt.perception.dataset import Dataset, DatasetWriter, Sample, split
from autobag_bt.perception.segmentation import SegClass


def draw(rng: np.random.Generator, size: tuple[int, int] = (64, 48)) -> tuple[np.ndarray, np.ndarray]:
    """One frame and its class map."""
    w, h = size
    labels = np.zeros((h, w), np.uint8)
    cx, cy = int(rng.integers(w // 3, 2 * w // 3)), int(rng.integers(h // 3, 2 * h // 3))
    ax, ay = int(rng.integers(w // 6, w // 4)), int(rng.integers(h // 6, h // 4))
    angle = float(rng.uniform(0, 180))
    cv2.ellipse(labels, (cx, cy), (ax, ay), angle, 0, 360, int(SegClass.BAG), -1)
    cv2.ellipse(labels, (cx, cy), (max(2, ax * 2 // 3), max(2, ay * 2 // 3)), angle, 0, 360, int(SegClass.RIM), 2)
    for sign in (-1, 1):
        hx = int(cx + sign * ax * np.cos(np.radians(angle)))
        hy = int(cy + sign * ax * np.sin(np.radians(angle)))
        cv2.circle(labels, (hx, hy), max(2, w // 20), int(SegClass.HANDLE), -1)
    colours = np.array([(90, 90, 90), (200, 200, 215), (220, 40, 40), (40, 200, 60)], np.float32)
    rgb = colours[labels] + rng.normal(0, 8, (h, w, 3))
    return np.clip(rgb, 0, 255).astype(np.uint8), labels


CALIBRATION = {"max_area_px": 800.0, "max_rim_hull_px": 400.0}
"""Normalisers for the drawn 64 x 48 bags: S about 0.5, A_CH about 0.4 (every frame upward, three in four ready)."""


def write_dataset(
    root: Path,
    states: int = 12,
    renders: int = 1,
    size: tuple[int, int] = (64, 48),
    calibration: dict[str, float] | None = None,
) -> Path:
    """A dataset of ``states`` bag states (bag ``train1``) with both sides of the 80/20 split non-empty.

    ``calibration``: the bag's normalisers recorded in every sample, as ``collect`` records them.
    """
    rng = np.random.default_rng(0)
    extra = {} if calibration is None else {"calibration": calibration}
    with DatasetWriter(root, info={"bags": ["train1"], "synthetic": True}) as w:
        for seed in range(states):
            for r in range(renders):
                rgb, labels = draw(rng, size)
                uv = np.zeros_like(rgb)
                w.write(Sample("train1", seed, 0, r, [], rgb, uv, labels, truth=labels.copy(), extra=dict(extra)))
    train, val = split(Dataset(root).entries)
    assert train and val, "the synthetic states should fall on both sides of the split"
    return root
