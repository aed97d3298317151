"""Plugins found by name through entry-point groups: backends, perception models.

An installed package joins a group in its ``pyproject.toml``
(``[project.entry-points."<group>"]``), so the core finds it without importing it first.
A name nobody registered is refused with the registered names, a "did you mean" and how
to register one, as gymnasium's registry does.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from importlib.metadata import entry_points
from typing import Any


def registered(group: str) -> dict[str, Any]:
    """The entry points of ``group`` by name."""
    return {ep.name: ep for ep in entry_points(group=group)}


def load(
    eps: Mapping[str, Any], name: str, group: str, *, what: str, error: type[LookupError], install: str = ""
) -> Any:
    """The object registered as ``name`` among ``eps`` (the entry points of ``group``).

    Args:
        eps: Entry points by name (:func:`registered`).
        name: The name asked for.
        group: Their group, for the message.
        what: What they are, e.g. ``"backend"``.
        error: The error to raise for an unknown name.
        install: How to install more, appended to the message.

    Raises:
        LookupError: ``error``, saying which names are registered and how to register one.
    """
    if name not in eps:
        close = difflib.get_close_matches(name, eps, n=1)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        known = ", ".join(sorted(eps)) or "(none)"
        raise error(
            f"No {what} named '{name}'.{hint} Registered {what}s: {known}. A {what} is registered "
            f'in its package\'s pyproject.toml under [project.entry-points."{group}"]{install}.'
        )
    return eps[name].load()
