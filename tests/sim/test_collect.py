"""autobag-bt collect on the MuJoCo backend: worker processes, randomised renders, UV labels against ground truth."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autobag_bt.perception.dataset import Dataset
from autobag_bt.trial.collect import EPISODES, CollectConfig, collect
from sim.backend import MujocoBackend
from sim.config import MujocoConfig

pytestmark = pytest.mark.sim

TREE = str(Path(__file__).resolve().parents[2] / "trees" / "collect.yaml")


def test_two_workers_collect_two_bags_with_randomised_renders(tmp_path):
    out = tmp_path / "data"
    cfg = CollectConfig(
        out=out, tree=TREE, bags=("train1", "train2"), pairs_per_bag=4, jobs=2, renders=2, parameters={"steps": 1}
    )
    result = collect(cfg, status=None)
    assert result.counts == {"train1": 4, "train2": 4} and not result.interrupted
    data = Dataset(out)
    assert len(data.ids()) == 8
    for entry in data.entries:
        sample = data.load(entry)
        assert sample.rgb.shape == (120, 160, 3) and sample.truth is not None
        assert ("look" in entry.extra) == (entry.render > 0)
    # Each bag's normalisers are the backend's, recorded with its samples.
    assert data.calibrations() == {b: MujocoBackend(MujocoConfig(bag=b)).calibration for b in ("train1", "train2")}
    # The UV labels of the simulator's frames meet the 0.90 IoU per class.
    quality = json.loads((out / "label_quality.json").read_text())
    assert all(v is None or v >= 0.9 for v in quality["iou"].values()), quality["iou"]
    lines = [json.loads(line) for line in (out / EPISODES).read_text().splitlines()]
    assert {line["bag"] for line in lines} == {"train1", "train2"}
    # Renders of one state share its ground truth but not its look.
    states: dict[str, list] = {}
    for entry in data.entries:
        states.setdefault(entry.state, []).append(data.load(entry))
    pairs = [v for v in states.values() if len(v) == 2]
    assert pairs
    for a, b in pairs:
        assert not np.array_equal(a.rgb, b.rgb)


def test_sigterm_stops_a_background_collection_and_it_resumes(tmp_path):
    """A collection started as a shell's background job (SIGINT ignored) stops on SIGTERM, keeping its samples."""
    out = tmp_path / "data"
    args = [sys.executable, "-m", "autobag_bt.cli", "collect", TREE, "--out", str(out), "--bags", "train2",
            "--pairs-per-bag", "4", "--set", "steps=1", "--jobs", "2"]  # fmt: skip
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731 - as `cmd &` does
    proc = subprocess.Popen(args, preexec_fn=ignore_sigint, env={**os.environ, "MUJOCO_GL": "egl"})
    manifest = out / "manifest.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and (not manifest.exists() or len(manifest.read_text().splitlines()) < 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=90) == 1  # interrupted: every worker stopped its episode
    kept = Dataset(out).ids()
    assert 2 <= len(kept) <= 4
    result = collect(
        CollectConfig(out=out, tree=TREE, bags=("train2",), pairs_per_bag=4, parameters={"steps": 1}, jobs=2),
        status=None,
    )
    assert result.counts == {"train2": 4}
    assert kept <= Dataset(out).ids() and len((out / "manifest.jsonl").read_text().splitlines()) == 4
