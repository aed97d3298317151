"""Tree loading and opening metrics, timed (goals: a 61-node tree loads in well under 100 ms;
``compute_metrics`` on a 256 x 256 map under 1 ms).

Three numbers, best of ``--repeat`` runs each:

* **validate / load, 61 nodes**: ``validate_file`` and ``load_tree`` on a generated tree of
  61 nodes (a Sequence of 10 Selectors, each a guarded Rotate, an ``OpeningReady`` check and
  an inverted ``BagAreaBelow``, half of them through a subtree), all real node types.
* **validate / load, trees/autobag.yaml**: the shipped tree.
* **compute_metrics, 256 x 256**: S, A_CH and E_CH of one open-bag test map.

Run: ``python benchmarks/load_and_metrics.py`` (prints a table; no pass/fail). These were
timed tests once; on a loaded shared machine they failed while nothing was wrong.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autobag_bt.perception.metrics import compute_metrics  # noqa: E402
from autobag_bt.tree.loader import load_tree, validate_file  # noqa: E402
from tests import segmentations  # noqa: E402
from tests.big_tree import GROUPS, sixty_one_node_tree  # noqa: E402


def best_of(repeat: int, number: int, function: Callable[..., Any], *args: Any) -> float:
    """Best over ``repeat`` runs of the mean time (s) of ``number`` calls."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            function(*args)
        times.append((time.perf_counter() - start) / number)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per number (best is reported)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.yaml"
        sixty_one_node_tree(big)
        nodes = len(list(load_tree(big).iterate()))
        assert nodes == 6 * GROUPS + 1, nodes
        shipped = ROOT / "trees" / "autobag.yaml"
        seg, cal = segmentations.open_bag(rim_axes=(80, 50), margin=20), segmentations.calibration()
        compute_metrics(seg, cal)
        rows = [
            (f"validate_file, {nodes} nodes", best_of(args.repeat, 1, validate_file, big), "< 100 ms"),
            (f"load_tree, {nodes} nodes", best_of(args.repeat, 1, load_tree, big), "< 100 ms"),
            ("validate_file, trees/autobag.yaml", best_of(args.repeat, 1, validate_file, shipped), ""),
            ("load_tree, trees/autobag.yaml", best_of(args.repeat, 1, load_tree, shipped), ""),
            ("compute_metrics, 256 x 256 map", best_of(args.repeat, 50, compute_metrics, seg, cal), "< 1 ms"),
        ]
    print(f"| what | best of {args.repeat} (ms) | goal |")
    print("|---|---|---|")
    for name, seconds, goal in rows:
        print(f"| {name} | {seconds * 1e3:.2f} | {goal} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
