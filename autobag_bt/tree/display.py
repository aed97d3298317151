"""Tree drawings for review: py_trees' DOT graph with each node's type under its name."""

from __future__ import annotations

import py_trees
import pydot


def node_type_name(node: py_trees.behaviour.Behaviour) -> str:
    """The ``type:`` a node was declared with (its registry name), else its class name."""
    return getattr(node, "behaviour_class_name", None) or type(node).__name__


def dot_graph(root: py_trees.behaviour.Behaviour) -> pydot.Dot:
    """``py_trees.display.dot_tree`` with every decorator and leaf labelled ``name\\n(Type)``.

    Composites keep py_trees' own labels (their shape already says Sequence/Selector/
    Parallel); a node whose name is its type is left as it is.
    """
    graph = py_trees.display.dot_tree(root, collapse_decorators=False)
    types = {n.name: node_type_name(n) for n in root.iterate() if not isinstance(n, py_trees.composites.Composite)}
    for dot_node in graph.get_nodes():
        name = dot_node.get_name().strip('"')
        label = dot_node.get("label")
        if name in types and label is not None and types[name] != name:
            dot_node.set("label", f'"{label.strip(chr(34))}\\n({types[name]})"')
    return graph
