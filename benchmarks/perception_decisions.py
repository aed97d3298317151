"""How often the tree's opening conditions decide the same on a model's map as on the truth.

IoU says how many pixels a model gets right; the tree only ever asks two questions of a
frame: *is there an upward opening* (:class:`~autobag_bt.tree.leaves.conditions.UpwardOpening`,
A_CH >= A1 and E_CH <= E1) and *is the opening ready* (``OpeningReady``, A_CH >= A2 and
E_CH <= E2), both on the rim's convex hull. For every frame of a dataset this asks them of
the model's map and of the simulator's ground truth (the UV labels where a frame has
none) through :class:`~autobag_bt.perception.decisions.DecisionTally`, with the bag's own
normalisers (those the samples record, else the MuJoCo backend's
:attr:`~sim.backend.MujocoBackend.calibration`), and prints for each question how often
the two agree, how often the model says yes where the truth says no (false yes: the tree
moves on too early) and the reverse (false no: the tree keeps working an opening that is
there), the balanced agreement ``train --select decisions`` ranks epochs by, and the
median A_CH and E_CH of both.

``--rim-bias B`` adds B to the rim's logit before the arg-max (a threshold shift toward
the rim, to measure how the decisions move with it; the plugin has no such option).

Run: ``python benchmarks/perception_decisions.py MODEL DATA [--split val|all] [--rim-bias B] [--json OUT]``
(a table; no pass/fail). MODEL is a model directory or ``model.pt``; ``--split val`` (the
default for a training set) takes the model's validation bag states.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autobag_bt.perception.dataset import Dataset, split  # noqa: E402
from autobag_bt.perception.decisions import DESCRIPTIONS, DecisionTally  # noqa: E402
from autobag_bt.perception.learned import read_card, weights_path  # noqa: E402
from autobag_bt.perception.segmentation import SegClass  # noqa: E402
from autobag_bt.perception.unet import load_weights, predict  # noqa: E402
from autobag_bt.robot.backend import BagCalibration  # noqa: E402


def _calibration(bag: str) -> BagCalibration:
    from sim.backend import MujocoBackend
    from sim.config import MujocoConfig

    return MujocoBackend(MujocoConfig(bag=bag)).calibration


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("data", type=Path)
    ap.add_argument("--split", choices=("val", "all"), default=None, help="default: val for a training set, else all")
    ap.add_argument("--rim-bias", type=float, default=0.0, help="added to the rim logit (default 0: the plugin's map)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    weights = weights_path(args.model)
    net = load_weights(weights)
    card = read_card(weights)
    data = Dataset(args.data)
    purpose = data.info.get("collection", {}).get("purpose")
    which = args.split or ("all" if purpose == "evaluation" else "val")
    entries = data.entries
    if which == "val":
        entries = split(entries, card.get("training", {}).get("val_fraction", 0.2))[1]
    bias = {int(SegClass.RIM): args.rim_bias} if args.rim_bias else None
    calibrations = data.calibrations()
    tally = DecisionTally()
    rows: list[dict] = []
    for e in entries:
        if e.bag not in calibrations:  # collected before samples recorded it
            calibrations[e.bag] = _calibration(e.bag)
        s = data.load(e)
        truth = s.truth if s.truth is not None else s.labels
        mp, mt = tally.add(predict(net, s.rgb, bias), truth, calibrations[e.bag])
        rows.append({"truth": mt, "model": mp})
    shift = f", rim logit {args.rim_bias:+g}" if args.rim_bias else ""
    print(f"{weights} on {args.data} ({which}{shift}): {len(rows)} frames, bags {sorted(calibrations)}")
    out: dict = {"model": str(weights), "data": str(args.data), "split": which, "rim_bias": args.rim_bias}
    out |= {"frames": len(rows), "questions": {}, "balanced_agreement": tally.score}
    for q, res in tally.to_dict().items():
        out["questions"][DESCRIPTIONS[q]] = res
        rec = "n/a" if res["recall_of_yes"] is None else f"{res['recall_of_yes']:.2f}"
        print(
            f"  {DESCRIPTIONS[q]}: truth yes on {res['reference_yes']}/{len(rows)}; agree {res['agree']:.3f}; "
            f"model yes where truth no {res['false_yes']}, model no where truth yes {res['false_no']} "
            f"(recall of the truth's yes {rec})"
        )
    print(f"  balanced agreement over both questions: {tally.score:.3f}")
    for key, label in (("hull_area_ratio", "A_CH"), ("elongation", "E_CH")):
        both = [
            (getattr(r["truth"], key), getattr(r["model"], key)) for r in rows if r["truth"].valid and r["model"].valid
        ]
        if both:
            tm = statistics.median(b[0] for b in both)
            pm = statistics.median(b[1] for b in both)
            ratio = statistics.median(b[1] / b[0] for b in both if b[0] > 0)
            out[label] = {"truth_median": tm, "model_median": pm, "median_model_over_truth": ratio, "frames": len(both)}
            print(
                f"  {label}: median truth {tm:.3f}, model {pm:.3f}, median model/truth {ratio:.3f} ({len(both)} frames)"
            )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"written: {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
