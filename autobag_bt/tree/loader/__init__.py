"""Loading behaviour trees from YAML files, validated completely before anything is built.

The format (``version``, ``include``, ``parameters``, ``subtrees``, ``tree``) is described,
with examples, in ``docs/yaml-format.md``.

Typical use::

    from autobag_bt.tree.loader import TreeFileError, load_tree

    try:
        root = load_tree("trees/autobag.yaml", parameters={"S1": 0.6})
    except TreeFileError as exc:
        print(exc)  # one "file:line:column: message" per problem
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import py_trees

from autobag_bt.tree.loader.build import build_node
from autobag_bt.tree.loader.errors import TreeError, TreeFileError
from autobag_bt.tree.loader.files import FORMAT_VERSION, MAX_DEPTH
from autobag_bt.tree.loader.validate import NodeSpec, check_file_set
from autobag_bt.tree.loader.xml import load_xml_tree

__all__ = [
    "FORMAT_VERSION",
    "MAX_DEPTH",
    "NodeSpec",
    "TreeError",
    "TreeFileError",
    "build_tree",
    "load_tree",
    "read_tree_spec",
    "validate_file",
]


def validate_file(path: str | os.PathLike[str], *, parameters: Mapping[str, Any] | None = None) -> list[TreeError]:
    """Check a tree file and its includes without building anything.

    Args:
        path: The tree file.
        parameters: Values overriding the files' ``parameters`` blocks, by name.

    Returns:
        Every problem found, in file then line order; empty if the tree can be built.

    A ``.xml`` file (BehaviorTree.CPP) is checked by building it with py_trees' parser,
    which reports its first problem only.
    """
    if str(path).lower().endswith(".xml"):
        try:
            load_xml_tree(path)
        except TreeFileError as e:
            return list(e.errors)
        return []
    return check_file_set(path, parameters)[1]


def read_tree_spec(path: str | os.PathLike[str], *, parameters: Mapping[str, Any] | None = None) -> NodeSpec:
    """Check a tree file and return what would be built, without building it.

    Args:
        path: The tree file.
        parameters: Values overriding the files' ``parameters`` blocks, by name.

    Returns:
        The root :class:`NodeSpec` (names, types, checked parameter values, children).

    Raises:
        TreeFileError: With every problem found.

    """
    spec, errors = check_file_set(path, parameters)
    if errors or spec is None:
        raise TreeFileError(errors)
    return spec


def build_tree(spec: NodeSpec) -> py_trees.behaviour.Behaviour:
    """Build the behaviours of a spec returned by :func:`read_tree_spec`.

    Args:
        spec: The root spec.

    Returns:
        The root behaviour; ports nodes have had ``setup_ports()`` called.

    Raises:
        TreeFileError: If a node's constructor or ``setup_ports()`` fails.

    """
    return build_node(spec)


def load_tree(
    path: str | os.PathLike[str], *, parameters: Mapping[str, Any] | None = None
) -> py_trees.behaviour.Behaviour:
    """Load a tree from a YAML file: check everything, then build it.

    Args:
        path: The tree file.
        parameters: Values overriding the files' ``parameters`` blocks, by name (for
            experiments). Each name must be defined in a ``parameters`` block.

    Returns:
        The root behaviour. Ports nodes are set up in blackboard namespace ``/``, their
        file values held on the blackboard: do not clear the blackboard between loading
        and ticking.

    Raises:
        TreeFileError: With every problem found; nothing has been built.

    A ``.xml`` file is read as BehaviorTree.CPP XML by py_trees' own parser
    (:mod:`autobag_bt.tree.loader.xml`); ``parameters`` do not apply to it.
    """
    if str(path).lower().endswith(".xml"):
        return load_xml_tree(path)
    return build_tree(read_tree_spec(path, parameters=parameters))
