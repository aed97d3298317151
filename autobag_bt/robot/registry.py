"""Backends by name: the ``autobag_bt.backends`` entry-point group.

A backend package registers its class in its ``pyproject.toml``::

    [project.entry-points."autobag_bt.backends"]
    mujoco = "sim.backend:MujocoBackend"

so the core finds it by name and never imports it.
"""

from __future__ import annotations

import difflib
from importlib.metadata import entry_points
from typing import Any

from autobag_bt.robot.backend import Backend


class UnknownBackendError(LookupError):
    """No backend is registered under the requested name."""


ENTRY_POINT_GROUP = "autobag_bt.backends"


def registered_backends() -> dict[str, Any]:
    """Backends registered in the ``autobag_bt.backends`` entry-point group, by name."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def load_backend(name: str, **options: Any) -> Backend:
    """Create a backend by its registered name.

    Args:
        name: Entry-point name, e.g. ``"mujoco"``.
        **options: Passed to the backend's constructor.

    Returns:
        The backend.

    Raises:
        UnknownBackendError: If no backend has that name; the message lists the
            registered ones and how to register another.

    """
    eps = registered_backends()
    if name not in eps:
        close = difflib.get_close_matches(name, eps, n=1)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        known = ", ".join(sorted(eps)) or "(none)"
        raise UnknownBackendError(
            f"No backend named '{name}'.{hint} Registered backends: {known}. A backend is registered "
            f'in its package\'s pyproject.toml under [project.entry-points."{ENTRY_POINT_GROUP}"]; '
            "install the extra that provides it, e.g. pip install -e '.[mujoco]'."
        )
    factory = eps[name].load()
    return factory(**options)
