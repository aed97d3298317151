"""The YuMi backend against a virtual controller that misbehaves: faults, not ready, a stop, a missed grasp, lights.

Every test runs the real backend (:class:`hardware.backend.YumiBackend`) over real HTTP
against :class:`hardware.virtual.server.VirtualYumi` and judges it by what reached the
controller (``vc.requests``) and by the controller's arms.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from autobag_bt import primitives as P
from autobag_bt.robot.backend import CancelToken, OutcomeStatus
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.registry import load_backend
from hardware import protocol
from hardware.backend import YumiBackend
from hardware.link import LinkError, NotReadyError
from hardware.virtual.controller import controller_from_chain
from hardware.virtual.faults import Collision, Drop, Fault, GuardStop, Http503, MotorsOff, Slow, Timeout
from hardware.virtual.server import RecordedRequest, VirtualYumi
from tests.hardware.cells import HEIGHT, REPLAY, WIDTH, write_cell

TIMEOUT_S = 0.3
"""The link's bound of one HTTP request in these tests (``controller.timeout_s``)."""
RETRIES = 1
"""``controller.retries`` of the test cell (:func:`tests.hardware.cells.write_cell`)."""
CENTRE = (WIDTH / 2, HEIGHT / 2)


def _cell(folder: Path, url: str, *, replay: Path = REPLAY) -> Path:
    """The test cell with a short HTTP timeout, so faults that wait for it cost little."""
    path = write_cell(folder, url, replay=replay)
    text = path.read_text()
    assert "timeout_s: 1.0" in text and f"retries: {RETRIES}" in text, "tests/hardware/cells.py changed its defaults"
    path.write_text(text.replace("timeout_s: 1.0", f"timeout_s: {TIMEOUT_S}"))
    return path


@pytest.fixture
def vc() -> Iterator[VirtualYumi]:
    with VirtualYumi(time_scale=20, ready=True) as v:
        yield v


@pytest.fixture
def backend(vc: VirtualYumi, tmp_path: Path) -> Iterator[YumiBackend]:
    b = load_backend("yumi", cell=str(_cell(tmp_path, vc.url)))
    assert isinstance(b, YumiBackend)
    b.reset()
    yield b
    b.close()


def _action(r: RecordedRequest, action: str) -> bool:
    return r.method == "POST" and r.path.rstrip("/").endswith("rw/rapid/execution") and r.query.get("action") == action


def _stops(reqs: list[RecordedRequest]) -> list[RecordedRequest]:
    return [r for r in reqs if _action(r, "stop")]


def _writes(reqs: list[RecordedRequest], var: str) -> list[RecordedRequest]:
    return [r for r in reqs if r.method == "POST" and r.path.endswith("/" + var) and r.query.get("action") == "set"]


def _moving(vc: VirtualYumi) -> list[str]:
    return [a.value for a, s in vc.arms.items() if s.moving]


class _InjectWhenMoving:
    """Inject a fault from another thread as soon as an arm of the controller moves."""

    def __init__(self, vc: VirtualYumi, fault: Fault) -> None:
        self.vc, self.fault = vc, fault
        self.at: float | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            if any(a.moving for a in self.vc.arms.values()):
                self.at = time.monotonic()
                self.vc.inject(self.fault)
                return
            time.sleep(0.0005)

    def join(self) -> float:
        self._thread.join(6.0)
        assert self.at is not None, f"no arm moved within 5 s, so {self.fault} was never injected"
        return self.at


# --------------------------------------------------------------------------- faults that end in FAULT


@dataclass(frozen=True)
class _Case:
    fault: Fault
    mid_move: bool
    """Inject once an arm moves (transport faults); otherwise the fault strikes the next move by itself."""
    cause: str
    """Words the outcome's message must hold."""
    stop_answered: bool = True
    """Whether the stop that follows the fault gets its answer (a slow controller answers too late)."""


FAULT_CASES = {
    "slow_past_the_timeout": _Case(Slow(seconds=2 * TIMEOUT_S), True, f"no answer within {TIMEOUT_S:g} s", False),
    "timeout": _Case(Timeout(count=RETRIES + 1, seconds=TIMEOUT_S + 0.2), True, f"no answer within {TIMEOUT_S:g} s"),
    "http503_beyond_the_retries": _Case(Http503(count=RETRIES + 1), True, f"failed after {RETRIES + 1} tries"),
    "drop_beyond_the_retries": _Case(Drop(count=RETRIES + 1), True, "connection failed or dropped"),
    "guard_stop_mid_move": _Case(GuardStop(at_fraction=0.5), False, "went to 'guardstop' while moving"),
    "motors_off_mid_move": _Case(MotorsOff(at_fraction=0.5), False, "went to 'motoroff' while moving"),
}


@pytest.mark.parametrize("name", list(FAULT_CASES))
def test_fault_is_a_fault_outcome_with_rapid_stopped_and_the_link_recovers(
    name: str, vc: VirtualYumi, backend: YumiBackend
) -> None:
    case = FAULT_CASES[name]
    n0 = len(vc.requests)
    injector = _InjectWhenMoving(vc, case.fault) if case.mid_move else None
    if not case.mid_move:
        vc.inject(case.fault)
    t_fault = time.monotonic()
    outcome = backend.execute(P.Recenter(CENTRE), CancelToken())  # an exception here fails the test: none may escape
    if injector is not None:
        t_fault = injector.join()
    reqs = vc.requests[n0:]

    assert outcome.status is OutcomeStatus.FAULT, f"{name}: expected FAULT, got {outcome.status}: {outcome.message}"
    msg = outcome.message
    assert "\n" not in msg and msg.strip() == msg, f"{name}: the message is not one line: {msg!r}"
    assert msg.startswith("Recenter"), f"{name}: the message does not name the primitive: {msg!r}"
    assert vc.url in msg, f"{name}: the message does not name the controller {vc.url}: {msg!r}"
    assert case.cause in msg, f"{name}: the message does not name the cause {case.cause!r}: {msg!r}"
    assert not _moving(vc), f"{name}: arms {_moving(vc)} still move after the FAULT"
    stops = [r for r in _stops(reqs) if r.time >= t_fault - 0.01]
    assert stops, f"{name}: no POST rw/rapid/execution?action=stop reached the controller after the fault"
    if case.stop_answered:
        assert any(r.status == 204 for r in stops), f"{name}: no stop was obeyed (statuses {[r.status for r in stops]})"
        assert vc.controller.execstate == "stopped", f"{name}: RAPID is {vc.controller.execstate} after the FAULT"

    vc.clear_faults()
    if isinstance(case.fault, (GuardStop, MotorsOff)):
        vc.controller.set_ctrlstate("motoron")  # the operator closes the guard and switches the motors on again
    n1 = len(vc.requests)
    again = backend.execute(P.Recenter(CENTRE), CancelToken())
    after = vc.requests[n1:]
    assert again.status is OutcomeStatus.DONE, f"{name}: the primitive after the cleared fault: {again.message}"
    assert any(_action(r, "resetpp") for r in after), f"{name}: the link did not reset the program pointer to recover"
    assert any(_action(r, "start") for r in after), f"{name}: the link did not restart RAPID to recover"
    assert not _moving(vc), f"{name}: arms {_moving(vc)} still move after DONE"


def test_http503_fault_message_names_503(vc: VirtualYumi, backend: YumiBackend) -> None:
    injector = _InjectWhenMoving(vc, Http503(count=RETRIES + 1))
    outcome = backend.execute(P.Recenter(CENTRE), CancelToken())
    injector.join()
    assert outcome.status is OutcomeStatus.FAULT, f"expected FAULT, got {outcome.status}"
    assert "503" in outcome.message and "500" not in outcome.message, f"the cause is misreported: {outcome.message!r}"


def test_http503_within_the_retries_is_retried_and_done(vc: VirtualYumi, backend: YumiBackend) -> None:
    n0 = len(vc.requests)
    injector = _InjectWhenMoving(vc, Http503(count=RETRIES))
    outcome = backend.execute(P.Recenter(CENTRE), CancelToken())
    injector.join()
    reqs = vc.requests[n0:]
    refused = [i for i, r in enumerate(reqs) if r.status == 503]
    assert outcome.status is OutcomeStatus.DONE, f"a 503 within the retries ended {outcome.status}: {outcome.message}"
    assert len(refused) == RETRIES, f"expected {RETRIES} answers 503, got {len(refused)}"
    retried = reqs[refused[0] + 1]
    assert (retried.method, retried.path) == (reqs[refused[0]].method, reqs[refused[0]].path), (
        f"the request answered 503 ({reqs[refused[0]].path}) was not tried again next (next: {retried.path})"
    )
    assert retried.status == 200 or retried.status == 204, f"the retry was answered {retried.status}"
    assert not _stops(reqs), "RAPID was stopped although the retry succeeded"


def test_collision_is_a_planning_error_and_the_executor_sends_the_arms_home(
    vc: VirtualYumi, backend: YumiBackend
) -> None:
    n0 = len(vc.requests)
    vc.inject(Collision(at_fraction=0.5))
    outcome = PrimitiveExecutor(backend, threaded=False).run(P.Recenter(CENTRE))
    reqs = vc.requests[n0:]

    assert outcome.status is OutcomeStatus.PLANNING_ERROR, f"expected PLANNING_ERROR, got {outcome.status}"
    msg = outcome.message
    assert "\n" not in msg, f"the message is not one line: {msg!r}"
    assert "motion supervision" in msg and "collision" in msg, f"the message does not name the collision: {msg!r}"
    assert outcome.data.get("errno_raw") == 50204, f"ERRNO of the collision not reported: {outcome.data}"
    assert outcome.data.get("homed") is True, f"the executor did not send the arms home: {outcome.data}"
    assert outcome.holding == frozenset(), f"going home released every grasp, yet holding is {outcome.holding}"
    kinds = [(r.path.split("/")[-2], r.form.get("value")) for r in _writes(reqs, protocol.VAR_KIND)]
    absj = str(int(protocol.Kind.MOVE_ABSJ))
    for task in backend.cell.controller.tasks.values():
        assert (task, absj) in kinds, f"no joint move home (ab_req_kind {absj}) was sent to {task}: {kinds}"
    assert not _moving(vc), f"arms {_moving(vc)} still move after going home"
    for arm, state in vc.arms.items():
        home = controller_from_chain(backend.cell.arms[arm].home)
        assert np.allclose(state.joints, home, atol=1e-3), f"{arm.value} arm is at {state.joints}, not home {home}"


# --------------------------------------------------------------------------- not ready


def _no_motion_request(reqs: list[RecordedRequest]) -> None:
    seq = _writes(reqs, protocol.VAR_SEQ)
    assert not seq, f"a motion request reached the controller: {[r.path for r in seq]}"


def test_motors_off_controller_refuses_reset_before_any_request(tmp_path: Path) -> None:
    with VirtualYumi(time_scale=20, ready=False) as vc:
        b = load_backend("yumi", cell=str(_cell(tmp_path, vc.url)))
        try:
            with pytest.raises(NotReadyError, match="switch the motors on") as info:
                b.reset()
            reqs = vc.requests
        finally:
            b.close()
    assert isinstance(info.value, LinkError), "NotReadyError is not a LinkError"
    assert "'motoroff'" in str(info.value), f"the refusal does not say the state: {info.value}"
    _no_motion_request(reqs)
    posts = [f"{r.path}?{r.query}" for r in reqs if r.method == "POST"]
    assert not posts, f"a controller that is not ready got writes before the refusal: {posts}"


def _manual(vc: VirtualYumi) -> None:
    """Key switch to MANR, motors on with the enabling device held (RWS cannot switch them on in MANR)."""
    vc.set_opmode("MANR")
    with vc.controller.cond:
        vc.controller.ctrlstate = "motoron"


def test_manual_mode_is_refused_without_bringup(tmp_path: Path) -> None:
    with VirtualYumi(time_scale=20, ready=True) as vc:
        _manual(vc)
        b = load_backend("yumi", cell=str(_cell(tmp_path, vc.url)))
        try:
            with pytest.raises(NotReadyError, match="MANR") as info:
                b.reset()
            reqs = vc.requests
        finally:
            b.close()
    assert "bringup" in str(info.value), f"the refusal does not say how to allow MANUAL: {info.value}"
    _no_motion_request(reqs)


def test_manual_mode_moves_with_bringup(tmp_path: Path) -> None:
    with VirtualYumi(time_scale=20, ready=True) as vc:
        _manual(vc)
        b = load_backend("yumi", cell=str(_cell(tmp_path, vc.url)), bringup=True)
        try:
            b.reset()
            outcome = b.execute(P.Recenter(CENTRE), CancelToken())
        finally:
            b.close()
    assert outcome.status is OutcomeStatus.DONE, f"bring-up in MANR: {outcome.status}: {outcome.message}"


# --------------------------------------------------------------------------- stop


@pytest.mark.parametrize("via", ["backend.stop", "executor.stop"])
def test_stop_halts_both_arms_within_200_ms_and_cancels(via: str, tmp_path: Path) -> None:
    with VirtualYumi(time_scale=20, ready=True) as vc:
        b = load_backend("yumi", cell=str(_cell(tmp_path, vc.url)))
        ex = PrimitiveExecutor(b, threaded=True)
        try:
            b.reset()
            vc.controller.time_scale = 1.0  # real speeds from here (the reset ran fast)
            handle = ex.start(P.Recenter((10.0, HEIGHT / 2)))  # near the left edge: a long move at tcp_speed
            deadline = time.monotonic() + 5.0
            while not any(s.moving and s.segment is not None and s.segment.duration > 0.5 for s in vc.arms.values()):
                assert not handle.done, f"the long move ended before it was stopped: {handle.outcome}"
                assert time.monotonic() < deadline, "the long move did not start within 5 s"
                time.sleep(0.001)
            was_moving = [a for a, s in vc.arms.items() if s.moving]
            t_call = time.monotonic()
            b.stop() if via == "backend.stop" else ex.stop()
            while _moving(vc) and time.monotonic() < t_call + 2.0:
                time.sleep(0.0005)
            t_seen = time.monotonic()
            outcome = handle.wait(5.0)
            halted = {a.value: vc.arms[a].stopped_at for a in was_moving}

            assert not _moving(vc), f"arms {_moving(vc)} still move 2 s after {via}()"
            for arm, at in halted.items():
                assert at is not None and at - t_call < 0.2, f"{arm} arm halted {at - t_call:.3f} s after {via}()"
            assert t_seen - t_call < 0.2, f"both arms were seen at rest only {t_seen - t_call:.3f} s after {via}()"
            assert outcome is not None, "the primitive did not end within 5 s of the stop"
            assert outcome.status is OutcomeStatus.CANCELLED, f"a stopped primitive ended {outcome.status}"

            vc.controller.time_scale = 20.0
            obs = b.reset()
            assert obs.rgb.shape == (HEIGHT, WIDTH, 3), "reset after the stop returned no frame"
            again = ex.run(P.Recenter(CENTRE))
            assert again.status is OutcomeStatus.DONE, f"the primitive after the stop and reset: {again.message}"
        finally:
            ex.close()
            b.close()


# --------------------------------------------------------------------------- missed grasp


def test_gripper_closing_on_nothing_is_a_missed_grasp(vc: VirtualYumi, backend: YumiBackend) -> None:
    vc.grasp_width_mm = 0.0
    outcome = backend.execute(P.Recenter(CENTRE), CancelToken())
    assert outcome.status is OutcomeStatus.MISSED_GRASP, f"expected MISSED_GRASP, got {outcome.status}"
    assert "closed on nothing" in outcome.message, f"the message does not say what happened: {outcome.message!r}"
    assert "0.0 mm" in outcome.message, f"the message does not give the jaw opening: {outcome.message!r}"
    assert outcome.data.get("jaw_mm") == 0.0, f"the jaw opening is not in the data: {outcome.data}"
    assert outcome.holding == frozenset(), f"an empty gripper counts as holding: {outcome.holding}"
    assert not _moving(vc), f"arms {_moving(vc)} still move after the missed grasp"
    assert outcome.data.get("homed") is True, "after a missed grasp the arms go home, as in the simulator"
    for arm in (P.Arm.LEFT, P.Arm.RIGHT):
        assert vc.arms[arm].grip_mm > 10.0, f"the {arm.value} gripper was left closed after the missed grasp"
        want = controller_from_chain(tuple(float(q) for q in backend.cell.arms[arm].home))
        assert np.allclose(vc.arms[arm].joints, want, atol=1e-6), f"the {arm.value} arm is not home"


def _seq_writes(reqs: list[RecordedRequest]) -> list[RecordedRequest]:
    return [r for r in reqs if r.method == "POST" and r.path.endswith("/" + protocol.VAR_SEQ)]


def test_a_cancelled_primitive_sends_nothing(vc: VirtualYumi, backend: YumiBackend) -> None:
    token = CancelToken()
    token.cancel()
    n = len(vc.requests)
    outcome = backend.execute(P.Recenter(CENTRE), token)
    assert outcome.status is OutcomeStatus.CANCELLED, outcome.message
    assert not _seq_writes(vc.requests[n:]), "a request was started after the cancel"
    assert not _moving(vc)


def test_home_after_stop_holds_the_stop(vc: VirtualYumi, backend: YumiBackend) -> None:
    backend.stop()
    n = len(vc.requests)
    outcome = backend.home()
    after = vc.requests[n:]
    assert outcome.status is OutcomeStatus.CANCELLED, outcome.message
    assert not _seq_writes(after), "home sent a request after stop()"
    assert not any(_action(r, "start") for r in after), "home restarted RAPID after stop()"


def test_a_change_to_manual_after_a_cancel_is_refused_when_rapid_restarts(
    vc: VirtualYumi, backend: YumiBackend
) -> None:
    token = CancelToken()
    token.cancel()
    backend.execute(P.Recenter(CENTRE), token)  # stops RAPID
    vc.set_opmode("MANR")
    vc.controller.ctrlstate = "motoron"  # the operator holds the enabling device
    n = len(vc.requests)
    outcome = backend.execute(P.Recenter(CENTRE), CancelToken())
    assert outcome.status is OutcomeStatus.FAULT and "MANR" in outcome.message, outcome.message
    assert not _seq_writes(vc.requests[n:]), "a request reached a controller in MANUAL without bringup"


# --------------------------------------------------------------------------- lights


def test_observe_uv_switches_the_lights_around_the_uv_frame(
    vc: VirtualYumi, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    for i, (rgb, uv) in enumerate([(40, 200), (60, 220)]):
        cv2.imwrite(str(frames / f"{i:03d}.png"), np.full((HEIGHT, WIDTH, 3), rgb, np.uint8))
        cv2.imwrite(str(frames / f"{i:03d}_uv.png"), np.full((HEIGHT, WIDTH, 3), uv, np.uint8))
    b = load_backend("yumi", cell=str(_cell(tmp_path / "cell", vc.url, replay=frames)))
    assert isinstance(b, YumiBackend)
    lights = b.cell.lights
    uv_key, room_key = ((lights.network, lights.unit, s) for s in (lights.uv, lights.room))
    try:
        b.reset()
        seen: dict[str, object] = {}
        read_uv = b.source.read_uv

        def spy() -> np.ndarray:
            seen["signals"] = (vc.controller.signals[uv_key], vc.controller.signals[room_key])
            seen["n"] = len(vc.requests)
            return read_uv()

        monkeypatch.setattr(b.source, "read_uv", spy)
        n0 = len(vc.requests)
        obs = b.observe(uv=True)
        reqs = vc.requests
        after = (vc.controller.signals[uv_key], vc.controller.signals[room_key])
    finally:
        b.close()

    assert obs.uv is not None, "observe(uv=True) returned no UV frame"
    # reset() observed frame 000; this observation is frame 001, and the UV frame must be its partner
    assert np.all(obs.rgb == 60) and np.all(obs.uv == 220), "observe(uv=True) did not return frame 001 and its UV"
    assert seen.get("signals") == (1, 0), f"(UV, room) lights were {seen.get('signals')} when the UV frame was taken"
    assert after == (0, 1), f"(UV, room) lights were left at {after} after the UV frame"

    def sets(part: list[RecordedRequest]) -> list[tuple[str, str]]:
        return [
            (r.path.split("/")[-1], r.form.get("lvalue", ""))
            for r in part
            if r.method == "POST" and "/rw/iosystem/signals/" in r.path
        ]

    n = int(seen["n"])  # type: ignore[call-overload]
    before, later = sets(reqs[n0:n]), sets(reqs[n:])
    assert before == [(lights.uv, "1"), (lights.room, "0")], f"lights set before the UV frame: {before}"
    assert later == [(lights.uv, "0"), (lights.room, "1")], f"lights set after the UV frame: {later}"


@pytest.mark.parametrize(
    "primitive",
    [
        P.SideInsert(entry=CENTRE, toward=(CENTRE[0] - 10, CENTRE[1])),
        P.HandleFling(left=(CENTRE[0] - 10, CENTRE[1]), right=(CENTRE[0] + 10, CENTRE[1])),
        P.HeldInsert(target=CENTRE),
    ],
    ids=lambda p: p.kind,
)
def test_a_baseline_primitive_is_refused_by_name_and_moves_nothing(
    vc: VirtualYumi, backend: YumiBackend, primitive: P.Primitive
) -> None:
    n = len(vc.requests)
    outcome = backend.execute(primitive, CancelToken())
    assert outcome.status is OutcomeStatus.REFUSED
    assert outcome.message.startswith(f"{primitive.kind}: no YuMi motion") and "\n" not in outcome.message
    assert not _seq_writes(vc.requests[n:]) and not _moving(vc)
