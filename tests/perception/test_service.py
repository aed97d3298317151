"""The perception service, the oracle and the model registry."""

import pytest

from autobag_bt.perception.oracle import OraclePerception
from autobag_bt.perception.registry import load_model
from autobag_bt.perception.service import PerceptionService
from tests.doubles import ScriptedBackend, bag_states


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


def test_perception_runs_once_per_frame():
    b = backend()
    svc = PerceptionService(OraclePerception())
    obs = b.observe()
    assert svc.segment(obs) is svc.segment(obs)
    svc.segment(b.observe())
    assert svc.calls == 2


def test_oracle_refuses_frames_without_ground_truth():
    obs = backend().observe()
    obs = type(obs)(rgb=obs.rgb, camera=obs.camera, index=obs.index)
    with pytest.raises(ValueError, match="only the simulator"):
        OraclePerception().segment(obs)


def test_unknown_perception_model_lists_known():
    with pytest.raises(LookupError, match="Did you mean 'oracle'"):
        load_model("oracel")
