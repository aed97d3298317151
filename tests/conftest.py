import os

import py_trees
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(autouse=True)
def _clean_blackboard():
    """py_trees' blackboard is global: start and end every test with it empty."""
    py_trees.tests.clear_blackboard()
    yield
    py_trees.tests.clear_blackboard()
