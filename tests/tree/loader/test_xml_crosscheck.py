"""The same tree from YAML and from BehaviorTree.CPP XML (py_trees' own parser) is the same tree."""

from __future__ import annotations

import py_trees
from py_trees.parsers.behaviour_tree_xml import parse_behaviour_tree_xml
from py_trees.ports import PortsMixin
from py_trees.ports_utils import get_base_name

from autobag_bt.tree.loader import load_tree

from .probes import FIXTURES, PROBES


def describe(node: py_trees.behaviour.Behaviour) -> tuple:
    """Class, base name (py_trees' XML parser prefixes parents' names with dots), settings, port values, children."""
    settings: dict = {}
    if isinstance(node, PortsMixin):
        settings = {port: node.get_input(port) for port in node.INPUT_PORTS if node.blackboard_client.exists(port)}
        settings["keys"] = {port: node._get_blackboard_key(port) for port in node.INPUT_PORTS if port == "value"}
    elif isinstance(node, py_trees.composites.Sequence):
        settings = {"memory": node.memory}
    elif isinstance(node, py_trees.decorators.Retry):
        settings = {"num_failures": node.num_failures}
    return (type(node).__name__, get_base_name(node.name), settings, tuple(describe(c) for c in node.children))


def test_yaml_and_xml_build_the_same_tree(probes):
    writer = py_trees.blackboard.Client(name="test")
    writer.register_key("/area", access=py_trees.common.Access.WRITE)
    writer.set("/area", 0.25)
    from_yaml = load_tree(FIXTURES / "valid" / "small.yaml")
    from_xml = parse_behaviour_tree_xml(
        str(FIXTURES / "valid" / "small.xml"), node_registry={cls.__name__: cls for cls in PROBES}
    )
    assert describe(from_yaml) == describe(from_xml)
    expand = describe(from_yaml)[3][0]
    assert expand[2] == {
        "gain": 0.55,
        "count": 4,
        "mode": "handle_or_boundary",
        "enabled": False,
        "label": "v1.2",
        "tiny": 1e-05,
        "offset": -3,
        "keys": {},
    }
    check = describe(from_yaml)[3][1][3][0][3][0]
    assert check[2] == {"value": 0.25, "threshold": 0.5, "keys": {"value": "/area"}}
    # The one difference: names. XML prefixes each node with its parents' names.
    assert [n.name for n in from_xml.iterate()][-1] == "Root"
    assert {n.name for n in from_xml.iterate()} == {
        "Root",
        "Root.Expand",
        "Root.Again",
        "Root.Again.Guard",
        "Root.Again.Guard.Check",
    }
    assert {n.name for n in from_yaml.iterate()} == {"Root", "Expand", "Again", "Guard", "Check"}
    for tree in (from_yaml, from_xml):
        tree.tick_once()
        assert tree.status == py_trees.common.Status.SUCCESS
