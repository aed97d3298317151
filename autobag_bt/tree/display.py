"""Tree drawings for review: py_trees' DOT graph with each node's type under its name."""

from __future__ import annotations

from typing import Any

import py_trees
import pydot

MARKER_WORDS = {"memory": "memory", "synchronised": "synchronised"}
"""What py_trees marks with a glyph before a composite's name (Ⓜ memory, ⚡ a synchronised
Parallel), written out instead: fonts Graphviz picks for PNG and PDF often lack the
glyphs and draw an empty box."""


def node_type_name(node: py_trees.behaviour.Behaviour) -> str:
    """The ``type:`` a node was declared with (its registry name), else its class name."""
    return getattr(node, "behaviour_class_name", None) or type(node).__name__


def _markers(node: py_trees.behaviour.Behaviour) -> list[str]:
    """The symbol keys py_trees prefixes to a composite's label, in its order."""
    keys = []
    if getattr(node, "memory", False):
        keys.append("memory")
    if getattr(getattr(node, "policy", None), "synchronise", False):
        keys.append("synchronised")
    return keys


def _composite_label(label: str, node: py_trees.behaviour.Behaviour) -> str:
    """py_trees' composite label with its marker glyphs (either symbol set) as a ``(memory)`` line."""
    keys = _markers(node)
    if not keys:
        return label
    for symbols in (py_trees.display.unicode_symbols, py_trees.display.ascii_symbols):
        prefix = "".join(symbols[k] for k in keys) + " "
        if label.startswith(prefix):
            label = label[len(prefix) :]
            break
    return label + "\\n(" + ", ".join(MARKER_WORDS[k] for k in keys) + ")"


def _unquoted(label: Any) -> str:
    text = str(label)
    return text[1:-1] if len(text) >= 2 and text[0] == text[-1] == '"' else text


_STOCK_COMPOSITES = (py_trees.composites.Sequence, py_trees.composites.Selector, py_trees.composites.Parallel)


def dot_graph(root: py_trees.behaviour.Behaviour) -> pydot.Dot:
    """``py_trees.display.dot_tree`` with every decorator and leaf labelled ``name\\n(Type)``.

    Composites keep py_trees' own labels (their shape already says Sequence/Selector/
    Parallel), except that this package's composites (:mod:`autobag_bt.tree.composites`)
    are plum hexagons labelled with their type, and the glyphs py_trees puts before a memory composite's or a
    synchronised Parallel's name become a ``(memory)`` / ``(synchronised)`` line, which
    every font renders. A leaf or decorator whose name is its type is left as it is.
    """
    graph = py_trees.display.dot_tree(root, collapse_decorators=False)
    nodes = {n.name: n for n in root.iterate()}
    for dot_node in graph.get_nodes():
        node = nodes.get(dot_node.get_name().strip('"'))
        label = dot_node.get("label")
        if node is None or label is None:
            continue
        text = _unquoted(label).replace("\n", "\\n")  # py_trees' policy line: a raw newline
        if isinstance(node, _STOCK_COMPOSITES):
            new = _composite_label(text, node)
        elif isinstance(node, py_trees.composites.Composite):  # ours (RandomChoice): a shape of its own
            dot_node.set("shape", "hexagon")
            dot_node.set("fillcolor", "plum")
            new = f"{text}\\n({node_type_name(node)})"
        else:
            kind = node_type_name(node)
            new = text if kind == node.name else f"{text}\\n({kind})"
        if new != _unquoted(label):
            dot_node.set("label", f'"{new}"')
    return graph
