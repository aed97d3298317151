"""Speed of the MuJoCo backend: simulated seconds per wall second, render time, primitive wall time.

Runs every primitive once, physically, on seeded scenes (the paper's appendix values
unless ``--quick``), and prints per primitive: outcome, simulated and wall time, their
ratio (the real-time factor, RTF), the physics step and whether self-collision was on;
then the RTF over the whole sequence and the time of an RGB + UV frame pair at the
perception resolution. Numbers depend on the machine and on what else runs on it.

    python benchmarks/sim_speed.py [--bag train1] [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")


import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.primitives import Arm
from autobag_bt.robot.backend import CancelToken
from sim.backend import MujocoBackend
from sim.config import MujocoConfig
from sim.demo import bag_centre, demo_primitive, hold_handles, opening_axes, opening_pixel
from sim.render.overhead import SceneRenderer

OPENING = ("Recenter", "Rotate", "Shake", "Fold", "Compress", "Flip")
"""Run on a bag lying sideways (tier 2)."""


def _row(name: str, out, wall: float) -> tuple[float, float]:
    d = out.data
    sim_t = float(d.get("sim_time_s", 0.0))
    rtf = sim_t / wall if wall > 0 else float("nan")
    print(
        f"{name:14s} {out.status.value:15s} sim {sim_t:6.2f} s  wall {wall:6.2f} s  RTF {rtf:5.2f}  "
        f"self-collision {'on ' if d.get('self_collision') else 'off'}"
    )
    return sim_t, wall


def main() -> None:
    """Run the benchmark and print the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default="train1")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="k_s = k_c = 1 (shorter Shake and Compress)")
    args = ap.parse_args()
    fields = {"Shake": {"repetitions": 1}, "Compress": {"repetitions": 1}} if args.quick else {}

    b = MujocoBackend(MujocoConfig(bag=args.bag))
    total_sim = total_wall = 0.0
    t0 = time.perf_counter()
    b.reset(seed=args.seed, tier=2)
    reset_wall = time.perf_counter() - t0
    print(f"bag {args.bag}, seed {args.seed}: reset (tier 2, {b.scene.mesh.nvert} vertices) {reset_wall:.2f} s wall")
    for kind in OPENING:
        if np.linalg.norm(bag_centre(b)) > PAPER.thresholds.off_centre:  # as the tree does; not counted
            t = time.perf_counter()
            out = b.execute(demo_primitive(b, "Recenter"), CancelToken())
            s, w = _row("(Recenter)", out, time.perf_counter() - t)
            total_sim += s
            total_wall += w
        p = demo_primitive(b, kind, **fields.get(kind, {}))
        t = time.perf_counter()
        out = b.execute(p, CancelToken())
        s, w = _row(kind, out, time.perf_counter() - t)
        total_sim += s
        total_wall += w

    # Stage 2 and insertion on a standing bag with a small opening (tier 1).
    b.reset(seed=args.seed, tier=1)
    for kind in ("Dilate", "InsertObjects"):
        p = demo_primitive(b, kind)
        if kind == "InsertObjects":
            c, _, _ = opening_axes(b)
            p = type(p)(targets=(opening_pixel(b, c),))
        t = time.perf_counter()
        out = b.execute(p, CancelToken())
        s, w = _row(kind, out, time.perf_counter() - t)
        total_sim += s
        total_wall += w

    # Pin-Pull and Lift on a lying bag, whose handles lie where table-height grasps reach.
    b.reset(seed=args.seed, tier=2)
    for arm in (Arm.LEFT, Arm.RIGHT):
        t = time.perf_counter()
        out = b.execute(demo_primitive(b, "PinPull", pull_arm=arm), CancelToken())
        s, w = _row(f"PinPull {arm.value}", out, time.perf_counter() - t)
        total_sim += s
        total_wall += w
    if not all(g.grasp is not None for g in b.grippers.values()):
        hold_handles(b)
    t = time.perf_counter()
    out = b.execute(demo_primitive(b, "Lift"), CancelToken())
    s, w = _row("Lift", out, time.perf_counter() - t)
    total_sim += s
    total_wall += w
    print(f"sequence: {total_sim:.1f} s simulated in {total_wall:.1f} s wall: RTF {total_sim / total_wall:.2f}")

    # Rendering at the perception resolution: one RGB + UV pair (and the labels, for the oracle).
    w_, h_ = b.resolution
    r = SceneRenderer(b.scene.model, b.scene.data, "overhead", w_, h_, seed=0)
    n = 50
    r.rgb()
    t = time.perf_counter()
    for _ in range(n):
        r.rgb()
        r.uv()
    pair = (time.perf_counter() - t) / n
    t = time.perf_counter()
    for _ in range(n):
        r.render_all()
    triple = (time.perf_counter() - t) / n
    r.close()
    print(f"render {w_}x{h_}: RGB + UV pair {pair * 1e3:.1f} ms, RGB + UV + labels {triple * 1e3:.1f} ms")
    b.close()


if __name__ == "__main__":
    main()
