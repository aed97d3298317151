"""Speed of the perception U-Net on the CPU (goal: <= 20 ms a frame on one core at 160 x 120).

For each width (depth 4 unless ``--depth``), at the frame size ``--size`` (default 160x120,
the simulator's perception resolution):

* **ms/frame**: median over ``--frames`` calls of ``predict`` on a frame of ``--size``, one
  torch thread (what the ``unet`` plugin uses), after warm-up;
* **train s/batch**: median seconds of a training step (forward, soft Dice, backward,
  Adam) on a batch of 8 frames, ``--train-threads`` threads;
* **params** and **MB** of the saved ``model.pt``;
* with ``--iou SECONDS``: each width trained for that much process CPU time on a synthetic
  dataset of ``--size`` (``tests/perception/synthetic.py``: drawn bags, not the simulator),
  and the validation rim + handle IoU it reached, and that IoU per CPU-second.

Run: ``python benchmarks/perception_speed.py [--widths 4 8 16] [--size 320x240] [--iou 60]`` (a table;
no pass/fail).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autobag_bt.perception.dataset import Dataset, split  # noqa: E402
from autobag_bt.perception.evaluate import evaluate_dataset  # noqa: E402
from autobag_bt.perception.train import padded_logits, to_batch  # noqa: E402
from autobag_bt.perception.unet import (  # noqa: E402
    Architecture,
    UNet,
    pad_to_multiple,
    parameter_count,
    predict,
    save_weights,
    soft_dice_loss,
    to_input,
)
from autobag_bt.robot.options import parse_size  # noqa: E402
from tests.perception.synthetic import write_dataset  # noqa: E402

SIZE = (160, 120)


def frame_size(text: str) -> tuple[int, int]:
    """``WxH`` as ``(W, H)``."""
    try:
        w, h = parse_size(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WxH, e.g. 320x240") from None
    if not (16 <= w <= 1280 and 16 <= h <= 960):
        raise argparse.ArgumentTypeError(f"{text!r} is out of range; valid: 16x16 to 1280x960")
    return w, h


def inference_ms(net: UNet, frames: int) -> float:
    w, h = net.arch.input_size
    rgb = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)
    torch.set_num_threads(1)
    for _ in range(5):
        predict(net, rgb)
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        predict(net, rgb)
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def train_step_s(net: UNet, threads: int, steps: int = 8) -> float:
    torch.set_num_threads(threads)
    rng = np.random.default_rng(0)
    w, h = net.arch.input_size
    x = to_input(rng.integers(0, 255, (8, h, w, 3), dtype=np.uint8), net.arch)
    x, _ = pad_to_multiple(x, 2**net.arch.depth)
    y = torch.from_numpy(rng.integers(0, 4, (8, x.shape[2], x.shape[3]))).long()
    opt = torch.optim.Adam(net.parameters(), lr=5e-4, weight_decay=1e-6)
    net.train()
    times = []
    for _ in range(steps + 2):
        t = time.perf_counter()
        loss = soft_dice_loss(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    net.eval()
    return statistics.median(times[2:])


def iou_after(
    width: int, depth: int, size: tuple[int, int], cpu_seconds: float, data: Path, threads: int
) -> tuple[float, float, int]:
    """Train on ``data`` for ``cpu_seconds`` of process CPU time; (val rim+handle IoU, CPU s, steps)."""
    torch.set_num_threads(threads)
    ds = Dataset(data)
    train, val = split(ds.entries)
    rgb = np.stack([ds.load(e).rgb for e in train])
    labels = np.stack([ds.load(e).labels for e in train])
    torch.manual_seed(0)
    net = UNet(Architecture(width=width, depth=depth, input_size=size))
    opt = torch.optim.Adam(net.parameters(), lr=5e-4, weight_decay=1e-6)
    g = torch.Generator().manual_seed(0)
    t0, steps = time.process_time(), 0
    net.train()
    while time.process_time() - t0 < cpu_seconds:
        idx = torch.randperm(len(rgb), generator=g)[:8].tolist()
        x, y = to_batch(rgb, labels, idx)
        loss = soft_dice_loss(padded_logits(net, x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        steps += 1
    used = time.process_time() - t0
    net.eval()
    report = evaluate_dataset(lambda f: predict(net, f), ds, val)["labels"]
    return report.score, used, steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--widths", type=int, nargs="+", default=[4, 8, 16])
    p.add_argument("--depth", type=int, default=4)
    p.add_argument("--size", type=frame_size, default=SIZE, metavar="WxH", help="frame size (default 160x120)")
    p.add_argument("--frames", type=int, default=50)
    p.add_argument("--train-threads", type=int, default=1)
    p.add_argument("--iou", type=float, default=0.0, metavar="SECONDS", help="CPU seconds of training per width")
    args = p.parse_args()
    data = None
    tmp = tempfile.TemporaryDirectory()
    if args.iou > 0:
        data = write_dataset(Path(tmp.name) / "data", states=80, size=args.size)
    print(f"frame {args.size[0]} x {args.size[1]}")
    head = "| width | depth | params | MB | ms/frame (1 thread) | train s/batch of 8 |"
    if data is not None:
        head += " val rim+handle IoU | CPU s | IoU per CPU-minute |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for w in args.widths:
        torch.manual_seed(0)
        net = UNet(Architecture(width=w, depth=args.depth, input_size=args.size)).eval()
        path = Path(tmp.name) / f"w{w}.pt"
        save_weights(path, net)
        row = (
            f"| {w} | {args.depth} | {parameter_count(net):,} | {path.stat().st_size / 1e6:.2f} | "
            f"{inference_ms(net, args.frames):.1f} | {train_step_s(net, args.train_threads):.3f} |"
        )
        if data is not None:
            iou, used, steps = iou_after(w, args.depth, args.size, args.iou, data, args.train_threads)
            row += f" {iou:.3f} ({steps} steps) | {used:.0f} | {60 * iou / used:.3f} |"
        print(row, flush=True)
    tmp.cleanup()


if __name__ == "__main__":
    main()
