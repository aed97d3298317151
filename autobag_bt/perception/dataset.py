"""Perception datasets on disk: paired regular and UV frames, their labels, and a manifest.

Layout of a dataset directory::

    DATA/
      dataset.json      what the collection was: format version, classes, frame size, the
                        collection's settings (written once, when the directory is made)
      manifest.jsonl    one JSON object a sample, appended once the sample's files are in
                        place (so a listed sample is complete)
      samples/<bag>/s<seed>/t<step>_r<render>_{rgb,uv,labels,truth}.png

A sample is one render of one bag state: ``rgb`` (regular light, the model's input),
``uv`` (UV light, where only the paint glows), ``labels`` (the class map made from the
UV frame alone, the training target) and, from a simulator, ``truth`` (the ground-truth
class map, kept apart: it only measures how good the UV labels are). The state of a
sample, ``<bag>/s<seed>/t<step>``, groups its renders: a train/validation split keeps
every render of a state on one side (:func:`split`).

Writing is crash-safe: every file goes through ``<name>.tmp`` and ``os.replace``, and the
manifest line is written (and flushed to disk) last. A killed collection leaves at most
a sample's files without its manifest line; reading ignores them, and a resumed
collection writes the sample again under the same name. Reading skips a torn last line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from autobag_bt.perception.segmentation import SegClass
from autobag_bt.robot.backend import BagCalibration

FORMAT_VERSION = 1
"""Version of the on-disk layout; :class:`Dataset` refuses another."""
MANIFEST = "manifest.jsonl"
INFO = "dataset.json"
HELD_OUT_BAGS = frozenset({"test"})
"""Bags never collected for training: the unseen bag that measures how perception generalises."""

IMAGES = ("rgb", "uv", "labels", "truth")
"""A sample's images: two colour frames, two class maps (``truth`` optional)."""


class DatasetError(ValueError):
    """A dataset directory that cannot be read or written as asked (says which and why)."""


@dataclass
class Sample:
    """One render of one bag state.

    Attributes:
        bag: Bag name.
        seed: Collection episode's seed.
        step: Primitives executed in the episode before this frame (0: the reset state).
        render: Index of this render of the state (renders differ in appearance only).
        history: Kinds of the primitives executed so far, oldest first.
        rgb: ``(H, W, 3)`` uint8 frame under regular light.
        uv: ``(H, W, 3)`` uint8 frame under UV light.
        labels: ``(H, W)`` uint8 class map from the UV frame (:class:`SegClass` values).
        truth: ``(H, W)`` uint8 ground-truth class map, or ``None`` (a real robot).
        extra: Anything else worth keeping in the manifest (JSON-friendly).
    """

    bag: str
    seed: int
    step: int
    render: int
    history: list[str]
    rgb: np.ndarray
    uv: np.ndarray
    labels: np.ndarray
    truth: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def state(self) -> str:
        """The bag state this sample renders: ``<bag>/s<seed>/t<step>``."""
        return state_key(self.bag, self.seed, self.step)

    @property
    def id(self) -> str:
        """Unique name of the sample: ``<state>/r<render>``."""
        return f"{self.state}/r{self.render}"


def state_key(bag: str, seed: int, step: int) -> str:
    """``<bag>/s<seed>/t<step>``: the key of one bag state."""
    return f"{bag}/s{seed:04d}/t{step:03d}"


@dataclass(frozen=True)
class Entry:
    """A manifest line: where a sample's images are and what it is."""

    id: str
    bag: str
    seed: int
    step: int
    render: int
    state: str
    history: tuple[str, ...]
    size: tuple[int, int]
    files: dict[str, str]
    extra: dict[str, Any]

    @property
    def calibration(self) -> BagCalibration | None:
        """The bag's metric normalisers when the sample was collected (``extra["calibration"]``), if recorded."""
        cal = self.extra.get("calibration")
        return None if cal is None else BagCalibration(float(cal["max_area_px"]), float(cal["max_rim_hull_px"]))

    def to_json(self) -> str:
        """The manifest line."""
        d = dataclasses.asdict(self)
        d["history"], d["size"] = list(self.history), list(self.size)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, line: str) -> Entry:
        """Parse a manifest line (raises ``ValueError`` or ``KeyError`` if it is not one)."""
        d = json.loads(line)
        return cls(
            id=d["id"],
            bag=d["bag"],
            seed=int(d["seed"]),
            step=int(d["step"]),
            render=int(d["render"]),
            state=d["state"],
            history=tuple(d["history"]),
            size=(int(d["size"][0]), int(d["size"][1])),
            files=dict(d["files"]),
            extra=dict(d.get("extra", {})),
        )


def _write_png(path: Path, image: np.ndarray, colour: bool) -> None:
    img = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if colour else image
    ok, png = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise DatasetError(f"{path}: could not encode the image")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(png.tobytes())
    os.replace(tmp, path)


def _read_png(path: Path, colour: bool) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR if colour else cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(f"{path}: missing or not an image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if colour else img


class DatasetWriter:
    """Appends samples to a dataset directory, crash-safe (see the module docstring).

    Args:
        root: The dataset directory (made with ``dataset.json`` if new).
        info: What the collection is (bags, settings), written to ``dataset.json`` when the
            directory is new; for an existing one it must not contradict it.

    Raises:
        DatasetError: If ``root`` holds a dataset of another format.
    """

    def __init__(self, root: Path, info: dict[str, Any] | None = None) -> None:
        self.root = Path(root)
        (self.root / "samples").mkdir(parents=True, exist_ok=True)
        info_path = self.root / INFO
        if info_path.exists():
            old = json.loads(info_path.read_text())
            if old.get("format") != FORMAT_VERSION:
                raise DatasetError(f"{info_path}: format {old.get('format')!r}, this version reads {FORMAT_VERSION}")
        else:
            body = {"format": FORMAT_VERSION, "classes": [c.name.lower() for c in SegClass], **(info or {})}
            tmp = info_path.with_name(INFO + ".tmp")
            tmp.write_text(json.dumps(body, indent=2, sort_keys=True) + "\n")
            os.replace(tmp, info_path)
        manifest = self.root / MANIFEST
        torn = manifest.exists() and manifest.stat().st_size > 0 and not manifest.read_bytes().endswith(b"\n")
        self._manifest = open(manifest, "a", buffering=1)  # noqa: SIM115 - closed in close()
        if torn:  # a crash cut the last line: the next one starts on a line of its own
            self._manifest.write("\n")
        self.written = Dataset(self.root).ids()

    def write(self, sample: Sample) -> bool:
        """Write ``sample`` unless the manifest lists it already; return whether it was written."""
        if sample.id in self.written:
            return False
        folder = self.root / "samples" / sample.bag / f"s{sample.seed:04d}"
        folder.mkdir(parents=True, exist_ok=True)
        stem = f"t{sample.step:03d}_r{sample.render}"
        files: dict[str, str] = {}
        for name in IMAGES:
            image = getattr(sample, name)
            if image is None:
                continue
            path = folder / f"{stem}_{name}.png"
            _write_png(path, np.asarray(image, np.uint8), colour=name in ("rgb", "uv"))
            files[name] = str(path.relative_to(self.root))
        h, w = sample.rgb.shape[:2]
        entry = Entry(
            id=sample.id,
            bag=sample.bag,
            seed=sample.seed,
            step=sample.step,
            render=sample.render,
            state=sample.state,
            history=tuple(sample.history),
            size=(w, h),
            files=files,
            extra=dict(sample.extra),
        )
        self._manifest.write(entry.to_json() + "\n")
        self._manifest.flush()
        os.fsync(self._manifest.fileno())
        self.written.add(sample.id)
        return True

    def close(self) -> None:
        """Close the manifest."""
        if not self._manifest.closed:
            self._manifest.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Dataset:
    """A dataset directory, read: its complete samples, in manifest order (a rewritten id: the last).

    Args:
        root: The dataset directory.

    Raises:
        DatasetError: If it has no ``dataset.json`` of this format.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        info_path = self.root / INFO
        if not info_path.exists():
            raise DatasetError(f"{self.root}: not a dataset (no {INFO}); make one with autobag-bt collect")
        self.info: dict[str, Any] = json.loads(info_path.read_text())
        if self.info.get("format") != FORMAT_VERSION:
            raise DatasetError(f"{info_path}: format {self.info.get('format')!r}, this version reads {FORMAT_VERSION}")
        entries: dict[str, Entry] = {}
        path = self.root / MANIFEST
        lines = path.read_text().splitlines() if path.exists() else []
        for line in lines:
            try:
                e = Entry.from_json(line)
            except (ValueError, KeyError, TypeError):  # a line torn by a crash
                continue
            if all((self.root / f).exists() for f in e.files.values()):
                entries[e.id] = e
        self.entries: list[Entry] = list(entries.values())

    def __len__(self) -> int:
        return len(self.entries)

    def ids(self) -> set[str]:
        """The ids of the complete samples."""
        return {e.id for e in self.entries}

    def bags(self) -> list[str]:
        """The bags it holds samples of, sorted."""
        return sorted({e.bag for e in self.entries})

    def calibrations(self) -> dict[str, BagCalibration]:
        """Each bag's metric normalisers, for the bags whose samples record them (collected since they are).

        Raises:
            DatasetError: If two samples of one bag record different normalisers.
        """
        found: dict[str, BagCalibration] = {}
        for e in self.entries:
            cal = e.calibration
            if cal is None:
                continue
            if found.setdefault(e.bag, cal) != cal:
                raise DatasetError(
                    f"{self.root / MANIFEST}: sample {e.id} records calibration {cal}, "
                    f"other samples of bag {e.bag!r} {found[e.bag]}"
                )
        return found

    def load(self, entry: Entry) -> Sample:
        """The images of ``entry``."""
        images = {
            name: _read_png(self.root / entry.files[name], colour=name in ("rgb", "uv"))
            for name in IMAGES
            if name in entry.files
        }
        return Sample(
            bag=entry.bag,
            seed=entry.seed,
            step=entry.step,
            render=entry.render,
            history=list(entry.history),
            rgb=images["rgb"],
            uv=images["uv"],
            labels=images["labels"],
            truth=images.get("truth"),
            extra=dict(entry.extra),
        )

    def __iter__(self) -> Iterator[Sample]:
        for e in self.entries:
            yield self.load(e)


def in_validation(state: str, fraction: float = 0.2) -> bool:
    """Whether the bag state ``state`` belongs to the validation split (a stable hash of its key).

    The same state is on the same side whatever else the dataset holds, so a collection
    resumed or grown later keeps its split.
    """
    h = int.from_bytes(hashlib.sha1(state.encode()).digest()[:8], "big")
    return (h % 10_000) < round(fraction * 10_000)


def split(entries: Sequence[Entry], fraction: float = 0.2) -> tuple[list[Entry], list[Entry]]:
    """Train and validation entries, every render of a bag state on one side (:func:`in_validation`)."""
    train = [e for e in entries if not in_validation(e.state, fraction)]
    val = [e for e in entries if in_validation(e.state, fraction)]
    return train, val
