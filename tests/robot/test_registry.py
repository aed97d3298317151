"""Backends found by name."""

import pytest

from autobag_bt.robot.registry import UnknownBackendError, load_backend
from tests.doubles import ScriptedBackend, bag_states


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


def test_unknown_backend_lists_registered_and_how_to_register():
    with pytest.raises(UnknownBackendError, match="Registered backends: .*mujoco") as e:
        load_backend("mujocco")
    assert "Did you mean 'mujoco'" in str(e.value) and "entry-points" in str(e.value)
