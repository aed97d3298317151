"""Stage 2 in isolation: Rotate + Dilate from seeded tier-1 states, and what the rim keeps.

Usage: python benchmarks/dilate_probe.py [--seeds 10] [--first-seed 0] [--rounds 1]
       [--torque-limit 0.02] [--distance 0.1] [--bag train1] [--option KEY=VALUE ...] [--insert]
       [--out DIR]

Each seed is reset to its tier-1 state (at rest), then each round runs the Stage 2 pair as
the tree aims it from oracle labels: a Rotate at the bag centre that turns the opening's
minor axis onto the horizontal, and a Dilate from the opening centre +- the paper's
offset and alpha (torque limit and d from ``--torque-limit`` and ``--distance``, the
paper's by default). For each Dilate it prints how far each finger went and why it
stopped, and the **rim ring's hull** (the convex hull of the rim's top edge loop projected
into the overhead image, seen or hidden, over the bag's largest rim hull, which is A_CH's
normaliser; A_CH itself is the hull of the visible rim-band pixels) before the Dilate, at
the widest spread and after the bag has come to rest, next to A_CH and whether the bag
still stands. A Dilate is marked "ready before" when the Rotate already left the opening
ready, where the tree would insert instead of dilating. A full trial sweep (``autobag-bt evaluate``) takes 10-30 min
a tier; this answers "does Dilate open the sim's tier-1 states?" in a few minutes, for
film or skill variants (``--option bending_yield=1e-4``, ``--option handle_thickness=2e-5``).

With ``--insert`` it follows the tree past Stage 2: once a Rotate or a Dilate leaves the
opening ready (A2, E2) it inserts the objects one at a time as the tree does, each at its
region of the rim hull in the frame just before it (the hull cut into one slab per
object, :func:`autobag_bt.perception.grasping.insertion_targets`), and reports, per object, how far
inside the rim's edge loop its aim lies (cm, in plan at the rim's height; negative:
outside) against the object's radius and how much of its footprint the camera sees as
handle (handle film over the mouth), both in that frame, and the film's peak push; then
how many objects ended in the bag, and how far the bag moved and whether it still
stands. Unlike the tree it stops after a Dilate that fails, and it has no recentre guard.

With ``--out`` it writes ``dilate_probe.json`` and ``dilate_probe.png`` (per seed, the
overhead frame before the first Dilate and after the last one or the insertion; with
``--insert``, also the labels in the first object's frame with the rim's edge loop in
magenta, the convex hull A_CH measures in yellow and that object's footprint at its aim
in white).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.perception.metrics import BagMetrics, compute_metrics
from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.primitives import Dilate, InsertObjects, Pixel, Rotate
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.registry import load_backend
from sim.backend import MujocoBackend
from sim.episode.reset import TierMismatchError
from sim.physics.geometry import rim_hull_px
from sim.physics.scene import OBJECT_RADIUS, project
from sim.skills.base import SkillContext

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


def _caption(rgb: np.ndarray, text: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``rgb`` as BGR, doubled (or resized to ``shape``; black if empty), with ``text`` on it."""
    if shape is None:
        im = cv2.resize(rgb[:, :, ::-1], None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
    else:
        h, w = shape[:2]
        im = cv2.resize(rgb[:, :, ::-1], (w, h)) if rgb.size else np.zeros((h, w, 3), np.uint8)
    cv2.putText(im, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return im


def _ready(m: BagMetrics) -> bool:
    """The tree's check before each Dilate: is the opening ready for insertion (A2, E2)?"""
    t = PAPER.thresholds
    return m.opening(t.A2, t.E2)


_PALETTE = np.array([[60, 60, 60], [200, 150, 120], [60, 60, 230], [80, 200, 80]], np.uint8)
"""BGR of background, bag, rim, handles in the aim picture."""


def _footprint(b: MujocoBackend, xy: np.ndarray, z: float) -> tuple[np.ndarray, float]:
    """Pixel centre and radius of an object's footprint at height ``z`` over ``xy``, as the camera sees it."""
    c, edge = project(np.array([[xy[0], xy[1], z], [xy[0] + OBJECT_RADIUS, xy[1], z]]), *b.resolution)
    return c, float(np.linalg.norm(edge - c))


def handle_cover(labels: np.ndarray, centre: np.ndarray, radius: float) -> float | None:
    """Share of the pixels within ``radius`` of ``centre`` (pixel units) labelled handle; None off the image."""
    vv, uu = np.mgrid[: labels.shape[0], : labels.shape[1]]
    disc = (uu - centre[0]) ** 2 + (vv - centre[1]) ** 2 <= radius**2
    return float((labels[disc] == int(SegClass.HANDLE)).mean()) if disc.any() else None


def inside_cm(loop_xy: np.ndarray, xy: np.ndarray) -> float:
    """Signed distance (cm) of ``xy`` inside the closed polygon ``loop_xy`` (m, in plan); negative outside."""
    loop = np.asarray(loop_xy, dtype=np.float32).reshape(-1, 1, 2)
    return float(cv2.pointPolygonTest(loop, (float(xy[0]), float(xy[1])), True)) * 100


def _aim_image(
    seg: Segmentation, m: BagMetrics, ring_px: np.ndarray, footprints: list[tuple[np.ndarray, float]]
) -> np.ndarray:
    """The labels, the rim's edge loop (magenta), A_CH's hull (yellow) and the given footprints (white)."""
    k = 4
    im = cv2.resize(_PALETTE[seg.labels], None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    cv2.polylines(im, [np.int32(np.asarray(m.rim_hull) * k)], True, (0, 255, 255), 1)
    cv2.polylines(im, [np.int32(ring_px * k)], True, (255, 0, 255), 2)
    for (u, v), r in footprints:
        cv2.circle(im, (int(u * k + (k - 1) / 2), int(v * k + (k - 1) / 2)), max(1, int(r * k)), (255, 255, 255), 1)
    return im[:, :, ::-1]


def _insert(b: MujocoBackend, runner: PrimitiveExecutor, seg: Segmentation, m: BagMetrics) -> dict[str, Any]:
    """Insert the objects as the tree does, and say where each aim lay and where each object went.

    One object at a time, as the tree's ``InsertNextObject`` aims them
    (:func:`autobag_bt.perception.grasping.next_insertion_target` in the frame just before each); each
    aim, the edge loop and the handle cover are read in that frame. The aim picture is the
    first object's frame. An opening lost before the next object (``status`` "stopped") or
    an insertion that does not end done (its status) ends it there; what the bag holds, how
    far it moved and whether it stands are read at the end either way (after a fault, of
    the state restored to before that object).
    """
    n = PAPER.protocol.objects
    ctx = SkillContext(scene=b.scene, ctl=b.ctl, grippers=b.grippers, camera=b.camera)
    x = b.positions()
    inside: list[float] = []
    covered: list[float | None] = []
    pushes: list[float] = []
    image = None
    first_a = m.hull_area_ratio
    taken: list[Pixel] = []
    status, message = OutcomeStatus.DONE.value, ""
    for k in range(n):
        if k > 0:
            seg, m, _ = _look(b)
            if not m.valid:
                status, message = "stopped", f"no opening in view after object {k - 1}"
                break
        target = grasping.next_insertion_target(m, n, taken)
        # The skill's own aim: the pixel's ray at the rim's height (sim.skills.base.SkillContext.opening_xy).
        xy, z = ctx.opening_xy(target)
        ring = b.positions()[b.scene.mesh.rim_ring]
        inside.append(inside_cm(ring[:, :2], xy))
        # What the camera sees where the object goes in: the share of its footprint (at the
        # rim's height, projected) labelled handle, i.e. handle film lying over the mouth there.
        footprint = _footprint(b, xy, z)
        covered.append(handle_cover(seg.labels, *footprint))
        if image is None:
            image = _aim_image(seg, m, project(ring, *b.resolution), [footprint])
        out = runner.run(InsertObjects(targets=(target,), release_height=PAPER.insert.release_height, first_object=k))
        pushes.extend(out.data.get("peak_resistance_n") or [])
        if out.status is not OutcomeStatus.DONE:
            status, message = out.status.value, out.message
            break
        taken.append(grasping.insertion_offset(m, target))
    moved = float(np.linalg.norm(b.positions()[:, :2].mean(axis=0) - x[:, :2].mean(axis=0))) * 100
    _, _, after = _look(b)
    return {
        "status": status,
        "message": message,
        "A_CH": first_a,
        "inside_ring_cm": inside,
        "object_radius_cm": OBJECT_RADIUS * 100,
        "handle_cover": covered,
        "peak_push_n": pushes,
        "objects": n,
        "in_bag": b.objects_in_bag(),
        "bag_moved_cm": moved,
        "standing": _standing(b),
        "image": image,
        "after": after,
    }


def probe_seed(
    b: MujocoBackend, seed: int, rounds: int, torque_limit: float, distance: float, insert: bool = False
) -> dict[str, Any]:
    """Reset ``b`` to tier-1 ``seed`` and run up to ``rounds`` Rotate + Dilate pairs.

    Args:
        b: The simulator.
        seed: Tier-1 seed.
        rounds: Rotate + Dilate pairs; fewer when the opening is lost or a primitive fails.
        torque_limit: Dilate's torque limit (N m).
        distance: Dilate's d, each finger (m).
        insert: Follow the tree: once the opening is ready after a Rotate or a Dilate,
            insert the objects (``insertion``) and stop.

    Returns:
        The seed's record: initial A_CH and ring, one entry per Dilate, the overhead
        frames before the first Dilate and after the last one or the insertion
        (``frames``), and with ``insert`` the insertion's record (``insertion``, its aim
        picture as ``image``). A Rotate that does not end done, a lost opening or an aim
        that finds no point ends the record with ``error`` set; the rounds before it are
        kept.

    """
    b.reset(seed=seed, tier=1)
    # The tree's path to the backend: workspace check first, home after a planning error.
    runner = PrimitiveExecutor(b, threaded=False)
    seg, m, rgb = _look(b)
    rec: dict[str, Any] = {"seed": seed, "A_CH_initial": m.hull_area_ratio, "ring_initial": _ring(b), "dilates": []}
    rec["frames"] = (rgb, rgb)
    d = PAPER.dilate
    try:
        for k in range(rounds):
            gamma = grasping.rotation_to_align_minor_axis(m, b.camera)
            turn = Rotate(point=grasping.bag_centre(seg), gamma=gamma, lift_height=PAPER.rotate.lift_height)
            rotated = runner.run(turn)
            seg, m, rgb = _look(b)
            if k == 0:
                rec["frames"] = (rgb, rgb)
            if rotated.status is not OutcomeStatus.DONE or not m.valid:
                rec["error"] = f"Rotate {rotated.status.value}: {rotated.message}" if m.valid else "opening lost"
                break
            before, a_before, ready_before = _ring(b), m.hull_area_ratio, _ready(m)
            if insert and ready_before:
                rec["insertion"] = _insert(b, runner, seg, m)
                rec["frames"] = (rec["frames"][0], rec["insertion"].pop("after"))
                break
            left, right = grasping.dilate_points(seg, m, d.offset / b.camera.metres_per_pixel())
            spread_cmd = Dilate(left, right, alpha=d.alpha, theta=d.theta, distance=distance, torque_limit=torque_limit)
            out = runner.run(spread_cmd)
            seg, m, last = _look(b)
            rec["frames"] = (rec["frames"][0], last)
            data = out.data
            spread = data.get("rim_hull_spread_px")
            rec["dilates"].append(
                {
                    "status": out.status.value,
                    "message": out.message,
                    "moved_m": [data.get("left_moved_m"), data.get("right_moved_m")],
                    "stopped_on": [data.get("left_stopped_on"), data.get("right_stopped_on")],
                    "ready_before": ready_before,
                    "ring_before": before,
                    "ring_spread": None if spread is None else spread / b.calibration.max_rim_hull_px,
                    "ring_after": _ring(b),
                    "A_CH_before": a_before,
                    "A_CH_after": m.hull_area_ratio,
                    "E_CH_after": m.elongation if math.isfinite(m.elongation) else None,
                    "ready_after": _ready(m),
                    "standing": _standing(b),
                }
            )
            if out.status is not OutcomeStatus.DONE or not m.valid:
                break
            if insert and _ready(m):
                rec["insertion"] = _insert(b, runner, seg, m)
                rec["frames"] = (rec["frames"][0], rec["insertion"].pop("after"))
                break
    except Exception as e:  # a fault or a point the opening no longer gives: keep the rounds so far
        rec["error"] = f"{type(e).__name__}: {e}"
    return rec


def _line(rec: dict[str, Any]) -> str:
    parts = [f"seed {rec['seed']:2d}: A_CH {rec['A_CH_initial']:.2f}, ring {rec['ring_initial']:.2f}"]
    for d in rec["dilates"]:
        if d["ring_spread"] is None:
            parts.append(f"Dilate {d['status']}: {d['message']}")
            continue
        mv = "/".join(f"{(x or 0) * 100:.1f}" for x in d["moved_m"])
        why = "/".join(s or "-" for s in d["stopped_on"])
        parts.append(
            f"Dilate{' (ready before)' if d['ready_before'] else ''}: fingers {mv} cm ({why});"
            f" ring {d['ring_before']:.2f} -> {d['ring_spread']:.2f} spread -> {d['ring_after']:.2f} after;"
            f" A_CH {d['A_CH_before']:.2f} -> {d['A_CH_after']:.2f}{'' if d['standing'] else '; fell over'}"
        )
    if "insertion" in rec:
        ins = rec["insertion"]
        aim = "/".join(f"{d:+.1f}" for d in ins["inside_ring_cm"])
        push = "/".join(f"{f:.1f}" for f in ins["peak_push_n"] or [])
        cover = "/".join("-" if c is None else f"{c:.0%}" for c in ins["handle_cover"])
        head = (
            f"Insert (A_CH {ins['A_CH']:.2f}) {ins['status']}: aims {aim} cm inside the rim"
            f" (radius {ins['object_radius_cm']:.0f}), under handle {cover}, push {push} N"
        )
        parts.append(
            f"{head}{'; ' + ins['message'] if ins['message'] else ''}; {ins['in_bag']}/{ins['objects']} in the bag,"
            f" bag moved {ins['bag_moved_cm']:.0f} cm"
            + ("" if ins["standing"] else ", fell over")
            + ("" if abs(ins["bag_moved_cm"]) < 60 else " (off the table?)")
        )
    if "error" in rec:
        parts.append(f"stopped: {rec['error']}")
    return " | ".join(parts)


def _insert_summary(recs: list[dict[str, Any]]) -> str:
    every = [r["insertion"] for r in recs if "insertion" in r]
    if not every:
        return "no opening got ready: nothing inserted"
    early = sum(i["status"] != OutcomeStatus.DONE.value for i in every)
    aims = [d for i in every for d in i["inside_ring_cm"]]
    covers = [c for i in every for c in i["handle_cover"] if c is not None]
    clear = sum(d >= OBJECT_RADIUS * 100 for d in aims)
    text = (
        f"{len(every)} insertions ({early} ended before the last object): aims a median"
        f" {statistics.median(aims):.1f} cm inside the rim's edge loop, {clear}/{len(aims)} at least the object's"
        f" radius ({OBJECT_RADIUS * 100:.0f} cm) inside"
    )
    if covers:
        text += f"; footprints a median {statistics.median(covers):.0%} under a handle"
    return text + (
        f"; {sum(i['in_bag'] for i in every)}/{sum(i['objects'] for i in every)} objects in"
        f" the bag, bag moved a median {statistics.median(i['bag_moved_cm'] for i in every):.0f} cm, fell over"
        f" {sum(not i['standing'] for i in every)}"
    )


def _summary(recs: list[dict[str, Any]]) -> str:
    every = [d for r in recs for d in r["dilates"]]
    ds = [d for d in every if d["status"] == OutcomeStatus.DONE.value and d["ring_spread"] is not None]
    failed = len(every) - len(ds)
    if not ds:
        return f"no Dilate ran to the end ({failed} failed or refused)"
    med = statistics.median
    travel = med(sum(x or 0 for x in d["moved_m"]) / 2 for d in ds) * 100
    kept = [d["ring_after"] - d["ring_before"] for d in ds]
    gained = [d["ring_spread"] - d["ring_before"] for d in ds]
    t = PAPER.thresholds
    return (
        f"{len(ds)} Dilates done ({failed} failed or refused; {sum(d['ready_before'] for d in ds)} started on an"
        f" opening the tree would not dilate): median finger travel {travel:.1f} cm; ring"
        f" {med(d['ring_before'] for d in ds):.2f} before, {med(gained):+.2f} at the spread (median),"
        f" {med(kept):+.2f} kept after (mean {statistics.fmean(kept):+.3f}); A_CH change mean"
        f" {statistics.fmean(d['A_CH_after'] - d['A_CH_before'] for d in ds):+.3f}; ready for insertion"
        f" (A_CH >= {t.A2}, E_CH <= {t.E2}) after {sum(d['ready_after'] for d in ds)}; fell over"
        f" {sum(not d['standing'] for d in ds)}"
    )


def _in_range(kind: type, low: float, high: float):
    def parse(text: str) -> Any:
        value = kind(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text} is outside [{low}, {high}]")
        return value

    return parse


def main(argv: list[str] | None = None) -> int:
    """Run the probe; 0 when at least one seed ran, 1 otherwise."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=_in_range(int, 1, 10_000), default=10)
    parser.add_argument("--first-seed", type=_in_range(int, 0, 2**31), default=0)
    parser.add_argument("--rounds", type=_in_range(int, 1, 50), default=1, help="Rotate + Dilate pairs per seed")
    torque = PAPER.dilate.torque_limit
    parser.add_argument("--torque-limit", type=_in_range(float, 0.0, 5.0), default=torque, help="N m")
    parser.add_argument("--distance", type=_in_range(float, 0.0, 0.3), default=PAPER.dilate.distance, help="d (m)")
    parser.add_argument("--bag", default="train1")
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="backend option")
    parser.add_argument("--insert", action="store_true", help="insert the objects once the opening is ready")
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
    setup += ", insert when ready" if args.insert else ""
    print(f"bag {args.bag}, options {args.option or 'none'}, {setup}")
    recs: list[dict[str, Any]] = []
    missing = 0
    try:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            t0 = time.perf_counter()
            try:
                rec = probe_seed(b, seed, args.rounds, args.torque_limit, args.distance, args.insert)
            except TierMismatchError as e:  # no tier-1 state at rest for this seed
                print(f"seed {seed:2d}: no tier-1 state: {e}", flush=True)
                missing += 1
                continue
            recs.append(rec)
            print(f"{_line(rec)}  [{time.perf_counter() - t0:.0f} s]", flush=True)
    finally:
        b.close()
    print(_summary(recs) + (f"; {missing} seeds without a tier-1 state" if missing else ""))
    if args.insert:
        print(_insert_summary(recs))
    if args.out is not None and recs:
        args.out.mkdir(parents=True, exist_ok=True)
        rows = []
        for r in recs:
            row = [_caption(r["frames"][0], f"seed {r['seed']} before"), _caption(r["frames"][1], "after")]
            if args.insert:
                aim = r["insertion"].pop("image") if "insertion" in r else np.zeros((0, 0, 3), np.uint8)
                row.append(_caption(aim, "aims" if aim.size else "not inserted", row[0].shape))
            rows.append(np.hstack(row))
        cv2.imwrite(str(args.out / "dilate_probe.png"), np.vstack(rows))
        for r in recs:
            del r["frames"]
        settings = {"bag": args.bag, "options": args.option, "torque_limit": args.torque_limit}
        settings |= {"distance": args.distance, "rounds": args.rounds, "insert": args.insert}
        report = {"argv": sys.argv[1:] if argv is None else list(argv), "settings": settings, "seeds": recs}
        (args.out / "dilate_probe.json").write_text(json.dumps(report, indent=1, allow_nan=False))
        print(f"wrote {args.out / 'dilate_probe.json'} and {args.out / 'dilate_probe.png'}")
    return 0 if recs else 1


if __name__ == "__main__":
    raise SystemExit(main())
