"""The judge: the paper's trial measures and failure modes from ground-truth facts."""

import pytest

from autobag_bt.primitives import HandleFling, HeldInsert, PinPull, SideInsert
from autobag_bt.robot.backend import Outcome, OutcomeStatus
from autobag_bt.robot.executor import ActionRecord
from autobag_bt.tree.context import TrialFlags
from autobag_bt.tree.loader import load_tree
from autobag_bt.trial.judge import FailureMode, Judge, failure_mode
from tests.doubles import TruthBackend, bag_states, make_context


def mode(**kw):
    base = {"open_bag": True, "placed": 2, "contained": 2, "objects": 2, "lifted": True, "in_workspace": True}
    base["budget_exhausted"] = False
    return failure_mode(**{**base, **kw})


@pytest.mark.parametrize(
    ("facts", "expected"),
    [
        ({}, None),
        ({"open_bag": False, "placed": 0, "contained": 0, "budget_exhausted": True}, FailureMode.A),
        # Not opened with actions left: the tree stopped on its own, which no mode describes.
        ({"open_bag": False, "placed": 0, "contained": 0}, None),
        ({"in_workspace": False, "contained": 0}, FailureMode.B),
        # Out of the arms' reach (the workspace check refused primitive after primitive) is B
        # too, even with the bag's centre still over the table and the budget spent.
        (
            {"open_bag": False, "placed": 0, "contained": 0, "out_of_reach": True, "budget_exhausted": True},
            FailureMode.B,
        ),
        ({"placed": 1, "contained": 1}, FailureMode.C),
        ({"placed": 2, "contained": 1}, FailureMode.D),
        ({"lifted": False, "contained": 0}, FailureMode.E),
    ],
)
def test_failure_modes(facts, expected):
    assert mode(**facts) == expected


def judged_run(backend):
    import py_trees

    ctx = make_context(backend)
    judge = Judge(backend, objects=2)
    ctx.executor.on_end.append(judge.on_action)
    tree = py_trees.trees.BehaviourTree(load_tree("trees/autobag.yaml"))
    tree.setup(context=ctx)
    for _ in range(500):
        tree.tick()
        if tree.root.status.value in ("SUCCESS", "FAILURE"):
            break
    return judge.verdict(ctx.flags)


def test_full_success_on_the_tree():
    v = judged_run(TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"}))
    assert v.open_bag and v.placed == 2 and v.contained == 2
    assert v.success_n1 and v.success_n2 and v.failure_mode is None
    assert v.actions == 7  # Rotate, Dilate, Insert (one per object), 2 Pin-Pull, Lift


def test_one_bottle_falls_out():
    v = judged_run(
        TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"}, contained=1)
    )
    assert v.success_n1 and not v.success_n2 and v.failure_mode is FailureMode.D


def test_budget_spent_is_mode_a_and_counts_no_placed_objects():
    v = judged_run(
        TruthBackend(bag_states(), "flat", transitions={"Flip": "sideways", "Shake": "flat"}, placed=0, contained=0)
    )
    assert not v.open_bag and v.placed == 0 and v.contained == 0
    assert v.failure_mode is FailureMode.A
    assert v.to_dict()["failure_mode"] == "A"


def test_bag_pushed_off_the_table_is_mode_b():
    backend = TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"}, contained=0)
    backend.bag_in_workspace = lambda: False
    v = judged_run(backend)
    assert v.failure_mode is FailureMode.B and not v.success_n1


def test_a_trial_cut_short_has_its_measures_so_far_and_no_failure_mode():
    # Cut short after the lift of a bag that kept one of two objects: D had it ended so.
    backend = TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"}, contained=1)
    ended = judged_run(backend)
    assert ended.failure_mode is FailureMode.D
    judge = Judge(backend, objects=2)
    judge.open_bag, judge.placed, judge.contained, judge.lifted, judge.actions = True, 2, 1, True, 7
    cut = judge.verdict(TrialFlags(), ended=False)
    assert cut.failure_mode is None and cut.to_dict()["failure_mode"] is None
    assert cut.open_bag and cut.placed == 2 and cut.contained == 1 and cut.success_n1 and cut.actions == 7


@pytest.mark.parametrize(
    ("primitive", "opened"),
    [
        (SideInsert(entry=(90.0, 60.0), toward=(80.0, 60.0)), True),
        (HeldInsert(target=(80.0, 60.0)), True),
        (HandleFling(left=(70.0, 60.0), right=(90.0, 60.0)), False),
        (PinPull(pin=(90.0, 60.0), pull=(80.0, 60.0)), False),
    ],
    ids=lambda v: getattr(v, "kind", str(v)),
)
def test_the_baselines_insertions_count_as_proceeding_to_insertion(primitive, opened):
    judge = Judge(TruthBackend(bag_states(), "sideways", placed=1, contained=0), objects=2)
    record = ActionRecord(index=0, primitive=primitive, node="n", counted=True, started=0.0)
    record.outcome = Outcome(OutcomeStatus.DONE)
    judge.on_action(record)
    assert judge.open_bag is opened and judge.placed == (1 if opened else 0)
