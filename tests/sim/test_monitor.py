"""The physics monitor decides from the state and the steps since its last rebase, not from history."""

import mujoco
import numpy as np
import pytest

from autobag_bt.robot.backend import CancelToken, OutcomeStatus
from sim.demo import demo_primitive
from sim.physics.bag import get_bag
from sim.physics.monitor import MonitorLimits, PhysicsError, PhysicsMonitor
from sim.physics.scene import build_scene

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def scene():
    return build_scene(get_bag("train1"))


def _first_raising_call(monitor: PhysicsMonitor, calls: int = 30) -> int | None:
    for i in range(1, calls + 1):
        try:
            monitor.check()
        except PhysicsError:
            return i
    return None


def _stretch(scene, factor: float) -> None:
    mujoco.mj_resetData(scene.model, scene.data)
    c = scene.rest.mean(axis=0)
    scene.set_positions(c + (scene.rest - c) * factor)  # every edge `factor` times its rest length


def test_the_check_schedule_restarts_at_a_rebase(scene):
    # A torn state is seen on the same step after a rebase whatever ran before: otherwise a
    # backend reused across seeds faults where a fresh one does not
    # (docs/notes/2026-12-13-10-insertion-measured-folded-rings.md).
    limits = MonitorLimits(every=10)
    _stretch(scene, 1.0)
    fresh, used = PhysicsMonitor(scene, limits), PhysicsMonitor(scene, limits)
    for _ in range(3):  # an earlier primitive's steps on the used one
        used.check()
    _stretch(scene, 3.0)
    fresh.rebase()
    used.rebase()
    assert _first_raising_call(fresh) == 10
    assert _first_raising_call(used) == 10


def test_a_reset_after_a_blow_up_makes_the_same_state(backend):
    # mj_resetData zeroes MuJoCo's warning counters; a monitor still holding the old count
    # took the zero for a new bad acceleration and spoiled the reset's first attempt.
    backend.reset(seed=1, tier=1)
    clean, attempts = backend.positions(), backend.tier_report["attempts"]
    backend.scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 2  # an earlier blow-up
    backend.physics.monitor.rebase()
    backend.reset(seed=1, tier=1)
    assert backend.tier_report["attempts"] == attempts
    assert np.array_equal(backend.positions(), clean)


def test_home_checks_on_its_own_schedule(backend, monkeypatch):
    # Going home is motion like a primitive's: its first full check comes `every` steps
    # after it starts, not wherever the primitive before it left the step counter.
    backend.reset(seed=1, tier=1)
    calls = {"check": 0, "first_full": None}
    check, strain = backend.physics.monitor.check, backend.physics.monitor.strain

    def spy_check(force=False):
        calls["check"] += 1
        check(force)

    def spy_strain():
        if calls["first_full"] is None:
            calls["first_full"] = calls["check"]
        return strain()

    monkeypatch.setattr(backend.physics.monitor, "check", spy_check)
    monkeypatch.setattr(backend.physics.monitor, "strain", spy_strain)
    backend.physics.monitor._count = 7  # part-way through a primitive's schedule
    backend.home()
    assert calls["first_full"] == backend.physics.monitor.limits.every  # 3 without the rebase


def test_a_blow_up_in_the_last_steps_is_a_fault(backend, monkeypatch):
    # The schedule checks every 10 steps; a bad acceleration (MuJoCo resets the state) in
    # the steps after its last check must still make the primitive a FAULT, state restored.
    backend.reset(seed=1, tier=1)
    before = backend.positions()
    settle = backend.ctl.settle

    def settle_then_blow_up(*args, **kwargs):
        waited = settle(*args, **kwargs)
        backend.scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number += 1
        return waited

    monkeypatch.setattr(backend.ctl, "settle", settle_then_blow_up)
    out = backend.execute(demo_primitive(backend, "Rotate"), CancelToken())
    assert out.status is OutcomeStatus.FAULT, out.message
    assert np.array_equal(backend.positions(), before)
