"""The learned perception: a trained U-Net as the tree's segmentation model (plugin ``unet``).

Registered in ``pyproject.toml`` as ``unet`` in the ``autobag_bt.perception`` group, so
``--perception unet`` finds it. It loads a model directory written by
``autobag-bt train`` (``model.pt`` and ``model.json``, see ``docs/perception.md``) or a
bare ``model.pt``; by default the model shipped in the package,
``autobag_bt/perception/models/default/``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from autobag_bt.perception.unet import UNet, load_weights, predict, sha256
from autobag_bt.robot.backend import Observation

DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "models" / "default"
"""Where the shipped model lives (package data)."""
WEIGHTS = "model.pt"
CARD = "model.json"


class ModelNotFoundError(LookupError):
    """No model file where one was asked for (says where, and what to do)."""


def weights_path(model: Path | str) -> Path:
    """The weights file of ``model``: a model directory (its ``model.pt``) or the file itself.

    Raises:
        ModelNotFoundError: If there is none.
    """
    path = Path(model)
    weights = path / WEIGHTS if path.is_dir() else path
    if not weights.is_file():
        if path.resolve() == Path(DEFAULT_MODEL_DIR).resolve():
            raise ModelNotFoundError(
                f"no shipped model at {DEFAULT_MODEL_DIR}; train one with autobag-bt train "
                "(then --perception-option model=MODEL_DIR) or pass --perception oracle"
            )
        raise ModelNotFoundError(f"{path}: no model there (expected a directory with {WEIGHTS}, or a {WEIGHTS} file)")
    return weights


def read_card(weights: Path) -> dict[str, Any]:
    """The ``model.json`` beside ``weights`` (``{}`` if there is none)."""
    card = weights.with_name(CARD)
    return json.loads(card.read_text()) if card.is_file() else {}


class UNetPerception:
    """A trained U-Net segmenting each frame on the CPU.

    Args:
        model: Model directory or ``model.pt``; ``None``: the shipped model, :data:`DEFAULT_MODEL_DIR`.
        threads: CPU threads torch uses (``torch.set_num_threads``, for the whole
            process); ``0`` leaves torch's setting alone.

    Raises:
        ModelNotFoundError: If there is no model at ``model``.
        ValueError: If the file is no model of this format, or ``threads`` < 0.
    """

    name = "unet"
    needs_ground_truth = False

    def __init__(self, model: Path | str | None = None, threads: int | str = 1) -> None:
        given = threads
        try:
            threads = int(threads)
        except ValueError:
            threads = -1
        if threads < 0:
            raise ValueError(f"threads {given!r} is out of range; valid: an integer >= 0 (0: torch's default)")
        self.weights = weights_path(DEFAULT_MODEL_DIR if model is None else model)
        self.net: UNet = load_weights(self.weights)
        self.card = read_card(self.weights)
        self.sha256 = sha256(self.weights)
        if threads:
            torch.set_num_threads(threads)

    def segment(self, observation: Observation) -> np.ndarray:
        """The ``(H, W)`` uint8 class map of the frame (its own size whatever the model's input size)."""
        return predict(self.net, observation.rgb)

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """The class map of an ``(H, W, 3)`` uint8 RGB frame."""
        return predict(self.net, rgb)

    def describe(self) -> dict[str, Any]:
        """What ``result.json`` records of the model: name, weights file and SHA-256, architecture."""
        return {
            "name": self.name,
            "weights": str(self.weights),
            "sha256": self.sha256,
            "arch": self.net.arch.to_dict(),
            "best_epoch": self.card.get("best_epoch"),
        }
