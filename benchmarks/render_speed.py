"""Milliseconds per frame of sim.render.overhead.SceneRenderer: rgb, uv, labels, the rgb + uv pair, render_all.

Usage: python benchmarks/render_speed.py [--repeats 50] [--sizes 160x120 640x480] [--bag train1]

Renders the simulator's cell (the bag standing in its rest shape on the table, the two
bottles and the grippers) with shadows off, one GL context per renderer reused for every
frame. Prints the median and 90th percentile over the repeats, plus the cost of labelling
the UV frame with autobag_bt.perception.uv_labels (what data collection does per pair).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from autobag_bt.perception.uv_labels import DEFAULT_THRESHOLDS, bag_mask_from_rgb, labels_from_uv
from sim.physics.scene import build_scene
from sim.render.overhead import SceneRenderer


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median and 90th percentile of ``fn``'s wall time in ms, after 3 warm-up calls."""
    for _ in range(3):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), float(np.percentile(times, 90))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--sizes", nargs="+", default=["160x120", "640x480"])
    parser.add_argument("--bag", default="train1")
    args = parser.parse_args()
    scene = build_scene(args.bag)
    model, data = scene.model, scene.data
    print(f"MUJOCO_GL={os.environ['MUJOCO_GL']}, {model.nflexvert} bag vertices, {args.repeats} repeats")
    print(f"{'size':>9} {'call':>14} {'median ms':>10} {'p90 ms':>8}")
    for size in args.sizes:
        width, height = (int(v) for v in size.split("x"))
        with SceneRenderer(model, data, width=width, height=height, flex=scene.flex_names, seed=0) as r:
            frames = r.render_all()
            thresholds = DEFAULT_THRESHOLDS.scaled(width / 160)

            def pair(r: SceneRenderer = r) -> None:
                r.rgb()
                r.uv()

            def label_uv(frames=frames, thresholds=thresholds) -> None:
                mask = bag_mask_from_rgb(frames.rgb, thresholds=thresholds)
                labels_from_uv(frames.uv, bag_mask=mask, thresholds=thresholds)

            for name, fn in (
                ("rgb", r.rgb),
                ("uv", r.uv),
                ("labels", r.labels),
                ("rgb+uv pair", pair),
                ("render_all", r.render_all),
                ("uv_labels", label_uv),
            ):
                median, p90 = timed(fn, args.repeats)
                print(f"{size:>9} {name:>14} {median:10.2f} {p90:8.2f}")


if __name__ == "__main__":
    main()
