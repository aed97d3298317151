"""The perception service, the oracle and the model registry."""

import numpy as np
import pytest

from autobag_bt import plugins
from autobag_bt.perception import registry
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


def test_the_oracle_is_found_through_the_installed_entry_point():
    eps = registry.registered_models()
    assert eps["oracle"].value == "autobag_bt.perception.oracle:OraclePerception"
    model = load_model("oracle")
    assert isinstance(model, OraclePerception) and model.needs_ground_truth


def test_a_model_of_another_installed_package_joins_without_being_imported(monkeypatch):
    class Flat:
        needs_ground_truth = False

        def __init__(self, label: int = 1) -> None:
            self.label = label

        def segment(self, observation):
            return np.full(observation.rgb.shape[:2], self.label, np.uint8)

    class EntryPoint:  # what importlib.metadata gives for [project.entry-points."autobag_bt.perception"]
        name, value = "flat", "their_package.models:Flat"

        def load(self):
            return Flat

    monkeypatch.setattr(
        plugins, "entry_points", lambda group: [EntryPoint()] if group == registry.ENTRY_POINT_GROUP else []
    )
    model = load_model("flat", label=2)
    svc = PerceptionService(model)
    seg = svc.segment(backend().observe())
    assert not svc.needs_ground_truth and (seg.labels == 2).all()
    with pytest.raises(
        registry.UnknownModelError, match=r"No perception model named 'oracle'\. Registered perception models: flat"
    ):
        load_model("oracle")
