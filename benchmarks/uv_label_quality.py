"""Per-class IoU of the UV labels against the simulator's ground truth, bags x classes; render ms per look.

Usage: python benchmarks/uv_label_quality.py [--bags train1 train2 train3 train4] [--tiers 1 2 3]
       [--seeds 0] [--looks 4] [--states FILE] [--json FILE]

Resets each bag to each tier and seed (``MujocoBackend.reset``, 2-35 s each), then
renders every state once with the model's look and ``--looks`` times with a look drawn
by :class:`sim.render.appearance.Appearance` and labels each frame pair the way data
collection does (:func:`autobag_bt.perception.uv_labels.labels_from_uv` with the bag mask
of the regular frame), scoring against the label pass of the same render. IoU is pooled
over all pixels of a row (:class:`autobag_bt.perception.label_quality.LabelQuality`).
``--states FILE`` caches the reset states (MuJoCo's full physics state), so that a
second run re-renders without resetting.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from autobag_bt.perception.label_quality import SEG_CLASS_NAMES, LabelQuality
from autobag_bt.perception.uv_labels import bag_mask_from_rgb, labels_from_uv
from sim.backend import MujocoBackend
from sim.config import MujocoConfig
from sim.episode.reset import TierMismatchError
from sim.physics.scene import build_scene
from sim.render.appearance import Appearance
from sim.render.overhead import SceneRenderer

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


def reset_states(bags: list[str], tiers: list[int], seeds: list[int], cache: Path | None) -> dict[tuple, np.ndarray]:
    """Full physics state of each (bag, tier, seed) reset, from the cache where it has them (failed resets left out)."""
    states: dict[tuple, np.ndarray | None] = {}
    if cache is not None and cache.exists():
        states = pickle.loads(cache.read_bytes())
    for bag in bags:
        wanted = [(bag, t, s) for t in tiers for s in seeds if (bag, t, s) not in states]
        if not wanted:
            continue
        with MujocoBackend(MujocoConfig(bag=bag)) as b:
            m, d = b.scene.model, b.scene.data
            for key in wanted:
                t0 = time.perf_counter()
                try:
                    b.reset(seed=key[2], tier=key[1])
                except TierMismatchError as e:
                    print(f"reset {key}: skipped, {e}", flush=True)
                    states[key] = None  # cached too: the same seed fails again
                    continue
                state = np.empty(mujoco.mj_stateSize(m, STATE))
                mujoco.mj_getState(m, d, state, STATE)
                states[key] = state
                print(f"reset {key}: {time.perf_counter() - t0:.1f} s", flush=True)
                if cache is not None:
                    cache.write_bytes(pickle.dumps(states))
    return {k: v for k, v in states.items() if v is not None and k[0] in bags and k[1] in tiers and k[2] in seeds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bags", nargs="+", default=["train1", "train2", "train3", "train4"])
    parser.add_argument("--tiers", nargs="+", type=int, default=[1, 2, 3])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--looks", type=int, default=4, help="randomised looks per state (besides the default)")
    parser.add_argument("--states", type=Path, help="cache of reset states (read and extended)")
    parser.add_argument("--json", type=Path, help="write the full report here")
    args = parser.parse_args()
    states = reset_states(args.bags, args.tiers, args.seeds, args.states)
    default, randomised, rows = LabelQuality(), LabelQuality(), {}
    times: list[float] = []
    for bag in args.bags:
        scene = build_scene(bag)
        m, d = scene.model, scene.data
        for (b, tier, seed), state in sorted(states.items()):
            if b != bag:
                continue
            mujoco.mj_setState(m, d, state, STATE)
            mujoco.mj_forward(m, d)
            rng = np.random.default_rng([tier, seed])
            with SceneRenderer(m, d, "overhead", 160, 120, flex=scene.flex_names, seed=seed) as r:
                for k in range(args.looks + 1):
                    look = None if k == 0 else Appearance.sample(rng)
                    t0 = time.perf_counter()
                    frames = r.render_all(look)
                    if look is not None:
                        times.append((time.perf_counter() - t0) * 1e3)
                    labels = labels_from_uv(frames.uv, bag_mask=bag_mask_from_rgb(frames.rgb))
                    (default if look is None else randomised).add(labels, frames.labels, group=bag)
                    rows.setdefault("all", LabelQuality()).add(labels, frames.labels, group=f"tier{tier}")
    header = f"{'':>20}" + "".join(f"{n:>12}" for n in SEG_CLASS_NAMES)
    print(f"\nIoU of UV labels vs ground truth, 160x120, {len(states)} states, {args.looks} looks each")
    print(header)
    report = {"default": default.report(), "randomised": randomised.report(), "by_tier": rows["all"].report()}
    for name, rep in (("default", report["default"]), ("randomised", report["randomised"])):
        for g, cm in rep["groups"].items():
            print(f"{name + ' ' + g:>20}" + "".join(f"{cm['iou'][n] or float('nan'):>12.3f}" for n in SEG_CLASS_NAMES))
        print(f"{name + ' all':>20}" + "".join(f"{rep['iou'][n] or float('nan'):>12.3f}" for n in SEG_CLASS_NAMES))
    for g, cm in report["by_tier"]["groups"].items():
        print(f"{'both ' + g:>20}" + "".join(f"{cm['iou'][n] or float('nan'):>12.3f}" for n in SEG_CLASS_NAMES))
    if times:
        print(f"\nrender_all with a look: median {np.median(times):.1f} ms, p90 {np.percentile(times, 90):.1f} ms")
        report["render_ms"] = {"median": float(np.median(times)), "p90": float(np.percentile(times, 90))}
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
