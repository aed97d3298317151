"""Backends by name: the ``autobag_bt.backends`` entry-point group.

A backend package registers its class in its ``pyproject.toml``::

    [project.entry-points."autobag_bt.backends"]
    mujoco = "sim.backend:MujocoBackend"

so the core finds it by name and never imports it. The class carries its configuration
as ``Config``, a frozen dataclass of :func:`autobag_bt.robot.options.option` fields, and
is built from one: ``MujocoBackend(MujocoConfig(...))``. :func:`load_config` checks
``--option`` values against it before anything is built.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from autobag_bt import plugins
from autobag_bt.robot import options as opts
from autobag_bt.robot.backend import Backend

ENTRY_POINT_GROUP = "autobag_bt.backends"


class UnknownBackendError(LookupError):
    """No backend is registered under the requested name."""


class BackendClass(Protocol):
    """What an entry point of the group names: a backend class and its configuration type."""

    Config: type
    """Frozen dataclass of the backend's settings (:func:`autobag_bt.robot.options.option` fields)."""

    def __call__(self, config: Any) -> Backend:
        """The backend, configured."""
        ...


def registered_backends() -> dict[str, Any]:
    """Backends registered in the ``autobag_bt.backends`` entry-point group, by name."""
    return plugins.registered(ENTRY_POINT_GROUP)


def backend_class(name: str) -> BackendClass:
    """The backend class registered as ``name``.

    Raises:
        UnknownBackendError: If no backend has that name; the message lists the
            registered ones and how to register another.
    """
    install = "; install the extra that provides it, e.g. pip install -e '.[mujoco]'"
    return plugins.load(
        registered_backends(), name, ENTRY_POINT_GROUP, what="backend", error=UnknownBackendError, install=install
    )


def load_config(name: str, options: Mapping[str, Any]) -> Any:
    """The configuration of backend ``name`` from option values, checked; nothing is built.

    Raises:
        UnknownBackendError: For an unknown backend.
        autobag_bt.robot.options.OptionError: For an unknown option or a bad value.
    """
    return opts.from_options(backend_class(name).Config, options)


def load_backend(name: str, **options: Any) -> Backend:
    """Create a backend by its registered name from option values.

    Args:
        name: Entry-point name, e.g. ``"mujoco"``.
        **options: Settings of its ``Config`` (strings are converted), e.g. ``bag="train1"``.

    Raises:
        UnknownBackendError: For an unknown backend.
        autobag_bt.robot.options.OptionError: For an unknown option or a bad value.
    """
    return backend_class(name)(load_config(name, options))
