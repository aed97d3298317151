"""BehaviorTree.CPP / Groot2 XML trees, through py_trees' own parser.

Our leaves and decorators are py_trees ``PortsMixin`` nodes, so
:func:`py_trees.parsers.behaviour_tree_xml.parse_behaviour_tree_xml` builds them from
XML with their ports set from attributes. This module gives that parser our registry
and turns its exceptions into :class:`~autobag_bt.tree.loader.errors.TreeFileError`.

Differences from YAML trees (py_trees' parser decides these): node names are prefixed
with their parents' names (``Root.Stage 2.Dilate``); bounds, choices and required
parameters are not checked before building (a bad value fails when the port is read);
``memory`` defaults to true; errors carry no line numbers.
"""

from __future__ import annotations

import os

import py_trees
from py_trees.parsers.behaviour_tree_xml import parse_behaviour_tree_xml

from autobag_bt.tree.loader.errors import TreeError, TreeFileError
from autobag_bt.tree.nodes import all_node_types


def node_registry() -> dict[str, type]:
    """Tags the XML parser resolves: every ports node type by its registered name."""
    return {name: t.factory for name, t in all_node_types().items() if t.ports}  # type: ignore[misc]


def load_xml_tree(path: str | os.PathLike[str], main_tree_id: str | None = None) -> py_trees.behaviour.Behaviour:
    """Build a tree from a BehaviorTree.CPP XML file.

    Args:
        path: The ``.xml`` file.
        main_tree_id: ``<BehaviorTree ID=...>`` to build; default: the file's
            ``main_tree_to_execute``.

    Returns:
        The root behaviour.

    Raises:
        TreeFileError: If the parser rejects the file (the message is py_trees').
    """
    try:
        return parse_behaviour_tree_xml(str(path), main_tree_id=main_tree_id, node_registry=node_registry())
    except Exception as e:  # the parser raises ValueError, TypeError, ParseError, AssertionError, ...
        line = getattr(e, "position", (0, 0))[0] if hasattr(e, "position") else 0
        raise TreeFileError([TreeError(str(path), line, 0, "", f"{type(e).__name__}: {e}")]) from e
