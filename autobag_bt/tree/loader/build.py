"""Building behaviours from checked node specs.

* py_trees' stock composites and decorators (``ports=False`` in the registry) are built
  as ``factory(name=..., children=[...] | child=..., **params)``; parameters left out of
  the file get their declared default.
* Ports nodes (our leaves and decorators, :class:`py_trees.ports.PortsMixin`) are built
  as ``factory(name=..., behaviour_class_name=<type>[, child=...])`` and then wired with
  ``setup_ports(port_remappings=..., subtree_namespace="/")``: every parameter given in
  the file becomes a constant port value (as py_trees' XML parser does it), every
  ``"{key}"`` value a remapping to that blackboard key. Parameters left out are not
  remapped, so ``get_input()`` returns the port's ``default_value``.
"""

from __future__ import annotations

from typing import Any

import py_trees

from autobag_bt.tree.loader.errors import TreeError, TreeFileError
from autobag_bt.tree.loader.validate import NodeSpec
from autobag_bt.tree.loader.values import constant_key

SUBTREE_NAMESPACE = "/"
"""Blackboard namespace every ports node is set up in."""


def _children_kwargs(spec: NodeSpec, children: list[py_trees.behaviour.Behaviour]) -> dict[str, Any]:
    node_type = spec.node_type
    assert node_type is not None
    if node_type.max_children == 0:
        return {}
    if node_type.max_children == 1:
        return {"child": children[0]}
    return {"children": children}


def build_node(spec: NodeSpec) -> py_trees.behaviour.Behaviour:
    """Build one checked spec and its children.

    Args:
        spec: A spec from :func:`~autobag_bt.tree.loader.validate.check_file_set` that came
            with no errors.

    Returns:
        The behaviour, ports set up.

    Raises:
        TreeFileError: If a constructor or ``setup_ports()`` fails (a bug in a node
            class, not in the file), naming the node's place in the file.

    """
    node_type = spec.node_type
    if node_type is None:
        raise ValueError(f"cannot build '{spec.name}': its type '{spec.type_name}' is unknown")
    children = [build_node(child) for child in spec.children]
    kwargs = _children_kwargs(spec, children)
    try:
        if node_type.ports:
            node = node_type.factory(name=spec.name, behaviour_class_name=spec.type_name, **kwargs)
            remappings = {port: constant_key(value) for port, value in spec.params.items()}
            remappings.update(spec.references)
            node.setup_ports(port_remappings=remappings, subtree_namespace=SUBTREE_NAMESPACE)
        else:
            params = {
                key: info.default_value
                for key, info in node_type.params.items()
                if info.has_default and key not in spec.params
            }
            params.update(spec.params)
            node = node_type.factory(name=spec.name, **kwargs, **params)
    except Exception as exc:  # a node class bug: say which node, keep the cause
        raise TreeFileError(
            [
                TreeError(
                    spec.mark.file,
                    spec.mark.line,
                    spec.mark.column,
                    "type",
                    f"node '{spec.name}' ({spec.type_name}): building it failed: {type(exc).__name__}: {exc}",
                )
            ]
        ) from exc
    return node
