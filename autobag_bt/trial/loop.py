"""The loop that owns time: tick the tree until it ends, log everything, stop safely.

In dm_control's terms the backend is the physics, the tree is the task and
:class:`TrialLoop` is the environment. It ticks the tree (a primitive runs in a worker
thread meanwhile), writes the run log after every tick, and on Ctrl-C, an exception or
a time limit interrupts the tree (running primitives are cancelled), stops the robot
and still writes ``result.json``.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

import py_trees
from py_trees.common import Status

from autobag_bt.perception.metrics import BagMetrics, compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import Observation
from autobag_bt.robot.capabilities import MotionSource
from autobag_bt.robot.executor import ActionRecord
from autobag_bt.tree.context import Context
from autobag_bt.tree.display import dot_graph
from autobag_bt.trial.judge import Judge
from autobag_bt.trial.result import RunResult, RunStatus
from autobag_bt.trial.runlog import INTERRUPTED, RunLog
from autobag_bt.trial.signals import sigterm_as_keyboard_interrupt


def _safely(step: Callable[[], object]) -> None:
    """Run a clean-up step; report, but do not raise, its failure (the next steps must run).

    A second Ctrl-C during clean-up (people press it twice) cuts only that step short: the
    robot was already told to stop, and ``result.json`` must still be written.
    """
    try:
        step()
    except Exception as e:
        print(f"autobag-bt: clean-up step failed: {type(e).__name__}: {e}", file=sys.stderr)
    except KeyboardInterrupt:
        print("autobag-bt: Ctrl-C again: a clean-up step cut short, the result is still written", file=sys.stderr)


class TrialLoop:
    """Ticks a tree to its end against a context.

    Args:
        root: The tree's root (built, not yet set up).
        context: Backend and services.
        log: Where to write the run log; ``None`` writes nothing.
        period: Seconds between ticks while a primitive runs.
        time_limit: Wall-time limit (s); ``None`` for none.
        out: Stream for the terminal status line; ``None`` for silence.
        judge: Judges the trial in the paper's terms (needs a backend with ground
            truth); its verdict goes into ``result.json``.
    """

    def __init__(
        self,
        root: py_trees.behaviour.Behaviour,
        context: Context,
        *,
        log: RunLog | None = None,
        period: float = 0.02,
        time_limit: float | None = None,
        out: TextIO | None = sys.stderr,
        judge: Judge | None = None,
    ) -> None:
        self.tree = py_trees.trees.BehaviourTree(root)
        self.context = context
        self.log = log
        self.period = period
        self.time_limit = time_limit
        self.out = out
        self.judge = judge
        if judge is not None:
            context.executor.on_end.append(judge.on_action)
        self._last_line = ""
        if log is not None:
            log.follow(self.tree)
        context.on_frame.append(self._log_finished)
        context.observe_after_actions = log is not None

    def run(self, extra: dict[str, Any] | None = None) -> RunResult:
        """Run to the end and return the summary (also written as ``result.json``).

        Whatever ends the run (the tree, the time limit, Ctrl-C, SIGTERM, an exception),
        the tree is halted, the robot stopped and ``result.json`` written before this
        returns or re-raises. ``result.json`` is the run directory's last file, written
        (atomically) once the log's "end" event is written, the log closed and
        ``trial.mp4`` finalised: a run directory that holds it is complete, which a
        sweep's ``--resume`` relies on.
        """
        t0 = time.time()
        status, message = RunStatus.ERROR, "did not start"
        terminated = threading.Event()
        restore = sigterm_as_keyboard_interrupt(terminated)  # until the clean-up is done: a second cuts one step
        try:
            self.tree.setup(timeout=15.0, context=self.context)
            if self.log is not None:
                self.log.event("start", **(extra or {}))
                (self.log.dir / "tree.dot").write_text(dot_graph(self.tree.root).to_string())
                self._log_initial_frame()
            status, message = self._loop(t0, terminated)
        except KeyboardInterrupt:
            status, message = RunStatus.INTERRUPTED, "Ctrl-C or SIGTERM: tree halted, robot stopped"
        except BaseException as e:
            status, message = RunStatus.ERROR, f"{type(e).__name__}: {e}"
            raise
        finally:
            try:
                _safely(self._halt)
                _safely(self._log_last_frame)
                try:
                    result = self._result(status, message, time.time() - t0, extra)
                except KeyboardInterrupt:  # a second Ctrl-C while the verdict is drawn up: it is still written
                    result = self._result(status, message, time.time() - t0, extra)
                if self.log is not None:  # result.json last: its presence says every other file is complete
                    _safely(lambda: self.log.event("end", **result.to_dict()))
                    _safely(self.log.close)  # log.jsonl closed, trial.mp4 finalised
                    _safely(lambda: self.log.write_json("result.json", result.to_dict()))
                self._print(f"{status.value}: {message}", final=True)
            finally:
                restore()
        return result

    def _loop(self, t0: float, terminated: threading.Event) -> tuple[RunStatus, str]:
        while True:
            self.tree.tick()
            self._after_tick()
            if terminated.is_set():  # its KeyboardInterrupt was raised where Python ignores exceptions
                raise KeyboardInterrupt("SIGTERM")
            root_status = self.tree.root.status
            if root_status == Status.SUCCESS:
                gave_up = self.context.flags.gave_up
                if gave_up:
                    return RunStatus.GAVE_UP, f"tree ended after giving up: {gave_up}"
                return RunStatus.SUCCESS, "tree ended with SUCCESS"
            if root_status == Status.FAILURE:
                return RunStatus.FAILURE, "tree ended with FAILURE"
            if self.time_limit is not None and time.time() - t0 > self.time_limit:
                return RunStatus.TIMEOUT, f"wall-time limit of {self.time_limit:.0f} s reached"
            time.sleep(self.period)

    def _halt(self) -> None:
        """Halt every running node (``terminate(INVALID)``: cancels primitives) and stop the robot.

        ``BehaviourTree.interrupt`` only ends ``tick_tock`` loops; stopping the root is
        what halts the nodes.
        """
        active = self.context.executor.active
        try:
            if self.tree.root.status == Status.RUNNING:
                self.tree.root.stop(Status.INVALID)
        finally:
            self.context.executor.stop()
            if active is not None:
                active.wait(timeout=10.0)

    def _log_last_frame(self) -> None:
        """Log every action not yet logged, against a final frame (the state after the last action).

        Actions whose logging an interrupt cut short before their event was written are
        logged here; so are actions with no frame to show (the camera failed) and, with
        a null outcome, one still running after the halt.
        """
        try:
            if self.context.executor.active is None:
                self.context.invalidate()
                self.context.observation()  # on_frame logs the finished actions
        finally:
            self._log_finished()  # what on_frame could not (no frame was captured)
            if self.log is not None:
                for record in self.context.executor.records:
                    if not record.ended and not self.log.has_action(record.index):
                        self.log.action(record, None, None, None, error="still running when the run ended")
            self._after_tick()

    def _log_finished(self, _frame: object = None) -> None:
        """Log every finished action not yet in the log, in order, against the current frame.

        What is logged is what the run log wrote (:meth:`RunLog.has_action`), so an
        interrupt anywhere in here loses nothing: the next call (at the latest the final
        one, :meth:`_log_last_frame`) logs what is missing.
        """
        if self.log is None:
            return
        for record in self.context.executor.records:
            if not record.ended:
                break
            if not self.log.has_action(record.index):
                self._log_action(record)

    def _after_tick(self) -> None:
        if self.log is not None:
            self.log.tick(self.tree)
        records = self.context.executor.records
        counted = sum(r.counted for r in records)
        tip = self.tree.root.tip()
        state = f"actions {counted:2d}  " + (f"{tip.name} [{tip.status.value}] {tip.feedback_message}" if tip else "-")
        self._print(f"tick {self.tree.count:5d}  {state}", key=state)

    def _log_initial_frame(self) -> None:
        assert self.log is not None
        seg = self.context.segmentation()
        self.log.initial(self.context.observation(), seg, self.context.metrics(), self._bag_hull(seg))

    def _bag_hull(self, seg: Segmentation | None) -> BagMetrics | None:
        """The frame's metrics of the whole bag's hull, which ``source: bag`` checks test (AB-P), for the log.

        Logged for every tree, so that a report shows whichever hull the tree decided on;
        None where they cannot be had (the log must not end the trial).
        """
        calibration = self.context.calibration
        if seg is None or calibration is None:
            return None
        try:
            return compute_metrics(seg, calibration, self.context.params.plausibility, "bag")
        except Exception:
            return None

    def _log_action(self, record: ActionRecord) -> None:
        """Hand an ended action to the run log with the frame just captured after it.

        The event is written even when the frame, its metrics or the motion clip cannot
        be had (the event says why); an interrupt meanwhile goes on once it is written.
        """
        assert self.log is not None
        obs: Observation | None = None
        seg: Segmentation | None = None
        m: BagMetrics | None = None
        bag: BagMetrics | None = None
        motion: list[Any] = []
        error: str | None = None
        motion_error: str | None = None
        interrupt: KeyboardInterrupt | None = None
        try:
            obs = self.context.observation()  # the frame just captured after the action
            seg = self.context.segmentation()
            m = self.context.metrics()
            bag = self._bag_hull(seg)
        except KeyboardInterrupt as e:
            interrupt, error = e, INTERRUPTED
        except Exception as e:  # the log must not end the trial
            error = f"{type(e).__name__}: {e}"
        backend = self.context.backend
        if isinstance(backend, MotionSource):
            try:
                motion = backend.motion_frames()  # drained whether or not the log writes images
            except KeyboardInterrupt as e:
                interrupt, motion_error = interrupt or e, INTERRUPTED
            except Exception as e:  # the log must not end the trial
                motion_error = f"{type(e).__name__}: {e}"
        self.log.action(record, obs, seg, m, motion, error=error, motion_error=motion_error, bag_hull=bag)
        if interrupt is not None:
            raise interrupt

    def _result(self, status: RunStatus, message: str, duration: float, extra: dict[str, Any] | None) -> RunResult:
        records = self.context.executor.records
        extra = dict(extra or {})
        if self.judge is not None:
            extra.update(self.judge.verdict(self.context.flags, ended=status.ended).to_dict())
        return RunResult(
            status=status,
            ticks=self.tree.count,
            actions=sum(r.counted for r in records),
            actions_total=len(records),
            duration_s=duration,
            flags=dataclasses.replace(self.context.flags),
            message=message,
            extra=extra,
        )

    def _print(self, line: str, *, key: str | None = None, final: bool = False) -> None:
        """Status line: rewritten in place on a terminal, one line per change of ``key`` otherwise."""
        if self.out is None:
            return
        key = line if key is None else key
        if key == self._last_line and not final:
            return
        self._last_line = key
        if self.out.isatty():
            self.out.write("\r\033[K" + line[:160] + ("\n" if final else ""))
        else:
            self.out.write(line + "\n")
        self.out.flush()
