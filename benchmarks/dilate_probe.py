"""Stage 2 in isolation: Rotate + Dilate from seeded tier-1 states, and what the rim keeps.

Usage: python benchmarks/dilate_probe.py [--seeds 10] [--first-seed 0] [--rounds 1]
       [--torque-limit 0.02] [--distance 0.1] [--bag train1] [--option KEY=VALUE ...] [--out DIR]

Each seed is reset to its tier-1 state (at rest), then each round runs the Stage 2 pair as
the tree aims it from oracle labels: a Rotate at the bag centre that turns the opening's
minor axis onto the horizontal, and a Dilate from the opening centre +- the paper's
offset with the paper's alpha and d (the torque limit from ``--torque-limit``). For each
Dilate it prints how far each finger went and why it stopped, and the **rim ring's hull**
(the convex hull of the rim edge's vertices projected into the overhead image, seen or
hidden, over the bag's largest rim hull: A_CH without occlusion) before the Dilate, at the
widest spread and after the bag has come to rest, next to A_CH as perception sees it and
whether the bag still stands. A full trial sweep (``autobag-bt evaluate``) takes 10-30 min
a tier; this answers "does Dilate open the sim's tier-1 states?" in a few minutes, for
film or skill variants (``--option bending_yield=1e-4``, ``--option handle_thickness=2e-5``).

With ``--out`` it writes ``dilate_probe.json`` and ``dilate_probe.png`` (per seed, the
overhead frame before the first Dilate and after the last one).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from autobag_bt import grasping  # noqa: E402
from autobag_bt.backend import CancelToken, load_backend  # noqa: E402
from autobag_bt.metrics import BagMetrics, compute_metrics  # noqa: E402
from autobag_bt.params import PAPER  # noqa: E402
from autobag_bt.perception import Segmentation  # noqa: E402
from autobag_bt.primitives import Dilate, Rotate  # noqa: E402
from sim.backend import MujocoBackend  # noqa: E402
from sim.metrics import rim_hull_px  # noqa: E402

STANDING = 0.6
"""The bag stands while its rim ring's mean height is above this fraction of its body height."""


def _look(b: MujocoBackend) -> tuple[Segmentation, BagMetrics, np.ndarray]:
    ob = b.observe(ground_truth=True)
    seg = Segmentation(labels=ob.labels, index=ob.index)
    return seg, compute_metrics(seg, b.calibration), ob.rgb


def _ring(b: MujocoBackend) -> float:
    """The rim ring's hull over the bag's largest rim hull."""
    return rim_hull_px(b.positions(), b.scene.mesh, *b.resolution) / b.calibration.max_rim_hull_px


def _standing(b: MujocoBackend) -> bool:
    z = b.positions()[b.scene.mesh.rim_ring, 2]
    return bool(z.mean() > STANDING * b.spec.body_height)


def _caption(rgb: np.ndarray, text: str) -> np.ndarray:
    im = cv2.resize(rgb[:, :, ::-1], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    cv2.putText(im, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return im


def probe_seed(b: MujocoBackend, seed: int, rounds: int, torque_limit: float, distance: float) -> dict[str, Any]:
    """Reset ``b`` to tier-1 ``seed`` and run ``rounds`` Rotate + Dilate pairs; one record."""
    b.reset(seed=seed, tier=1)
    seg, m, rgb = _look(b)
    rec: dict[str, Any] = {"seed": seed, "A_CH_initial": m.hull_area_ratio, "ring_initial": _ring(b), "dilates": []}
    first = last = rgb
    for k in range(rounds):
        gamma = grasping.rotation_to_align_minor_axis(m, b.camera)
        p = PAPER.rotate
        b.execute(Rotate(point=grasping.bag_centre(seg), gamma=gamma, lift_height=p.lift_height), CancelToken())
        seg, m, rgb = _look(b)
        if k == 0:
            first = rgb
        before, a_before = _ring(b), m.hull_area_ratio
        d = PAPER.dilate
        left, right = grasping.dilate_points(seg, m, d.offset / b.camera.metres_per_pixel())
        dilate = Dilate(left, right, alpha=d.alpha, theta=d.theta, distance=distance, torque_limit=torque_limit)
        out = b.execute(dilate, CancelToken())
        seg, m, last = _look(b)
        data = out.data
        rec["dilates"].append(
            {
                "status": out.status.value,
                "moved_m": [data.get("left_moved_m"), data.get("right_moved_m")],
                "stopped_on": [data.get("left_stopped_on"), data.get("right_stopped_on")],
                "ring_before": before,
                "ring_spread": data.get("rim_hull_spread_px", float("nan")) / b.calibration.max_rim_hull_px,
                "ring_after": _ring(b),
                "A_CH_before": a_before,
                "A_CH_after": m.hull_area_ratio,
                "E_CH_after": m.elongation,
                "standing": _standing(b),
            }
        )
        if not m.valid:
            break
    rec["frames"] = (first, last)
    return rec


def _line(rec: dict[str, Any]) -> str:
    parts = [f"seed {rec['seed']:2d}: A_CH {rec['A_CH_initial']:.2f}, ring {rec['ring_initial']:.2f}"]
    for d in rec["dilates"]:
        mv = "/".join(f"{(x or 0) * 100:.1f}" for x in d["moved_m"])
        why = "/".join(s or "-" for s in d["stopped_on"])
        parts.append(
            f"Dilate {d['status']}: fingers {mv} cm ({why}); ring {d['ring_before']:.2f} -> {d['ring_spread']:.2f}"
            f" spread -> {d['ring_after']:.2f} after; A_CH {d['A_CH_before']:.2f} -> {d['A_CH_after']:.2f}"
            f"{'' if d['standing'] else '; fell over'}"
        )
    return " | ".join(parts)


def _summary(recs: list[dict[str, Any]], a2: float) -> str:
    ds = [d for r in recs for d in r["dilates"]]
    if not ds:
        return "no Dilate ran"
    med = statistics.median

    def mid(key: str) -> float:
        return med(d[key] for d in ds)

    travel = med(sum(x or 0 for x in d["moved_m"]) / 2 for d in ds) * 100
    kept = [d["ring_after"] - d["ring_before"] for d in ds]
    gained = [d["ring_spread"] - d["ring_before"] for d in ds]
    ready = sum(d["A_CH_after"] >= a2 and d["E_CH_after"] <= PAPER.thresholds.E2 for d in ds)
    fell = sum(not d["standing"] for d in ds)
    return (
        f"{len(ds)} Dilates: median finger travel {travel:.1f} cm; ring {mid('ring_before'):.2f} before,"
        f" {med(gained):+.2f} at the spread (median), {med(kept):+.2f} kept after (mean {statistics.fmean(kept):+.3f});"
        f" A_CH change mean {statistics.fmean(d['A_CH_after'] - d['A_CH_before'] for d in ds):+.3f};"
        f" ready for insertion (A_CH >= {a2}, E_CH <= {PAPER.thresholds.E2}) after {ready}; fell over {fell}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=1, help="Rotate + Dilate pairs per seed")
    parser.add_argument("--torque-limit", type=float, default=PAPER.dilate.torque_limit, help="N m")
    parser.add_argument("--distance", type=float, default=PAPER.dilate.distance, help="d, each finger (m)")
    parser.add_argument("--bag", default="train1")
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="backend option")
    parser.add_argument("--out", type=Path, help="folder for dilate_probe.json and dilate_probe.png")
    args = parser.parse_args(argv)
    options: dict[str, Any] = {"bag": args.bag, "video_fps": 0}
    for item in args.option:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--option {item!r}: expected KEY=VALUE")
        options[key] = value
    b = load_backend("mujoco", **options)
    assert isinstance(b, MujocoBackend)
    setup = f"torque {args.torque_limit} N m, d {args.distance} m, rounds {args.rounds}"
    print(f"bag {args.bag}, options {args.option or 'none'}, {setup}")
    recs: list[dict[str, Any]] = []
    try:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            t0 = time.perf_counter()
            try:
                rec = probe_seed(b, seed, args.rounds, args.torque_limit, args.distance)
            except Exception as e:  # a seed without a tier-1 state, or a fault: report it, go on
                print(f"seed {seed:2d}: {type(e).__name__}: {e}", flush=True)
                continue
            recs.append(rec)
            print(f"{_line(rec)}  [{time.perf_counter() - t0:.0f} s]", flush=True)
    finally:
        b.close()
    print(_summary(recs, PAPER.thresholds.A2))
    if args.out is not None and recs:
        args.out.mkdir(parents=True, exist_ok=True)
        rows = [
            np.hstack([_caption(r["frames"][0], f"seed {r['seed']} before"), _caption(r["frames"][1], "after")])
            for r in recs
        ]
        cv2.imwrite(str(args.out / "dilate_probe.png"), np.vstack(rows))
        for r in recs:
            del r["frames"]
        (args.out / "dilate_probe.json").write_text(json.dumps({"argv": sys.argv[1:], "seeds": recs}, indent=1))
        print(f"wrote {args.out / 'dilate_probe.json'} and {args.out / 'dilate_probe.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
