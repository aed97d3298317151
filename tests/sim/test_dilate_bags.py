"""Dilate as the tree sends it, on every bag of the set: the fingers start with real margin between them.

The core places Dilate's two points ``PAPER.dilate.offset`` either side of the opening
centre in table-plane pixels; the fingers go in at the rim's height, nearer the camera,
where the perspective narrows that spacing. On the 54 cm test bag the TCPs landed 2.9 cm
apart, under the arms' 3 cm limit, and every Dilate was a planning error.
"""

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from autobag_bt.perception.oracle import OraclePerception
from autobag_bt.perception.service import PerceptionService
from autobag_bt.robot.backend import OutcomeStatus
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.tree.context import Context
from autobag_bt.tree.leaves.actions import DilateAction
from sim.backend import MujocoBackend
from sim.config import MujocoConfig
from sim.physics.arms import FloatingArms
from sim.physics.bag import BAGS
from sim.skills.stage2 import DILATE_CLEARANCE

pytestmark = [pytest.mark.sim, pytest.mark.slow]


@pytest.mark.parametrize("bag", list(BAGS))
def test_dilate_from_a_tier1_reset_starts_with_real_margin_between_the_fingers(bag):
    b = MujocoBackend(MujocoConfig(bag=bag))
    try:
        b.reset(seed=0, tier=1)
        executor = PrimitiveExecutor(b, threaded=False)
        ctx = Context(backend=b, perception=PerceptionService(OraclePerception()), executor=executor)
        leaf = DilateAction()
        leaf.setup(context=ctx)
        py_trees.tests.tick_tree(leaf, 1, 1, print_snapshot=False)
        assert len(executor.records) == 1, leaf.feedback_message
        out = executor.records[0].outcome
        assert out is not None and out.status is OutcomeStatus.DONE, (out and out.status, out and out.message)
        assert leaf.status == Status.SUCCESS
        gap = out.data["start_tcp_gap_m"]
        # Measured where the fingers are (their TCPs, each under the rim it will push): the
        # arms' limit and the clearance at least.
        assert gap >= FloatingArms().min_tcp_gap + DILATE_CLEARANCE - 1e-4, gap
        assert np.isfinite(out.data["left_moved_m"]) and np.isfinite(out.data["right_moved_m"])
    finally:
        b.close()
