"""Stage 1 in isolation: Compress then Flip from seeded tier-2 states, and a crushed bag hung by a handle.

Usage: python benchmarks/stage1_probe.py [--seeds 10] [--first-seed 0] [--tier 2] [--bag train1]
       [--option KEY=VALUE ...] [--set MODULE.NAME=VALUE ...] [--workers 2] [--out DIR]

Each seed is reset to its tier state (at rest), then it runs what Stage 1 does after a
large enough bag (S >= S1): a Compress at the bottom's centre (the paper's k_c, alpha),
then a Flip from the bag's ends (the paper's alpha; a Recenter first when the bag's
centre is off the table's by more than the recentre guard's distance), all aimed from the simulator's
ground truth (:mod:`sim.demo`). After each it records the opening's normal z (1: mouth
up, -1: mouth down), the bottom cap's mean height (the cap flattened on the table is
near 0), the smallest edge length over its rest length (how far the walls crumpled), and
after the Flip the oracle's S, A_CH, E_CH and whether they make an upward opening (A_CH
>= A1 and E_CH <= E1, the tree's test). Then the bag is grasped at a handle's centre,
lifted to 0.75 m and held 2 s: the hanging length (highest vertex minus lowest) over the
bag's flat length says whether the crushed film unfolds when it is pulled by its own weight.

It prints one line per seed and a summary (the issue's Stage 1 numbers: how many seeds
reach an upward opening, how many Flips turn the mouth up, the hanging length), and the
real-time factor over all of it. With ``--out`` it writes ``stage1_probe.json`` and
``stage1_probe.png`` (per seed, the overhead frames at the reset, after Compress, after
Flip and hanging). A film variant is one ``--option`` away (``--option compression_yield=0``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.registry import load_backend
from sim.backend import MujocoBackend
from sim.demo import demo_primitive, handle_centre, pixel_of
from sim.episode.reset import TierMismatchError
from sim.physics.arms import tool_frame
from sim.skills.base import SkillContext

HANG_HEIGHT = 0.75
"""Height (m) the handle is lifted to for the hanging test."""
FLIP_LIFT = 0.0
"""Flip's lift height (m) if set (``--set __main__.FLIP_LIFT=0.1``; 0: the paper parameters')."""
HANG_HOLD = 2.0
"""Time (s) the bag hangs before it is measured."""


def _state(b: MujocoBackend) -> dict[str, Any]:
    """Normal z, bottom cap height, smallest edge ratio and the oracle's metrics now."""
    x = b.positions()
    mesh = b.scene.mesh
    st = b.physics.bag_state(*b.resolution)
    e = mesh.edges()
    rest = np.linalg.norm(mesh.points[e[:, 0]] - mesh.points[e[:, 1]], axis=1)
    now = np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1)
    ob = b.observe(ground_truth=True)
    m = compute_metrics(Segmentation(labels=ob.labels, index=ob.index), b.calibration)
    t = PAPER.thresholds
    return {
        "normal_z": round(float(st["opening_normal"][2]), 3),
        "bottom_z": round(float(x[mesh.bottom, 2].mean()), 3),
        "edge_min": round(float((now / rest).min()), 3),
        "edge_p05": round(float(np.percentile(now / rest, 5)), 3),
        "S": round(float(m.area_ratio), 3),
        "A_CH": round(float(m.hull_area_ratio), 3) if m.valid else None,
        "E_CH": round(float(m.elongation), 2) if m.valid else None,
        "upward": m.opening(t.A1, t.E1),
        "rgb": ob.rgb,
    }


def hang(b: MujocoBackend) -> float:
    """Grasp handle 0 at its centre, lift it to :data:`HANG_HEIGHT`, hold; hanging length over flat length."""
    ctx = SkillContext(scene=b.scene, ctl=b.ctl, grippers=b.grippers, camera=b.camera)
    b.physics.set_phase("Shake")
    b.ctl.begin(None)
    xy = ctx.xy(pixel_of(b, handle_centre(b, 0)))
    arm = ctx.arm_for(xy)
    ctx.grasp({arm: (xy, tool_frame(ctx.outward(xy), math.pi / 2))})
    g = b.grippers[arm]
    ctx.go(arm, np.array([g.pos[0], g.pos[1], HANG_HEIGHT]), speed=0.3)
    b.ctl.wait(HANG_HOLD)
    z = b.positions()[:, 2]
    return float((z.max() - z.min()) / b.spec.flat_length)


def _patch(constants: list[str]) -> None:
    """Set module constants ``module.NAME=VALUE`` (a float), for skill variants."""
    import importlib

    for c in constants:
        name, value = c.split("=", 1)
        mod, attr = name.rsplit(".", 1)
        module = importlib.import_module(mod)
        if not hasattr(module, attr):
            raise SystemExit(f"--set {c}: {mod} has no {attr}")
        setattr(module, attr, float(value))


def probe_seed(options: list[str], bag: str, tier: int, seed: int, constants: list[str] = ()) -> dict[str, Any]:
    """One seed: reset, Compress, Flip, hang (a fresh backend, so seeds can run in parallel).

    A seed whose physics fails outside a primitive (the primitives report their own
    faults) is recorded with ``error`` set rather than ending the whole probe.
    """
    _patch(list(constants))
    try:
        return _probe_seed(options, bag, tier, seed)
    except Exception as e:
        return {"seed": seed, "error": f"crashed: {type(e).__name__}: {e}"}


def _probe_seed(options: list[str], bag: str, tier: int, seed: int) -> dict[str, Any]:
    opts = dict(o.split("=", 1) for o in options)
    b = load_backend("mujoco", bag=bag, **opts)
    assert isinstance(b, MujocoBackend)
    rec: dict[str, Any] = {"seed": seed}
    wall0 = time.perf_counter()
    sim0 = 0.0
    try:
        b.reset(seed=seed, tier=tier)
    except TierMismatchError as e:
        rec["error"] = f"no tier-{tier} state: {e}"
        b.close()
        return rec
    sim0 = float(b.scene.data.time)
    wall_run = time.perf_counter()
    runner = PrimitiveExecutor(b, threaded=False)
    frames = []
    s0 = _state(b)
    frames.append(s0.pop("rgb"))
    rec["reset"] = s0
    for kind in ("Compress", "Flip"):
        if kind == "Flip" and np.linalg.norm(b.positions()[:, :2].mean(axis=0)) > PAPER.thresholds.off_centre:
            # The tree's recentre guard: an off-centre bag is recentred before the next action.
            rec["recentred"] = runner.run(demo_primitive(b, "Recenter")).status.value
        fields = {"lift_height": FLIP_LIFT} if kind == "Flip" and FLIP_LIFT else {}
        out = runner.run(demo_primitive(b, kind, **fields))
        s = _state(b)
        frames.append(s.pop("rgb"))
        s["status"] = out.status.value
        if out.status is not OutcomeStatus.DONE:
            s["message"] = out.message
        rec[kind.lower()] = s
    try:
        rec["hang"] = round(hang(b), 3)
    except Exception as e:  # a missed grasp or a fault: no hanging length for this seed
        rec["hang"] = None
        rec["hang_error"] = f"{type(e).__name__}: {e}"
    frames.append(b.observe().rgb)
    sim = float(b.scene.data.time) - sim0
    rec["rtf"] = round(sim / max(1e-9, time.perf_counter() - wall_run), 3)
    rec["wall_s"] = round(time.perf_counter() - wall0, 1)
    rec["frames"] = frames
    b.close()
    return rec


def _line(r: dict[str, Any]) -> str:
    if "error" in r:
        return f"seed {r['seed']}: {r['error']}"
    c, f = r["compress"], r["flip"]
    return (
        f"seed {r['seed']}: reset nz {r['reset']['normal_z']:+.2f} | Compress {c['status']} nz {c['normal_z']:+.2f} "
        f"bottom {c['bottom_z']:.3f} m edge min {c['edge_min']:.2f} p05 {c['edge_p05']:.2f} | Flip {f['status']} "
        f"nz {f['normal_z']:+.2f} A_CH {f['A_CH']} E_CH {f['E_CH']} upward {f['upward']} | hang {r['hang']} "
        f"{' recentred ' + r['recentred'] if 'recentred' in r else ''} | RTF {r['rtf']:.2f} ({r['wall_s']:.0f} s)"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--tier", type=int, default=2, choices=(1, 2, 3))
    ap.add_argument("--bag", default="train1")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--set", action="append", default=[], metavar="MODULE.NAME=VALUE", help="a skill constant")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    for o in a.option:
        if "=" not in o:
            ap.error(f"--option {o!r}: expected KEY=VALUE")
    _patch(a.set)
    load_backend("mujoco", bag=a.bag, **dict(o.split("=", 1) for o in a.option)).close()  # bad options: exit now
    seeds = range(a.first_seed, a.first_seed + a.seeds)
    t0 = time.perf_counter()
    recs = []
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        futs = [pool.submit(probe_seed, a.option, a.bag, a.tier, s, a.set) for s in seeds]
        for fut in futs:
            r = fut.result()
            print(_line(r), flush=True)
            recs.append(r)
    ok = [r for r in recs if "error" not in r]
    up = sum(r["flip"]["upward"] for r in ok)
    turned = sum(r["flip"]["normal_z"] > 0.5 for r in ok)
    down = sum(r["compress"]["normal_z"] < -0.5 for r in ok)
    hangs = [r["hang"] for r in ok if r["hang"] is not None]
    rtf = [r["rtf"] for r in ok]
    print(
        f"\n{len(ok)}/{len(recs)} seeds with a tier-{a.tier} state; after Compress mouth down (nz < -0.5) {down}; "
        f"after Flip mouth up (nz > 0.5) {turned}, upward opening (A_CH >= A1, E_CH <= E1) {up}; "
        f"hanging length {np.median(hangs) if hangs else float('nan'):.2f} median "
        f"({sum(h >= 0.8 for h in hangs)}/{len(hangs)} >= 0.8); RTF median {np.median(rtf) if rtf else 0:.2f}; "
        f"{time.perf_counter() - t0:.0f} s wall"
    )
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        rows = []
        for r in ok:
            ims = [cv2.resize(f[:, :, ::-1], (240, 180)) for f in r.pop("frames")]
            cv2.putText(ims[0], f"seed {r['seed']}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
            rows.append(np.hstack(ims))
        for r in recs:
            r.pop("frames", None)
        (a.out / "stage1_probe.json").write_text(json.dumps({"options": a.option, "seeds": recs}, indent=1))
        if rows:
            cv2.imwrite(str(a.out / "stage1_probe.png"), np.vstack(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
