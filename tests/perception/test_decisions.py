"""The tree's opening questions asked of a model's map against a reference (perception.decisions)."""

import pytest

from autobag_bt.params import PAPER
from autobag_bt.perception.decisions import READY, UPWARD, DecisionTally, answers
from autobag_bt.perception.metrics import compute_metrics
from tests.segmentations import blank, calibration, flat_bag, open_bag

CAL = calibration()  # rim hull normaliser 5,000 px


def labels(s):
    return s.labels


ROUND = labels(open_bag(rim_axes=(40, 40)))  # A_CH ~1.05, E_CH ~1: upward and ready
NARROW = labels(open_bag(rim_axes=(40, 10)))  # A_CH ~0.26, E_CH ~3.6: upward, not ready
CLOSED = labels(flat_bag())  # no rim: neither


def test_answers_are_the_condition_leaves_rule():
    assert answers(compute_metrics(open_bag(rim_axes=(40, 40)), CAL)) == {UPWARD: True, READY: True}
    assert answers(compute_metrics(open_bag(rim_axes=(40, 10)), CAL)) == {UPWARD: True, READY: False}
    assert answers(compute_metrics(flat_bag(), CAL)) == {UPWARD: False, READY: False}
    # The thresholds are a parameter: a stricter E1 turns the narrow opening's "upward" into no.
    strict = PAPER.thresholds.__class__(E1=3.0)
    assert answers(compute_metrics(open_bag(rim_axes=(40, 10)), CAL), strict)[UPWARD] is False


def test_a_perfect_model_scores_one():
    t = DecisionTally()
    for ref in (ROUND, NARROW, CLOSED):
        t.add(ref, ref, CAL)
    assert t.frames == 3 and t.score == 1.0 and t.agreement == 1.0
    assert t.to_dict()[UPWARD] == {
        "frames": 3,
        "reference_yes": 2,
        "agree": 1.0,
        "false_yes": 0,
        "false_no": 0,
        "recall_of_yes": 1.0,
    }


def test_a_model_that_never_sees_an_opening_scores_a_half_however_rare_openings_are():
    t = DecisionTally()
    t.add(blank(CLOSED.shape), ROUND, CAL)
    for _ in range(8):
        t.add(CLOSED, CLOSED, CAL)
    # it agrees on 16 of 18 frame-questions, but finds none of the two openings
    assert t.agreement == pytest.approx(16 / 18)
    assert t.score == pytest.approx(0.5)
    d = t.to_dict()
    assert (d[UPWARD]["false_no"], d[READY]["false_no"], d[UPWARD]["recall_of_yes"]) == (1, 1, 0.0)


def test_false_yes_and_false_no_are_told_apart():
    t = DecisionTally()
    t.add(ROUND, NARROW, CAL)  # ready: the model says yes, the reference no
    t.add(NARROW, ROUND, CAL)  # ready: the model says no, the reference yes
    t.add(CLOSED, NARROW, CAL)  # upward: the model says no, the reference yes
    d = t.to_dict()
    assert (d[READY]["false_yes"], d[READY]["false_no"]) == (1, 1)
    assert (d[UPWARD]["false_yes"], d[UPWARD]["false_no"]) == (0, 1)
    # reference yes: upward 3, ready 1 -> 4, of which 2 missed; reference no: 2, of which 1 said yes
    assert t.score == pytest.approx(0.5 * (2 / 4 + 1 / 2))


def test_an_empty_tally_reports_nothing_rather_than_dividing_by_zero():
    t = DecisionTally()
    assert t.frames == 0 and t.agreement == 0.0 and t.score == 0.0
    assert t.to_dict()[UPWARD]["agree"] is None and t.to_dict()[UPWARD]["recall_of_yes"] is None
