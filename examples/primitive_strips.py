"""Before/after overhead frames of every primitive, one PNG strip each.

Each primitive runs physically on a seeded scene that suits it (a lying bag for the
Stage 1 primitives and Pin-Pull, a standing bag with a small opening for Dilate and
insertion), aimed from the simulator's ground truth (:mod:`sim.demo`). A strip shows
the overhead RGB frame before and after, and the outcome.

    python examples/primitive_strips.py [--out strips] [--bag train1] [--seed 0] [--size 320x240] [--only Shake Flip]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np

from autobag_bt.primitives import Arm
from autobag_bt.robot.backend import CancelToken
from sim.backend import MujocoBackend
from sim.config import MujocoConfig
from sim.demo import demo_primitive
from sim.render.overhead import SceneRenderer

PLAN: tuple[tuple[str, int, dict], ...] = (
    ("Recenter", 2, {}),
    ("Rotate", 2, {}),
    ("Shake", 3, {}),
    ("Fold", 2, {}),
    ("Compress", 2, {}),
    ("Flip", 2, {}),
    ("Dilate", 1, {}),
    ("InsertObjects", 0, {}),
    ("PinPull", 2, {"pull_arm": Arm.LEFT}),
    ("Lift", 2, {}),
)
"""(primitive, tier of the scene it starts from (0: the bag standing wide open), field overrides)."""


def _label(img: np.ndarray, text: str) -> np.ndarray:
    out = img.copy()
    cv2.putText(out, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def main() -> None:
    """Write the strips."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="strips")
    ap.add_argument("--bag", default="train1")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="320x240", help="frame size WxH")
    ap.add_argument("--only", nargs="*", default=None, help="primitive names to run (default: all)")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    b = MujocoBackend(MujocoConfig(bag=args.bag))
    for kind, tier, fields in PLAN:
        if args.only and kind not in args.only:
            continue
        b.reset(seed=args.seed, tier=max(tier, 1))
        if tier == 0:  # opened as wide as it goes (the rest shape), as AutoBag has it before insertion
            x = b.scene.rest.copy()
            x[:, 2] += b.spec.radius + 5e-4
            b.scene.set_positions(x)
            b.ctl.wait(0.5)
        if kind == "Lift":  # both handles held first, as AutoBag does
            for arm in (Arm.LEFT, Arm.RIGHT):
                b.execute(demo_primitive(b, "PinPull", pull_arm=arm), CancelToken())
        primitive = demo_primitive(b, kind, **fields)
        r = SceneRenderer(b.scene.model, b.scene.data, "overhead", w, h, seed=args.seed)
        before = r.rgb()
        outcome = b.execute(primitive, CancelToken())
        after = r.rgb()
        r.close()
        sim_t = outcome.data.get("sim_time_s", 0.0)
        strip = np.hstack(
            [_label(before, f"{kind}: before"), _label(after, f"after: {outcome.status.value}, {sim_t:.1f} s")]
        )
        path = out_dir / f"{kind.lower()}.png"
        cv2.imwrite(str(path), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
        print(f"{path}: {outcome.status.value} {outcome.message}")
    b.close()


if __name__ == "__main__":
    main()
