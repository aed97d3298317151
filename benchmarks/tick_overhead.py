"""The tree's own overhead per tick, with instant skills (goal: under 1 ms).

Two numbers, both on ``trees/autobag.yaml`` over the scripted test backend:

* **running tick**: a tick while a primitive is in flight (the runner ticks at 50 Hz
  meanwhile). This is pure tree overhead: composites, decorators, the action leaf's poll.
* **decision tick**: a tick in which conditions look at a new frame, grasp points are
  chosen and the next primitive is started (instant skills, no threads). Includes the
  oracle segmentation and the metrics of a 256 x 256 frame.

Run: ``python benchmarks/tick_overhead.py`` (prints a table; no pass/fail).
"""

from __future__ import annotations

import statistics
import sys
import threading
import time
from pathlib import Path

import py_trees

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autobag_bt.robot.backend import CancelToken, Outcome, OutcomeStatus  # noqa: E402
from autobag_bt.tree.loader import load_tree  # noqa: E402
from tests.doubles import ScriptedBackend, bag_states, make_context  # noqa: E402

TREE = ROOT / "trees" / "autobag.yaml"
LOOP = {"Shake": "flat", "Compress": "flat", "Flip": "sideways", "Rotate": "upward", "Dilate": "upward"}


class HeldBackend(ScriptedBackend):
    """Executes only when released, so ticks can be timed while a primitive runs."""

    def __init__(self) -> None:
        super().__init__(bag_states(), "crumpled", transitions=LOOP)
        self.release = threading.Event()

    def execute(self, primitive, cancel: CancelToken) -> Outcome:
        while not (self.release.is_set() or cancel.cancelled):
            time.sleep(0.0005)
        self.release.clear()
        return super().execute(primitive, cancel) if not cancel.cancelled else Outcome(OutcomeStatus.CANCELLED)


def running_ticks(n: int = 2000) -> list[float]:
    backend = HeldBackend()
    ctx = make_context(backend, threaded=True)
    tree = py_trees.trees.BehaviourTree(load_tree(str(TREE)))
    tree.setup(context=ctx)
    tree.tick()  # starts the first primitive, which now waits for release
    times = []
    for _ in range(n):
        t = time.perf_counter()
        tree.tick()
        times.append(time.perf_counter() - t)
    tree.interrupt()
    ctx.executor.close()
    return times


def decision_ticks(trials: int = 20) -> tuple[list[float], int]:
    times: list[float] = []
    actions = 0
    for seed in range(trials):
        backend = ScriptedBackend(bag_states(), "crumpled", transitions=dict(LOOP))
        ctx = make_context(backend, threaded=False, seed=seed)
        tree = py_trees.trees.BehaviourTree(load_tree(str(TREE)))
        tree.setup(context=ctx)
        while tree.root.status not in (py_trees.common.Status.SUCCESS, py_trees.common.Status.FAILURE):
            before = len(backend.executed)
            t = time.perf_counter()
            tree.tick()
            times.append((time.perf_counter() - t) / max(1, len(backend.executed) - before))
        actions += len(backend.executed)
    return times, actions


def _row(name: str, xs: list[float]) -> str:
    ms = sorted(x * 1e3 for x in xs)
    p99 = ms[int(0.99 * (len(ms) - 1))]
    return f"{name:<34} {len(ms):>6} {statistics.median(ms):>9.3f} {statistics.mean(ms):>9.3f} {p99:>9.3f}"


def main() -> None:
    print(f"{'tree ' + TREE.name:<34} {'ticks':>6} {'median':>9} {'mean':>9} {'p99':>9}   (ms)")
    print(_row("running tick (primitive in flight)", running_ticks()))
    dec, n = decision_ticks()
    print(_row("decision tick, per primitive started", dec))
    print(f"({n} primitives over 20 scripted trials to the formal lift)")


if __name__ == "__main__":
    main()
