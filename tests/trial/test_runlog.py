"""RunLog: tick snapshots of what each tick visited, and interrupts held around a write."""

import _thread
import json
import os
import signal
import time

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.trial import runlog
from autobag_bt.trial.runlog import RunLog
from autobag_bt.trial.signals import interrupts_deferred, sigterm_as_keyboard_interrupt


def _ticks(path):
    lines = [json.loads(x) for x in (path / "log.jsonl").read_text().splitlines()]
    return [x for x in lines if x["event"] == "tick"]


def _memory_sequence(running_ticks: int) -> py_trees.trees.BehaviourTree:
    first = py_trees.behaviours.Success(name="First")
    second = py_trees.behaviours.TickCounter(name="Second", duration=running_ticks, completion_status=Status.SUCCESS)
    return py_trees.trees.BehaviourTree(py_trees.composites.Sequence("Seq", memory=True, children=[first, second]))


def test_a_memory_sequence_child_finished_earlier_is_not_logged_as_visited(tmp_path):
    tree = _memory_sequence(running_ticks=3)
    log = RunLog(tmp_path, images=False)
    log.follow(tree)
    for _ in range(4):
        tree.tick()
        log.tick(tree)
    log.close()
    ticks = _ticks(tmp_path)
    # Tick 1 visits both children; from tick 2 on the memory Sequence resumes at Second.
    assert ticks[0] == {**ticks[0], "tick": 1, "tip": "Second"}
    assert ticks[0]["visited"] == {"Seq": "RUNNING", "First": "SUCCESS", "Second": "RUNNING"}
    assert ticks[1]["tick"] == 2 and ticks[1]["visited"] == {"Seq": "RUNNING", "Second": "RUNNING"}
    # Tick 3 visits the same as tick 2: not logged. Tick 4 ends the sequence.
    assert [t["tick"] for t in ticks] == [1, 2, 4]
    assert ticks[2]["visited"] == {"Seq": "SUCCESS", "Second": "SUCCESS"}


def test_a_tick_is_logged_once_and_nodes_read_parents_first(tmp_path):
    tree = _memory_sequence(running_ticks=1)
    log = RunLog(tmp_path, images=False)
    log.follow(tree)
    tree.tick()
    log.tick(tree)
    log.tick(tree)  # e.g. the final flush after the tree was halted: no tick ran since
    log.close()
    ticks = _ticks(tmp_path)
    assert len(ticks) == 1
    assert list(ticks[0]["visited"]) == ["Seq", "First", "Second"]


def test_a_log_that_does_not_follow_the_tree_logs_no_ticks(tmp_path):
    tree = _memory_sequence(running_ticks=1)
    log = RunLog(tmp_path, images=False)
    tree.tick()
    log.tick(tree)
    log.close()
    assert _ticks(tmp_path) == []


@pytest.fixture
def sigterm_raises():
    restore = sigterm_as_keyboard_interrupt()
    yield
    restore()


def _wait_for_signals():
    """Give Python a few bytecodes (and the kernel a moment) to run pending handlers."""
    for _ in range(50):
        time.sleep(0.001)


def test_interrupts_deferred_holds_sigterm_until_the_block_ends(sigterm_raises):
    handler = signal.getsignal(signal.SIGTERM)
    reached = False
    with pytest.raises(KeyboardInterrupt), interrupts_deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        _wait_for_signals()
        reached = True  # the whole block ran
    assert reached
    assert signal.getsignal(signal.SIGTERM) is handler


def test_interrupts_deferred_holds_ctrl_c(sigterm_raises):
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        reached = False
        with pytest.raises(KeyboardInterrupt), interrupts_deferred():
            _thread.interrupt_main()
            _wait_for_signals()
            reached = True
        assert reached
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)


def test_interrupts_deferred_raises_nothing_without_a_signal(sigterm_raises):
    handler = signal.getsignal(signal.SIGTERM)
    with interrupts_deferred():
        pass
    assert signal.getsignal(signal.SIGTERM) is handler


def test_a_video_an_interrupt_left_without_a_frame_is_removed(tmp_path, monkeypatch):
    real = runlog.cv2.VideoWriter

    class CutBeforeTheFirstFrame:
        def __init__(self, *args):
            self.writer = real(*args)  # the file exists from here on

        def write(self, frame):
            raise KeyboardInterrupt("signal 15")

        def release(self):
            self.writer.release()

    monkeypatch.setattr(runlog.cv2, "VideoWriter", CutBeforeTheFirstFrame)
    log = RunLog(tmp_path)
    rgb = np.zeros((64, 64, 3), np.uint8)
    with pytest.raises(KeyboardInterrupt):
        log.step_image(-1, "initial", rgb, None, "initial state")
    log.close()
    assert (tmp_path / "steps" / "initial.png").exists()
    assert not (tmp_path / "trial.mp4").exists()  # not a 257-byte file that no player opens
