"""Perception models by name: the ``autobag_bt.perception`` entry-point group.

A package registers its model factory in its ``pyproject.toml``, as backends are
registered (:mod:`autobag_bt.robot.registry`)::

    [project.entry-points."autobag_bt.perception"]
    oracle = "autobag_bt.perception.oracle:OraclePerception"

``--perception NAME`` then finds it without anything importing the package first.
``oracle`` returns the simulator's ground truth and must be asked for explicitly: it
measures the controller apart from perception.
"""

from __future__ import annotations

from typing import Any

from autobag_bt import plugins
from autobag_bt.perception.segmentation import SegmentationModel

ENTRY_POINT_GROUP = "autobag_bt.perception"


class UnknownModelError(LookupError):
    """No perception model is registered under the requested name."""


def registered_models() -> dict[str, Any]:
    """Models registered in the ``autobag_bt.perception`` entry-point group, by name."""
    return plugins.registered(ENTRY_POINT_GROUP)


def load_model(name: str, **options: Any) -> SegmentationModel:
    """Create a perception model by its registered name.

    Args:
        name: Entry-point name, e.g. ``"oracle"``.
        **options: Passed to the model's factory.

    Raises:
        UnknownModelError: If no model has that name; the message lists the registered
            ones and how to register another.
    """
    factory = plugins.load(
        registered_models(), name, ENTRY_POINT_GROUP, what="perception model", error=UnknownModelError
    )
    return factory(**options)
